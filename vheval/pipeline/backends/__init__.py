"""Where a grid's runs execute: ``local`` (this process, the default) or ``ray`` (a cluster).

``vheval tables`` and ``vheval run`` hand their configs to a :class:`Backend`; the local one is
``vheval.pipeline.run`` in a loop, the Ray one (imported only when asked for, from the optional
extra ``vheval[ray]``) shards runs over actors and assembles byte-identical run directories.
See docs/design/pipeline.md, "Backends".
"""

from __future__ import annotations

import importlib.util
from collections.abc import Sequence
from typing import Any, Protocol

from vheval.errors import ConfigError
from vheval.pipeline.config import RunConfig

__all__ = ["BACKENDS", "RAY_FIX", "Backend", "make_backend", "run_one"]

BACKENDS: tuple[str, ...] = ("local", "ray")
#: how to get the Ray backend
RAY_FIX = "pip install 'vheval[ray]'  (or: make install-test, which installs the extra)"


class Backend(Protocol):
    """Runs (or reuses) many configs; returns one ``RunResult``-like outcome per config, in
    order (each has ``run_dir``, ``n_new``, ``scores``...)."""

    @property
    def name(self) -> str: ...

    def run_many(self, configs: Sequence[RunConfig]) -> list[Any]: ...


def make_backend(name: str = "local", *, address: str | None = None, shards: int | None = None,
                 progress: bool = True) -> Backend:
    """The backend called ``name``, checked before any work starts.

    Args:
        address: Ray cluster address (``auto``, ``host:port``); None starts a local Ray.
        shards: shards per run (Ray only; default 1).
        progress: show the driver's progress (Ray).

    Raises:
        ConfigError: an unknown backend, an option the local backend does not take, Ray not
            installed, or a bad shard count.
    """
    if name not in BACKENDS:
        raise ConfigError(f"unknown backend {name!r}", hint=f"choose from {', '.join(BACKENDS)}")
    if name == "local":
        given = [flag for flag, value in (("--address", address), ("--shards", shards))
                 if value is not None]
        if given:
            raise ConfigError(f"{' and '.join(given)} only apply to --backend ray",
                              hint="add --backend ray, or drop the option")
        from vheval.pipeline.backends.local import LocalBackend

        return LocalBackend()
    if shards is not None and (isinstance(shards, bool) or shards < 1):
        raise ConfigError(f"--shards must be a positive integer, got {shards!r}")
    if importlib.util.find_spec("ray") is None:
        raise ConfigError("--backend ray needs Ray, which is not installed", hint=RAY_FIX)
    from vheval.pipeline.backends.ray_backend import RayBackend

    return RayBackend(address=address, shards=shards or 1, progress=progress)


def run_one(config: RunConfig, backend: Backend) -> Any:
    """One run through ``backend`` (``vheval run --backend``)."""
    return backend.run_many([config])[0]
