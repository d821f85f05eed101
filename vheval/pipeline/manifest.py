"""What ``manifest.json`` records so a run can be reproduced: settings, versions, hashes, times."""

from __future__ import annotations

import json
import platform
import subprocess
import sys
from collections.abc import Iterable, Sequence
from dataclasses import asdict
from datetime import UTC, datetime
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from vheval.data.episode import Episode
from vheval.digest import file_sha256
from vheval.pipeline.cache import CACHE_VERSION, stable_hash

__all__ = ["data_hash", "git_commit", "now_iso", "package_versions"]

_PACKAGES = ("vheval", "pycocoevalcap", "numpy", "pillow", "torch", "transformers", "tokenizers",
             "safetensors")


def now_iso() -> str:
    """Current UTC time, ISO 8601 with seconds."""
    return datetime.now(UTC).isoformat(timespec="seconds")


def package_versions() -> dict[str, str | None]:
    """Installed versions of the packages that change results (None = not installed)."""
    out: dict[str, str | None] = {"python": sys.version.split()[0], "platform": platform.platform()}
    for name in _PACKAGES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    out["cache_version"] = str(CACHE_VERSION)
    return out


def git_commit(start: Path | None = None) -> str | None:
    """The source tree's git commit (with ``-dirty`` when modified), or None outside git.

    Changes under ``reports/`` do not count: that is where committed run outputs live, and
    regenerating them (``rm -rf reports/demo && vheval tables ...``) must not stamp the new
    manifests ``-dirty`` for deleting their own old copies.
    """
    where = start or Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=where, capture_output=True,
                              text=True, timeout=10, check=False)
        if head.returncode != 0:
            return None
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--",
                                ":(top)", ":(top,exclude)reports"], cwd=where, capture_output=True, text=True, timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return head.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")


def _file_digest(path: Path) -> str:
    """Content digest (``vheval.digest``: never keyed by size and mtime alone)."""
    try:
        if path.is_dir():
            return "dir"
        return file_sha256(path)
    except OSError:
        return "missing"


def data_hash(episodes: Sequence[Episode], extra_files: Iterable[str] = ()) -> str:
    """``sha256:`` over the selected episodes (all fields) and the files their graphs live in.

    Directory sources contribute the member files named by each graph reference.
    """
    files: set[Path] = {Path(p) for p in extra_files}
    eps = []
    for ep in episodes:
        fields = asdict(ep)
        for key in ("graph", "final_graph", "source"):  # machine-specific paths
            fields.pop(key, None)
        fields["graph_member"] = [ep.graph.member, ep.graph.key]
        eps.append(fields)
        for ref in (ep.graph, ep.final_graph):
            if ref is None:
                continue
            src = Path(ref.source)
            files.add(src / ref.member if src.is_dir() and ref.member else src)
    digests = {str(p): _file_digest(p) for p in sorted(files)}
    # paths differ between machines; only contents count
    return "sha256:" + stable_hash({"episodes": eps, "files": sorted(digests.values())})


def describe_models(summarizer: Any, predictor: Any) -> dict[str, Any]:
    """The adapters' ``describe()`` output (name, args, checkpoint digest, decoding), plus
    ``training``: what the checkpoint's training card says (:func:`training_summary`), so the
    report's hyper-parameter table and notes build from the run directory alone."""
    out = {"sum": _safe_describe(summarizer), "apm": _safe_describe(predictor)}
    for role, model in (("sum", summarizer), ("apm", predictor)):
        summary = training_summary(model)
        if summary is not None and isinstance(out[role], dict):
            out[role]["training"] = summary
    return out


#: training-card settings the hyper-parameter table shows: (section, key)
_CARD_SETTINGS = (("loop", "steps"), ("loop", "lr"), ("loop", "weight_decay"),
                  ("loop", "warmup_steps"), ("loop", "grad_clip"), ("imitation", "batch_size"),
                  ("imitation", "label_smoothing"), ("reinforce", "batch_size"),
                  ("reinforce", "samples"), ("reinforce", "baseline"), ("reinforce", "il_weight"))


def _parameters(folder: Path) -> int | None:
    """Parameter count from ``model.safetensors``' header (shapes only; no tensor is read)."""
    import struct

    path = folder / "model.safetensors"
    try:
        with path.open("rb") as fh:
            (size,) = struct.unpack("<Q", fh.read(8))
            if size > 100_000_000:
                return None
            header = json.loads(fh.read(size))
    except (OSError, ValueError, struct.error):
        return None
    total = 0
    for name, entry in header.items():
        if name != "__metadata__" and isinstance(entry, dict):
            n = 1
            for dim in entry.get("shape", []):
                n *= int(dim)
            total += n
    return total


def _section(card: dict[str, Any], key: str) -> dict[str, Any]:
    value = card.get(key)
    return value if isinstance(value, dict) else {}


def training_summary(model: Any) -> dict[str, Any] | None:
    """A checkpoint's training, from its card: kind, arch, objective, the derived regime
    (:func:`vheval.pipeline.labels.card_regime`), init, budget and optimiser settings, data
    sizes, parameter count. None for a model without a checkpoint or a card."""
    from vheval.errors import AdapterError
    from vheval.models.train.card import read_card
    from vheval.pipeline.labels import card_regime

    path = getattr(getattr(model, "checkpoint", None), "path", None)
    if path is None:
        return None
    folder = Path(path)
    try:
        card = read_card(folder)
    except AdapterError:  # an unreadable card is reported by the adapter, not here
        return None
    if card is None:
        return None
    settings: dict[str, Any] = _section(card, "settings")
    init: dict[str, Any] = _section(card, "init")
    data: dict[str, Any] = _section(card, "data")
    objective = str(card.get("objective") or "none")
    picked: dict[str, Any] = {}
    for section, key in _CARD_SETTINGS:
        block = settings.get(section)
        wanted = section == "loop" or (section == "imitation") == (objective != "reinforce")
        if isinstance(block, dict) and key in block and wanted:
            picked[key if section == "loop" else f"{section}.{key}"] = block[key]
    return {
        "kind": card.get("kind"), "arch": card.get("arch"), "objective": objective,
        "regime": card_regime(card, folder), "init": init.get("checkpoint"),
        "seed": card.get("seed"), "settings": picked,
        "n_train": data.get("n_train"), "n_val": data.get("n_val"),
        "summaries": data.get("summaries"), "parameters": _parameters(folder),
        "trained_through_apm": card.get("trained_through_apm"),
    }


def _safe_describe(model: Any) -> Any:
    """``describe()`` as plain JSON (tuples become lists, other objects their ``str``)."""
    return json.loads(json.dumps(dict(model.describe()), default=str, sort_keys=True))
