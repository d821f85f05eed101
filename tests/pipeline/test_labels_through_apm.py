"""Labels of a SUM trained through a frozen APM (issue 14): the SUM's objective, and a regime
naming the APM that trained it (so Table 1 / the SUM-REINFORCE table say which APM)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from vheval.pipeline.labels import run_labels


@dataclass
class _Ckpt:
    path: Path


@dataclass
class _Neural:
    checkpoint: _Ckpt


def _model(folder: Path, card: dict[str, object]) -> _Neural:
    folder.mkdir()
    (folder / "training_card.json").write_text(json.dumps(card))
    return _Neural(_Ckpt(folder))


def test_sum_trained_through_an_apm_labels_the_run(tmp_path: Path) -> None:
    apm = _model(tmp_path / "apm", {"objective": "il", "regime": "fine-tuned"})
    rl_sum = _model(tmp_path / "rl", {"objective": "reinforce", "regime": "fine-tuned",
                                      "trained_through_apm": "bundled:apm-bert-il"})
    assert run_labels(None, None, apm, rl_sum) == (
        "reinforce", "SUM trained through bundled:apm-bert-il")
    il_sum = _model(tmp_path / "il", {"objective": "il", "coupling": "latent",
                                      "trained_through_apm": "bundled:apm-bert-il"})
    assert run_labels(None, None, apm, il_sum, "latent") == (
        "il", "SUM trained through bundled:apm-bert-il, latent coupling")
    assert run_labels("x", "y", apm, il_sum, "latent") == ("x", "y")  # explicit labels win


def test_plain_pair_with_latent_coupling_says_so(tmp_path: Path) -> None:
    tiny = {"checkpoint": "tiny"}
    apm = _model(tmp_path / "apm", {"objective": "il", "regime": "fine-tuned", "init": tiny})
    ce_sum = _model(tmp_path / "ce", {"objective": "ce", "regime": "fine-tuned", "init": tiny})
    assert run_labels(None, None, apm, ce_sum) == ("il", "trained from scratch")
    assert run_labels(None, None, apm, ce_sum, "latent") == (
        "il", "trained from scratch, latent coupling")
