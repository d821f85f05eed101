"""Where vheval reads data and keeps its cache: flags first, then environment, then user dirs."""

from __future__ import annotations

import os
from pathlib import Path

from platformdirs import user_cache_dir, user_data_dir

from vheval.errors import ConfigError

__all__ = ["BUNDLED_CHECKPOINTS", "REPO_FIXTURES", "SHARED_DATA", "benchmarks_dir", "cache_dir",
           "data_root", "demo_root", "download_root"]

#: the embedded demo benchmark shipped in the source tree (``fixtures/demo``)
REPO_FIXTURES = Path(__file__).resolve().parent.parent / "fixtures"

#: small checkpoints trained on the demo by ``scripts/build_checkpoints.sh`` (``bundled:NAME``)
BUNDLED_CHECKPOINTS = Path(__file__).resolve().parent.parent / "checkpoints"


#: the shared VirtualHome data beside a source checkout (``../shared/virtualhome``): the data root
#: of a development checkout or CI job when nothing else names one
SHARED_DATA = Path(__file__).resolve().parent.parent.parent / "shared" / "virtualhome"


def _holds_data(folder: Path) -> bool:
    """The folder exists and holds something besides built benchmarks (``benchmarks/``)."""
    try:
        return any(not p.name.startswith(".") and p.name != "benchmarks" for p in folder.iterdir())
    except OSError:
        return False


def data_root(explicit: str | Path | None = None, *, must_exist: bool = True) -> Path:
    """The VirtualHome data root, by one rule for every command that reads one.

    1. ``--data PATH`` (``explicit``); 2. ``$VHEVAL_DATA``; 3. the user data dir (where
    ``vheval data fetch`` downloads), when it holds data; 4. ``../shared/virtualhome`` beside the
    source checkout, when it exists; 5. else the (absent or empty) user data dir, which the
    command then reports as holding no data, with the ``vheval data fetch`` fix.

    Args:
        explicit: the ``--data`` value, if given.
        must_exist: a root named by ``--data`` or ``$VHEVAL_DATA`` must exist (False only for
            ``vheval doctor``, which reports it; ``vheval data fetch`` writes to
            :func:`download_root`).

    Raises:
        ConfigError: the root named by ``--data`` or ``$VHEVAL_DATA`` does not exist; never a
            fallback to another root.
    """
    from vheval.errors import ConfigError

    if explicit is not None:
        path = Path(explicit).expanduser()
        if must_exist and not path.exists():
            raise ConfigError(
                f"data root not found: --data {str(path)!r} does not exist",
                hint="check the path (a folder, .zip or .tar.* of the VirtualHome data, e.g. "
                "../shared/virtualhome), or download it with `vheval data fetch --data PATH`",
            )
        return path
    env = os.environ.get("VHEVAL_DATA")
    if env:
        path = Path(env).expanduser()
        if must_exist and not path.exists():
            raise ConfigError(
                f"data root not found: $VHEVAL_DATA={env!r} does not exist",
                hint="fix or unset VHEVAL_DATA, or pass --data PATH",
            )
        return path
    user = Path(user_data_dir("vheval"))
    if _holds_data(user):
        return user
    if SHARED_DATA.is_dir():
        return SHARED_DATA
    return user


def download_root(explicit: str | Path | None = None) -> Path:
    """Where ``vheval data fetch`` writes: ``--data``, else ``$VHEVAL_DATA``, else the user data
    dir; never the shared folder that :func:`data_root` may fall back to for reading."""
    if explicit is not None:
        return Path(explicit).expanduser()
    env = os.environ.get("VHEVAL_DATA")
    return Path(env).expanduser() if env else Path(user_data_dir("vheval"))


def benchmarks_dir(explicit: str | Path | None = None) -> Path:
    """Where built benchmarks live (``<dir>/<name>/benchmark.json``): ``explicit`` (``vheval
    data build --out`` / ``vheval run --benchmarks``), else ``$VHEVAL_BENCHMARKS``, else
    ``benchmarks/`` in the user data dir. Never inside an input data root unless asked."""
    if explicit is not None:
        return Path(explicit).expanduser()
    env = os.environ.get("VHEVAL_BENCHMARKS")
    if env:
        return Path(env).expanduser()
    return Path(user_data_dir("vheval")) / "benchmarks"


def cache_dir(explicit: str | Path | None = None) -> Path:
    """vheval's own cache (model outputs, Java temp files): ``$VHEVAL_CACHE`` or the user cache dir.

    Created on first use.

    Raises:
        ConfigError: the folder is a file, lies under a file, or cannot be created.
    """
    given = explicit or os.environ.get("VHEVAL_CACHE")
    path = Path(given or user_cache_dir("vheval")).expanduser()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        what = ("a file, not a folder" if path.exists() and not path.is_dir()
                else f"not creatable ({exc.strerror or exc})")
        source = "$VHEVAL_CACHE" if given and not explicit else "the cache folder"
        raise ConfigError(f"{source} {path} is {what}",
                          hint="set VHEVAL_CACHE to a folder you can write (it is created if "
                               "missing), or unset it for the user cache dir") from None
    return path


def demo_root() -> Path:
    """The embedded demo benchmark (offline, authored by the project)."""
    return REPO_FIXTURES / "demo"
