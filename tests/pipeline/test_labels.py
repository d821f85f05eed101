"""Objective / regime labels: explicit values win, else the APM checkpoint's training card."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from vheval.pipeline.labels import apm_regime, run_labels


@dataclass
class _Ckpt:
    path: Path


@dataclass
class _Neural:
    checkpoint: _Ckpt


class _Baseline:
    name = "retrieval"


def test_explicit_labels_win(tmp_path: Path) -> None:
    assert run_labels("il", "zero-shot", _Baseline()) == ("il", "zero-shot")


def test_labels_come_from_the_training_card(tmp_path: Path) -> None:
    (tmp_path / "training_card.json").write_text(
        json.dumps({"objective": "reinforce", "regime": "fine-tuned"}))
    assert run_labels(None, None, _Neural(_Ckpt(tmp_path))) == ("reinforce", "fine-tuned")


def test_checkpoint_without_card_is_zero_shot_and_baselines_have_no_objective(
        tmp_path: Path) -> None:
    assert run_labels(None, None, _Neural(_Ckpt(tmp_path))) == ("none", "zero-shot")
    assert run_labels(None, None, _Baseline()) == ("none", "n/a")


def test_regime_combines_the_sum_and_the_apm(tmp_path: Path) -> None:
    tuned, zero = tmp_path / "tuned", tmp_path / "zero"
    tuned.mkdir()
    zero.mkdir()
    (tuned / "training_card.json").write_text(json.dumps({"objective": "reinforce",
                                                          "regime": "fine-tuned"}))
    (zero / "training_card.json").write_text(json.dumps({"objective": "none",
                                                         "regime": "zero-shot"}))
    apm, sum_zero, sum_tuned = _Neural(_Ckpt(tuned)), _Neural(_Ckpt(zero)), _Neural(_Ckpt(tuned))
    assert run_labels(None, None, apm, sum_tuned) == ("reinforce", "fine-tuned")
    assert run_labels(None, None, apm, sum_zero) == ("reinforce", "zero-shot SUM, fine-tuned APM")
    # a baseline APM behind a trained SUM says whose regime it is (issue 13 §2)
    assert run_labels(None, None, _Baseline(), sum_tuned) == ("none", "fine-tuned SUM")
    assert run_labels(None, None, _Baseline(), _Baseline()) == ("none", "n/a")


def test_apm_regime_is_the_apm_part_of_a_combined_label() -> None:
    assert apm_regime("fine-tuned SUM, untrained (random init) APM") == "untrained (random init)"
    assert apm_regime("zero-shot SUM, fine-tuned APM, latent coupling") == (
        "fine-tuned, latent coupling")
    for same in ("fine-tuned", "fine-tuned SUM", "n/a", "SUM trained through bart"):
        assert apm_regime(same) == same
