"""Objective / regime labels: explicit values win, else the APM checkpoint's training card."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from vheval.pipeline.labels import (
    FINE_TUNED,
    FROM_SCRATCH,
    UNKNOWN_INIT,
    UNTRAINED,
    ZERO_SHOT,
    apm_regime,
    card_regime,
    run_labels,
    sum_regime,
)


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


def _card(folder: Path, **card: object) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "training_card.json").write_text(json.dumps(card))
    return folder


def test_labels_come_from_the_training_card(tmp_path: Path) -> None:
    # the card's own "regime" text is not trusted: its init chain decides
    _card(tmp_path, objective="reinforce", regime="fine-tuned", init={"checkpoint": "tiny"})
    assert run_labels(None, None, _Neural(_Ckpt(tmp_path))) == ("reinforce", FROM_SCRATCH)


def test_regime_follows_the_init_chain_to_its_root(tmp_path: Path, monkeypatch) -> None:
    """IL from a random init, then REINFORCE from that: trained from scratch; a root without a
    card (a pretrained checkpoint vheval did not train): fine-tuned."""
    monkeypatch.chdir(tmp_path)
    loop = {"settings": {"loop": {"steps": 10}}}
    il = _card(tmp_path / "ck" / "il", objective="il", init={"checkpoint": "tiny"}, **loop)
    rl = _card(tmp_path / "ck" / "rl", objective="reinforce", init={"checkpoint": "ck/il"},
               **loop)
    pre = tmp_path / "hub" / "bart-base"
    pre.mkdir(parents=True)
    ft = _card(tmp_path / "ck" / "ft", objective="il", init={"checkpoint": str(pre)}, **loop)
    gone = _card(tmp_path / "ck" / "gone", objective="il", init={"checkpoint": "ck/nowhere"})
    zero = _card(tmp_path / "ck" / "zero", objective="none", init={"checkpoint": "tiny"})
    nostep = _card(tmp_path / "ck" / "nostep", objective="il", init={"checkpoint": str(pre)},
                   settings={"loop": {"steps": 0}})
    got = {p.name: card_regime(json.loads((p / "training_card.json").read_text()), p)
           for p in (il, rl, ft, gone, zero, nostep)}
    assert got == {"il": FROM_SCRATCH, "rl": FROM_SCRATCH, "ft": FINE_TUNED,
                   "gone": UNKNOWN_INIT, "zero": UNTRAINED, "nostep": ZERO_SHOT}
    assert card_regime(None, pre) == ZERO_SHOT
    # relative init paths also resolve against the folders above the card (another cwd)
    monkeypatch.chdir(tmp_path / "hub")
    assert card_regime(json.loads((rl / "training_card.json").read_text()), rl) == FROM_SCRATCH


def test_checkpoint_without_card_is_zero_shot_and_baselines_have_no_objective(
        tmp_path: Path) -> None:
    assert run_labels(None, None, _Neural(_Ckpt(tmp_path))) == ("none", ZERO_SHOT)
    assert run_labels(None, None, _Baseline()) == ("none", "n/a")


def test_regime_combines_the_sum_and_the_apm(tmp_path: Path) -> None:
    tuned, zero = tmp_path / "tuned", tmp_path / "zero"
    tuned.mkdir()
    zero.mkdir()
    (tuned / "training_card.json").write_text(json.dumps({"objective": "reinforce",
                                                          "init": {"checkpoint": "tiny"}}))
    (zero / "training_card.json").write_text(json.dumps({"objective": "none",
                                                         "init": {"checkpoint": "tiny"}}))
    apm, sum_zero, sum_tuned = _Neural(_Ckpt(tuned)), _Neural(_Ckpt(zero)), _Neural(_Ckpt(tuned))
    assert run_labels(None, None, apm, sum_tuned) == ("reinforce", FROM_SCRATCH)
    assert run_labels(None, None, apm, sum_zero) == (
        "reinforce", f"{UNTRAINED} SUM, {FROM_SCRATCH} APM")
    # a baseline APM behind a trained SUM says whose regime it is (issue 13 §2)
    assert run_labels(None, None, _Baseline(), sum_tuned) == ("none", f"{FROM_SCRATCH} SUM")
    assert run_labels(None, None, _Baseline(), _Baseline()) == ("none", "n/a")


def test_apm_regime_is_the_apm_part_of_a_combined_label() -> None:
    assert apm_regime("fine-tuned SUM, untrained (random init) APM") == "untrained (random init)"
    assert apm_regime("zero-shot SUM, fine-tuned APM, latent coupling") == (
        "fine-tuned, latent coupling")
    for same in ("fine-tuned", "fine-tuned SUM", "n/a", "SUM trained through bart"):
        assert apm_regime(same) == same
    assert sum_regime(f"{UNTRAINED} SUM, {FROM_SCRATCH} APM") == UNTRAINED
    assert sum_regime(f"{FROM_SCRATCH} SUM") == FROM_SCRATCH
    assert sum_regime(FROM_SCRATCH) is None
    assert sum_regime("SUM trained through bert") is None
