"""The objective / regime labels a run's tables are grouped by.

A flag or TOML value wins. Otherwise a fine-tuned model says how it was trained in its
``training_card.json`` (``vheval train`` writes one); a checkpoint without a card is used
``zero-shot``; a baseline with no checkpoint (``oracle``, ``retrieval``, ``gold``) has no objective
(``none``) and no regime. The objective is the APM's; the regime combines both modules, so a
zero-shot SUM in front of a fine-tuned APM is never labelled plain ``fine-tuned``, and a baseline
or reference APM (``retrieval``, ``gold``) behind a trained SUM is labelled by the SUM it reads
(``fine-tuned SUM``), not as if the APM had been fine-tuned.
"""

from __future__ import annotations

from typing import Any

__all__ = ["apm_regime", "run_labels"]


def _card(model: Any) -> dict[str, Any] | None:
    checkpoint = getattr(model, "checkpoint", None)
    path = getattr(checkpoint, "path", None)
    if path is None:
        return None
    from vheval.models.train.card import read_card

    return read_card(path)


def _regime(model: Any) -> str | None:
    """A model's own regime: its card's, ``zero-shot`` without a card, None for a baseline."""
    if model is None or getattr(model, "checkpoint", None) is None:
        return None
    card = _card(model) or {}
    return str(card.get("regime") or ("fine-tuned" if card else "zero-shot"))


def run_labels(objective: str | None, regime: str | None, predictor: Any,
               summarizer: Any = None, coupling: str = "text") -> tuple[str, str]:
    """``(objective, regime)`` for scores.json: explicit values, else derived as above.

    A SUM trained through a frozen APM (its card names ``trained_through_apm``) gives the
    objective (its own: ``il`` or ``reinforce``) and the regime says which APM trained it, so
    the paper's "SUMs fine-tuned by IL / REINFORCE, where BERT serves as APM" tables come out
    labelled; ``--coupling latent`` is appended to the regime.
    """
    card = _card(predictor) or {}
    through = (_card(summarizer) or {}).get("trained_through_apm")
    sum_obj = (_card(summarizer) or {}).get("objective")
    obj = objective or str((sum_obj if through else None) or card.get("objective")
                           or ("il" if card else "none"))
    if regime:
        return obj, regime
    suffix = ", latent coupling" if coupling == "latent" else ""
    if through:
        return obj, f"SUM trained through {through}{suffix}"
    sum_reg, apm_reg = _regime(summarizer), _regime(predictor)
    if apm_reg is None and sum_reg is not None:
        return obj, f"{sum_reg} SUM{suffix}"
    if sum_reg is None or apm_reg is None or sum_reg == apm_reg:
        return obj, (apm_reg or sum_reg or "n/a") + suffix
    return obj, f"{sum_reg} SUM, {apm_reg} APM{suffix}"


def apm_regime(regime: str) -> str:
    """The APM's part of a :func:`run_labels` regime (``"fine-tuned SUM, untrained (random
    init) APM"`` -> ``"untrained (random init)"``); a label naming one regime for both modules
    unchanged. Tables that already group by SUM compare APMs by this."""
    _sum, sep, tail = regime.partition(" SUM, ")
    if not sep:
        return regime
    apm, sep, coupling = tail.partition(" APM")
    return f"{apm}{coupling}" if sep else regime
