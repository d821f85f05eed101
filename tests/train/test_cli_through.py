"""CLI of issue 14: ``train sum --apm``, ``train apm --sum``, ``run --coupling`` (library patched)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner
from vheval_cli.app import app


class _Report:
    def __init__(self, out: Path) -> None:
        self.out = out
        self.card = {"kind": "sum", "arch": "blip", "objective": "il", "elapsed_s": 1.0,
                     "final_validation": {"executable": 0.5}}


def test_train_sum_through_apm_maps_options(monkeypatch: pytest.MonkeyPatch,
                                            tmp_path: Path) -> None:
    from vheval.models.train import through_apm

    seen: dict[str, Any] = {}

    def fake(settings: Any, *, progress: bool) -> _Report:
        seen["settings"] = settings
        return _Report(settings.out)

    monkeypatch.setattr(through_apm, "train_sum_through_apm", fake)
    result = CliRunner().invoke(app, [
        "train", "sum", "--arch", "blip", "--out", str(tmp_path), "--objective", "reinforce",
        "--apm", "bert=A", "--init", "S", "--coupling", "text", "--samples", "3",
        "--baseline", "greedy", "--reward", "gcr", "--steps", "7", "--no-progress"])
    assert result.exit_code == 0, result.output
    s = seen["settings"]
    assert (s.objective, s.apm, s.init, s.coupling, s.samples, s.baseline, s.reward,
            s.loop.steps) == ("reinforce", "bert=A", "S", "text", 3, "greedy", "gcr", 7)


def test_train_sum_il_text_coupling_exits_2_with_the_reason(tmp_path: Path) -> None:
    result = CliRunner().invoke(app, [
        "train", "sum", "--arch", "blip", "--out", str(tmp_path), "--objective", "il",
        "--apm", "bert=A", "--init", "S", "--coupling", "text"])
    assert result.exit_code == 2
    assert "no gradient" in " ".join(result.output.split())


def test_train_apm_latent_without_sum_exits_2(tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["train", "apm", "--arch", "bert", "--out", str(tmp_path),
                                      "--coupling", "latent"])
    assert result.exit_code == 2
    assert "--sum" in result.output


def test_run_coupling_reaches_the_config(monkeypatch: pytest.MonkeyPatch) -> None:
    from vheval.pipeline import RunConfig

    cfg = RunConfig.from_mapping({"coupling": "latent"})
    assert cfg.coupling == "latent"
    assert cfg.config_hash() != RunConfig().config_hash()
    assert "coupling" not in RunConfig().identity()  # text runs keep their hashes
    from vheval.errors import ConfigError

    with pytest.raises(ConfigError, match="coupling"):
        RunConfig(coupling="hidden")
