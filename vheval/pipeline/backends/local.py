"""The local backend: every run in this process, one after the other (``vheval.pipeline.run``)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from vheval.pipeline.config import RunConfig

__all__ = ["LocalBackend"]


@dataclass(frozen=True, slots=True)
class LocalBackend:
    """The default: exactly what ``vheval run`` and ``vheval tables`` always did."""

    runner: Callable[[RunConfig], Any] | None = None
    """Runs one config (default ``vheval.pipeline.run``); injected by tests."""
    name: str = "local"

    def run_many(self, configs: Sequence[RunConfig]) -> list[Any]:
        """Run (or reuse) each config in turn; results in the configs' order."""
        if self.runner is not None:
            return [self.runner(cfg) for cfg in configs]
        from vheval.pipeline.runner import run

        return [run(cfg) for cfg in configs]
