"""``vheval train ... --seeds 0,1,2``: one trial per training seed in OUT/seed-N (library patched)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner
from vheval_cli.app import app

from vheval.errors import ConfigError
from vheval.models.train.loop import parse_seeds, trial_plan


class _Report:
    def __init__(self, out: Path, seed: int) -> None:
        self.out = out
        self.card = {"kind": "apm", "arch": "bart", "objective": "il", "elapsed_s": 1.0,
                     "seed": seed, "final_validation": {"executable": 0.5}}


def _fake(seen: list[Any]) -> Any:
    def fake(settings: Any, *, progress: bool) -> _Report:
        seen.append(settings)
        return _Report(settings.out, settings.loop.seed)
    return fake


def test_seeds_train_one_trial_per_seed(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    from vheval.models.train import apm

    seen: list[Any] = []
    monkeypatch.setattr(apm, "train_apm", _fake(seen))
    res = CliRunner().invoke(app, ["train", "apm", "--arch", "bart", "--seeds", "0,1,2",
                                   "--out", str(tmp_path / "il"), "--no-progress"])
    assert res.exit_code == 0, res.output
    assert [(s.out, s.loop.seed, s.init) for s in seen] == [
        (tmp_path / "il" / f"seed-{n}", n, "tiny") for n in (0, 1, 2)]


def test_reinforce_trials_start_from_their_imitation_trial(monkeypatch: pytest.MonkeyPatch,
                                                           tmp_path: Path) -> None:
    from vheval.models.train import apm

    for n in (0, 1):
        (tmp_path / "il" / f"seed-{n}").mkdir(parents=True)
    seen: list[Any] = []
    monkeypatch.setattr(apm, "train_apm", _fake(seen))
    res = CliRunner().invoke(app, ["train", "apm", "--arch", "bart", "--objective", "reinforce",
                                   "--init", str(tmp_path / "il"), "--seeds", "0,1",
                                   "--out", str(tmp_path / "rl"), "--no-progress"])
    assert res.exit_code == 0, res.output
    assert [s.init for s in seen] == [str(tmp_path / "il" / f"seed-{n}") for n in (0, 1)]
    missing = CliRunner().invoke(app, ["train", "apm", "--arch", "bart", "--objective",
                                       "reinforce", "--init", str(tmp_path / "il"), "--seeds",
                                       "0,5", "--out", str(tmp_path / "rl2")])
    assert missing.exit_code == 2 and "no seed-5" in missing.output


def test_seed_lists_are_checked() -> None:
    assert parse_seeds("2,0") == (2, 0)
    for bad in ("", "0,0", "a", "-1", str(2**32), ",".join(map(str, range(40)))):
        with pytest.raises(ConfigError):
            parse_seeds(bad)
    plan = trial_plan(Path("o"), (3,), "tiny")
    assert [(t.seed, t.out, t.init) for t in plan] == [(3, Path("o/seed-3"), "tiny")]


def test_seed_and_seeds_together_is_an_error(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["train", "sum", "--arch", "blip", "--seed", "4", "--seeds",
                                   "0,1", "--out", str(tmp_path)])
    assert res.exit_code == 2 and "not both" in res.output
