"""The bundled zero-shot checkpoints: untrained tiny models with the fine-tuned ones' tokenizer,
labelled zero-shot in their cards and in runs, rebuilt bit-for-bit."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vheval.models.train.card import read_card

pytestmark = pytest.mark.models

ROOT = Path(__file__).resolve().parents[2] / "checkpoints"
PAIRS = (("apm-bart-zeroshot", "apm-bart-il"), ("sum-blip-zeroshot", "sum-blip"))


def _vocab(folder: Path) -> dict[str, int]:
    vocab: dict[str, int] = json.loads((folder / "tokenizer.json").read_text())["model"]["vocab"]
    return vocab


@pytest.mark.parametrize(("zeroshot", "trained"), PAIRS)
def test_zeroshot_card_and_tokenizer(zeroshot: str, trained: str) -> None:
    card = read_card(ROOT / zeroshot)
    assert card is not None
    assert (card["regime"], card["objective"]) == ("untrained (random init)", "none")
    assert "random-init tiny" in card["note"]
    assert card["init"] == {"checkpoint": "tiny", "seed": 0}
    assert card["elapsed_s"] is None
    assert _vocab(ROOT / zeroshot) == _vocab(ROOT / trained)  # the same tokenizer
    assert (ROOT / zeroshot / "model.safetensors").read_bytes() != \
        (ROOT / trained / "model.safetensors").read_bytes()


def test_zeroshot_apm_declares_no_grammar_and_is_labelled_zero_shot() -> None:
    from vheval.models import build_predictor
    from vheval.pipeline.labels import run_labels

    card = read_card(ROOT / "apm-bart-zeroshot")
    assert card is not None and card["decoding"]["grammar"] is False
    apm = build_predictor(f"bart={ROOT / 'apm-bart-zeroshot'}")
    assert run_labels(None, None, apm) == ("none", "untrained (random init)")
    # untrained: nothing executable on the held-out validation episodes
    assert card["final_validation"]["executable"] == 0.0


@pytest.mark.slow
def test_zeroshot_apm_rebuilds_bit_for_bit(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from vheval.models.train.zeroshot import build_zeroshot_apm

    monkeypatch.setenv("SOURCE_DATE_EPOCH", "0")
    build_zeroshot_apm(tmp_path / "zs")
    for name in ("model.safetensors", "tokenizer.json", "config.json"):
        assert (tmp_path / "zs" / name).read_bytes() == \
            (ROOT / "apm-bart-zeroshot" / name).read_bytes(), name
