"""The objective / regime labels a run's tables are grouped by.

A flag or TOML value wins. Otherwise a fine-tuned APM says how it was trained in its
``training_card.json`` (``vheval train apm`` writes one), a public checkpoint without a card is
used ``zero-shot``, and a baseline with no checkpoint (``retrieval``, ``gold``) has no objective
(``none``) and no regime (``n/a``). So the default run of a bundled REINFORCE checkpoint is never
labelled as imitation.
"""

from __future__ import annotations

from typing import Any

__all__ = ["run_labels"]


def _card(predictor: Any) -> dict[str, Any] | None:
    checkpoint = getattr(predictor, "checkpoint", None)
    path = getattr(checkpoint, "path", None)
    if path is None:
        return None
    from vheval.models.train.card import read_card

    return read_card(path)


def run_labels(objective: str | None, regime: str | None, predictor: Any) -> tuple[str, str]:
    """``(objective, regime)`` for scores.json: explicit values, else the APM's card, else the
    defaults above."""
    has_checkpoint = getattr(predictor, "checkpoint", None) is not None
    card = _card(predictor) or {}
    obj = objective or str(card.get("objective") or ("none" if not card else "il"))
    reg = regime or str(card.get("regime") or
                        ("fine-tuned" if card else "zero-shot" if has_checkpoint else "n/a"))
    return obj, reg
