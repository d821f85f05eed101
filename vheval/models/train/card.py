"""The training card: what a checkpoint was trained on, how, and how well (JSON next to it).

``training_card.json`` sits beside ``config.json`` / ``model.safetensors`` in the folder that
``vheval run --apm bart=DIR`` loads; inference never needs it, but manifests and tables read it
(objective, data hash, validation numbers) and the APM adapter can read its ``decoding`` block to
reproduce grammar-constrained decoding.
"""

from __future__ import annotations

import json
import os
import platform
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from vheval.errors import AdapterError
from vheval.jsonstrict import check_unique_keys

__all__ = ["CARD_FILE", "CARD_SCHEMA", "read_card", "versions", "write_card"]

CARD_FILE = "training_card.json"
CARD_SCHEMA = 1


def versions() -> dict[str, str]:
    """Versions of the packages that shape a trained checkpoint."""
    out = {"python": platform.python_version()}
    for name in ("torch", "transformers", "tokenizers", "vheval"):
        try:
            module = __import__(name)
            out[name] = str(getattr(module, "__version__", "?"))
        except ImportError:
            out[name] = "missing"
    return out


def write_card(folder: Path, card: Mapping[str, Any]) -> Path:
    """Write ``card`` (plus ``schema_version``) atomically; returns the file path.

    With ``SOURCE_DATE_EPOCH`` set (the reproducible-builds convention; scripts/
    build_checkpoints.sh sets it) the wall-clock ``elapsed_s`` is written as null, so a
    rebuild on the same machine and versions gives the same bytes.
    """
    if os.environ.get("SOURCE_DATE_EPOCH") and "elapsed_s" in card:
        card = {**card, "elapsed_s": None}
    path = folder / CARD_FILE
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps({"schema_version": CARD_SCHEMA, **card}, indent=2,
                              sort_keys=False, default=str) + "\n")
    tmp.replace(path)
    return path


def read_card(folder: str | Path) -> dict[str, Any] | None:
    """The card of a checkpoint folder, or None when it has none.

    Raises:
        AdapterError: the card exists but is not valid JSON.
    """
    path = Path(folder) / CARD_FILE
    if not path.is_file():
        return None
    try:
        text = path.read_text()
        data = json.loads(text)
    except ValueError as exc:
        raise AdapterError(f"{path} is not valid JSON: {exc}") from exc
    check_unique_keys(text, data, path=path, what="training card")
    if not isinstance(data, dict):
        raise AdapterError(f"{path} must hold a JSON object")
    return data
