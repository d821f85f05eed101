"""What ``manifest.json`` records so a run can be reproduced: settings, versions, hashes, times."""

from __future__ import annotations

import hashlib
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


_FILE_HASHES: dict[tuple[str, int, int], str] = {}


def _file_digest(path: Path) -> str:
    try:
        st = path.stat()
    except OSError:
        return "missing"
    if path.is_dir():
        return "dir"
    key = (str(path), st.st_size, st.st_mtime_ns)
    if key not in _FILE_HASHES:
        h = hashlib.sha256()
        with open(path, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
        _FILE_HASHES[key] = h.hexdigest()
    return _FILE_HASHES[key]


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
    """The adapters' ``describe()`` output (name, args, checkpoint digest, decoding)."""
    return {"sum": _safe_describe(summarizer), "apm": _safe_describe(predictor)}


def _safe_describe(model: Any) -> Any:
    """``describe()`` as plain JSON (tuples become lists, other objects their ``str``)."""
    return json.loads(json.dumps(dict(model.describe()), default=str, sort_keys=True))
