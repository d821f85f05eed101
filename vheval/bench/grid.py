"""``vheval bench grid``: the demo grid's wall time on each backend, in one process, cold.

Each backend runs the same grid file (copied into its own temporary folder, so its run
directories start empty) with its own empty output cache, one after the other; the numbers are
comparable because they come from the same run on the same machine. For Ray the report adds
the driver's phases (start or join the cluster, dispatch, scoring), the actors and tasks sent,
and the overhead of one task measured directly (an actor's start, a no-op task's round trip);
``overhead_per_task_s`` is (Ray wall - local wall) / tasks, what the distribution cost per task
on this machine beyond the work itself.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from vheval.errors import ConfigError
from vheval.paths import REPO_FIXTURES

__all__ = ["DEMO_GRID", "bench_grid"]

#: the demo grid file (``vheval tables --grid reports/demo_grid.toml`` regenerates reports/demo)
DEMO_GRID = REPO_FIXTURES.parent / "reports" / "demo_grid.toml"


@contextlib.contextmanager
def _env(name: str, value: str) -> Iterator[None]:
    old = os.environ.get(name)
    os.environ[name] = value
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = old


def bench_grid(*, backends: Sequence[str] = ("local", "ray"), grid: Path | None = None,
               address: str | None = None, shards: int = 1,
               log: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run ``grid`` (default the demo grid) cold on each backend; returns a JSON-ready report.

    Raises:
        ConfigError: an unknown backend, a missing grid file, Ray not installed.
    """
    from vheval.pipeline.backends import make_backend
    from vheval.report.grid import run_grid

    say = log or (lambda _msg: None)
    source = Path(grid) if grid is not None else DEMO_GRID
    if not source.is_file():
        raise ConfigError(f"grid file {source} does not exist")
    chosen = list(dict.fromkeys(backends))
    made = {name: make_backend(name, address=address if name == "ray" else None,
                               shards=shards if name == "ray" else None, progress=False)
            for name in chosen}
    report: dict[str, Any] = {"grid": str(source), "cpu_count": os.cpu_count(),
                              "load_average": list(os.getloadavg()), "results": []}
    with tempfile.TemporaryDirectory(prefix="vheval-bench-grid-") as tmp:
        for name, backend in made.items():
            folder = Path(tmp) / name
            folder.mkdir()
            copy = folder / source.name
            shutil.copyfile(source, copy)
            say(f"{name}: running {source.name} cold")
            with _env("VHEVAL_CACHE", str(folder / "cache")):
                t0 = time.perf_counter()
                result = run_grid(copy, folder / "out",
                                  backend=None if name == "local" else backend)
                wall = time.perf_counter() - t0
            entry: dict[str, Any] = {"backend": name, "wall_s": round(wall, 2),
                                     "cells": len(result.cells)}
            stats = getattr(backend, "stats", None)
            if stats is not None:
                entry.update(tasks=stats.tasks, actors=stats.actors, phases=stats.seconds,
                             workers={w: {"episodes": s.episodes, "rollout_s": round(s.seconds, 2)}
                                      for w, s in stats.workers.items()})
                entry["task_overhead"] = {k: round(v, 4) for k, v in
                                          backend.task_overhead().items()}  # type: ignore[attr-defined]
            report["results"].append(entry)
            say(f"{name}: {wall:.1f} s")
    by = {r["backend"]: r for r in report["results"]}
    if "local" in by and "ray" in by:
        ray_r, local_r = by["ray"], by["local"]
        report["ray_vs_local"] = round(ray_r["wall_s"] / local_r["wall_s"], 2)
        report["overhead_per_task_s"] = round(
            (ray_r["wall_s"] - local_r["wall_s"]) / max(1, ray_r["tasks"]), 2)
    return report
