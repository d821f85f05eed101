"""The objective / regime labels a run's tables are grouped by.

A flag or TOML value wins. Otherwise the label is *derived* from the checkpoint's
``training_card.json`` (``vheval train`` writes one), never copied from a free-text field of it,
so it cannot claim a pretraining that did not happen:

- ``trained from scratch``: random initialisation, then trained (``init: tiny`` at the root of
  the card's init chain, e.g. IL from a random init, then REINFORCE from that IL checkpoint);
- ``fine-tuned``: a pretrained initialisation (a checkpoint vheval did not train: no card at the
  root of the init chain), then trained;
- ``untrained (random init)``: random initialisation, no optimiser step;
- ``zero-shot (pretrained, not trained)``: a pretrained checkpoint used as it is (also any
  checkpoint without a card);
- ``trained (initialisation unknown)``: trained, but the init chain cannot be followed (a card
  without an ``init`` record, or an init folder that no longer exists).

A baseline with no checkpoint (``oracle``, ``retrieval``, ``gold``, ``noop``) has no objective
(``none``) and no regime. The objective is the APM's; the regime combines both modules, so an
untrained SUM in front of a trained APM is never labelled as one regime, and a baseline or
reference APM behind a trained SUM is labelled by the SUM it reads (``trained from scratch
SUM``), not as if the APM had been trained.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = [
    "FINE_TUNED",
    "FROM_SCRATCH",
    "REGIMES",
    "UNKNOWN_INIT",
    "UNTRAINED",
    "ZERO_SHOT",
    "apm_regime",
    "card_regime",
    "run_labels",
    "sum_regime",
]

FROM_SCRATCH = "trained from scratch"
FINE_TUNED = "fine-tuned"
UNTRAINED = "untrained (random init)"
ZERO_SHOT = "zero-shot (pretrained, not trained)"
UNKNOWN_INIT = "trained (initialisation unknown)"
#: every regime, in the order tables show them (not trained before trained)
REGIMES = (UNTRAINED, ZERO_SHOT, FROM_SCRATCH, FINE_TUNED, UNKNOWN_INIT)

#: an init chain longer than this is treated as unknown (a cycle of cards pointing at each other)
_MAX_CHAIN = 16


def _read(folder: Path) -> dict[str, Any] | None:
    from vheval.models.train.card import read_card

    return read_card(folder)


def _card(model: Any) -> dict[str, Any] | None:
    checkpoint = getattr(model, "checkpoint", None)
    path = getattr(checkpoint, "path", None)
    if path is None:
        return None
    return _read(Path(path))


def _trained(card: dict[str, Any]) -> bool:
    """The card records optimiser steps: an objective other than ``none`` and no zero budget."""
    if str(card.get("objective") or "none").lower() == "none":
        return False
    loop = (card.get("settings") or {}).get("loop") if isinstance(card.get("settings"),
                                                                   dict) else None
    steps = loop.get("steps") if isinstance(loop, dict) else None
    return not (isinstance(steps, int) and steps <= 0)


def _resolve(spec: str, folder: Path) -> Path | None:
    """An init checkpoint named in a card -> its folder (``bundled:NAME``, absolute, relative
    to the working directory or to any folder above the card's); None when none exists."""
    if spec.startswith("bundled:"):
        from vheval.paths import BUNDLED_CHECKPOINTS

        candidates = [BUNDLED_CHECKPOINTS / spec[len("bundled:"):]]
    else:
        path = Path(spec)
        candidates = [path] if path.is_absolute() else [
            path, *(parent / path for parent in folder.resolve().parents)]
    return next((c for c in candidates if c.is_dir()), None)


def _origin(card: dict[str, Any], folder: Path, depth: int = 0) -> str:
    """``random``, ``pretrained`` or ``unknown``: where the weights at the root of the card's
    init chain came from."""
    init = card.get("init")
    spec = init.get("checkpoint") if isinstance(init, dict) else None
    if not isinstance(spec, str) or depth > _MAX_CHAIN:
        return "unknown"
    if spec == "tiny":
        return "random"
    parent = _resolve(spec, folder)
    if parent is None:
        return "unknown"
    parent_card = _read(parent)
    return "pretrained" if parent_card is None else _origin(parent_card, parent, depth + 1)


def card_regime(card: dict[str, Any] | None, folder: str | Path) -> str:
    """A checkpoint's regime (see the module docstring) from its card (None: no card)."""
    if card is None:
        return ZERO_SHOT
    origin = _origin(card, Path(folder))
    if not _trained(card):
        return UNTRAINED if origin == "random" else ZERO_SHOT if origin == "pretrained" else (
            "not trained (initialisation unknown)")
    return {"random": FROM_SCRATCH, "pretrained": FINE_TUNED}.get(origin, UNKNOWN_INIT)


def _regime(model: Any) -> str | None:
    """A model's own regime, None for a baseline (no checkpoint)."""
    path = getattr(getattr(model, "checkpoint", None), "path", None) if model is not None else None
    if path is None:
        return None
    return card_regime(_read(Path(path)), path)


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
    """The APM's part of a :func:`run_labels` regime (``"trained from scratch SUM, untrained
    (random init) APM"`` -> ``"untrained (random init)"``); a label naming one regime for both
    modules unchanged. Tables that already group by SUM compare APMs by this."""
    _sum, sep, tail = regime.partition(" SUM, ")
    if not sep:
        return regime
    apm, sep, coupling = tail.partition(" APM")
    return f"{apm}{coupling}" if sep else regime


def sum_regime(regime: str) -> str | None:
    """The SUM's part of a combined regime (``"untrained (random init) SUM, trained from scratch
    APM"`` -> ``"untrained (random init)"``); ``None`` when the label names one regime for both
    modules (then the SUM's is that one, or the SUM is a baseline)."""
    head, sep, _tail = regime.partition(" SUM")
    return head if sep and not head.startswith("SUM trained through") else None
