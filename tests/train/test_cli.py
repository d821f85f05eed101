"""``vheval train sum|apm``: options reach the library as settings (library patched)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner
from vheval_cli.app import app


class _Report:
    def __init__(self, out: Path) -> None:
        self.out = out
        self.card = {"kind": "apm", "arch": "bart", "objective": "reinforce", "elapsed_s": 1.0,
                     "final_validation": {"executable": 0.5, "n": 10.0}}


def test_train_apm_maps_options_to_settings(monkeypatch: pytest.MonkeyPatch,
                                            tmp_path: Path) -> None:
    from vheval.models.train import apm

    seen: dict[str, Any] = {}

    def fake(settings: Any, *, progress: bool) -> _Report:
        seen["settings"], seen["progress"] = settings, progress
        return _Report(settings.out)

    monkeypatch.setattr(apm, "train_apm", fake)
    result = CliRunner().invoke(app, [
        "train", "apm", "--arch", "bart", "--objective", "reinforce", "--init", "ckpt",
        "--baseline", "beam-mean", "--reward", "gcr", "--samples", "6", "--out", str(tmp_path),
        "--no-progress"])
    assert result.exit_code == 0, result.output
    s = seen["settings"]
    assert s.objective == "reinforce" and s.init == "ckpt" and s.reward == "gcr"
    assert s.reinforce.baseline == "mean" and s.reinforce.samples == 6
    assert s.loop.steps == apm.RL_DEFAULTS["steps"] and seen["progress"] is False
    assert "executable" in result.output


def test_train_apm_rejects_unknown_baseline(tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["train", "apm", "--arch", "bart", "--objective",
                                      "reinforce", "--baseline", "median", "--out", str(tmp_path)])
    assert result.exit_code == 2
    assert "baseline must be greedy or beam-mean" in result.output


def test_train_sum_maps_options_to_settings(monkeypatch: pytest.MonkeyPatch,
                                            tmp_path: Path) -> None:
    import vheval.models.train.sum as sum_mod

    seen: dict[str, Any] = {}

    def fake(settings: Any, *, progress: bool) -> _Report:
        seen["settings"] = settings
        report = _Report(settings.out)
        report.card["kind"] = "sum"
        return report

    monkeypatch.setattr(sum_mod, "train_sum", fake)
    result = CliRunner().invoke(app, ["train", "sum", "--arch", "git", "--view", "first-person",
                                      "--steps", "7", "--out", str(tmp_path), "--no-progress"])
    assert result.exit_code == 0, result.output
    s = seen["settings"]
    assert s.arch == "git" and s.view == "first-person" and s.loop.steps == 7
