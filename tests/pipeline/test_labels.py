"""Objective / regime labels: explicit values win, else the APM checkpoint's training card."""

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
