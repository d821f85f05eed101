"""Where vheval reads data and keeps its cache: flags first, then environment, then user dirs."""

from __future__ import annotations

import os
from pathlib import Path

from platformdirs import user_cache_dir, user_data_dir

__all__ = ["BUNDLED_CHECKPOINTS", "REPO_FIXTURES", "cache_dir", "data_root", "demo_root"]

#: the embedded demo benchmark shipped in the source tree (``fixtures/demo``)
REPO_FIXTURES = Path(__file__).resolve().parent.parent / "fixtures"

#: small checkpoints trained on the demo by ``scripts/build_checkpoints.sh`` (``bundled:NAME``)
BUNDLED_CHECKPOINTS = Path(__file__).resolve().parent.parent / "checkpoints"


def data_root(explicit: str | Path | None = None) -> Path:
    """The VirtualHome data root: ``--data``, else ``$VHEVAL_DATA``, else the user data dir."""
    if explicit is not None:
        return Path(explicit).expanduser()
    env = os.environ.get("VHEVAL_DATA")
    if env:
        return Path(env).expanduser()
    return Path(user_data_dir("vheval"))


def cache_dir(explicit: str | Path | None = None) -> Path:
    """vheval's own cache (model outputs, Java temp files): ``$VHEVAL_CACHE`` or the user cache dir.

    Created on first use.
    """
    path = Path(explicit or os.environ.get("VHEVAL_CACHE") or user_cache_dir("vheval")).expanduser()
    path.mkdir(parents=True, exist_ok=True)
    return path


def demo_root() -> Path:
    """The embedded demo benchmark (offline, authored by the project)."""
    return REPO_FIXTURES / "demo"
