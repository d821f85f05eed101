"""The driver's view of a distributed grid: runs and episodes done, per-worker throughput,
failures with the run that failed (rich, on stderr; silent when disabled)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Self

from rich.console import Group
from rich.live import Live
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table
from rich.text import Text

from vheval.terminal import make_console

__all__ = ["GridProgress", "WorkerStats"]


@dataclass(frozen=True, slots=True)
class WorkerStats:
    """What one worker process has rolled out so far."""

    episodes: int
    seconds: float
    """Time spent in rollouts (model calls, interpreter, records), not waiting."""

    @property
    def per_s(self) -> float | None:
        """Episodes per second of rollout time."""
        return self.episodes / self.seconds if self.seconds > 0 else None


class GridProgress:
    """Two bars (runs, episodes) above a table of per-worker throughput."""

    def __init__(self, n_runs: int, n_episodes: int, *, enabled: bool) -> None:
        self.workers: dict[str, WorkerStats] = {}
        self._console = make_console(stderr=True)
        self._progress = Progress(
            TextColumn("{task.description:>8}", style="bold", markup=False), BarColumn(), MofNCompleteColumn(),
            TimeElapsedColumn(), console=self._console)
        self._runs = self._progress.add_task("runs", total=n_runs)
        self._episodes = self._progress.add_task("episodes", total=n_episodes)
        self._live: Live | None = None
        if enabled:
            self._live = Live(Group(self._progress, _Table(self)), console=self._console,
                              refresh_per_second=4, transient=False)

    def __enter__(self) -> Self:
        if self._live is not None:
            self._live.start()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._live is not None:
            self._live.stop()

    def update(self, episodes: int, workers: dict[str, WorkerStats]) -> None:
        """Episodes done so far over the grid, and each worker's totals."""
        self.workers = workers
        self._progress.update(self._episodes, completed=episodes)

    def cell_done(self) -> None:
        self._progress.advance(self._runs)

    def failure(self, message: str) -> None:
        if self._live is not None:
            self._live.console.print(Text(message, style="bold red"), highlight=False)

    def table(self) -> Table:
        """One row per worker process: episodes, rollout seconds, episodes/s."""
        table = Table("worker", "episodes", "rollout s", "ep/s", box=None, pad_edge=False)
        for name, stats in sorted(self.workers.items()):
            rate = "--" if stats.per_s is None else f"{stats.per_s:.1f}"
            table.add_row(name, str(stats.episodes), f"{stats.seconds:.1f}", rate)
        return table


class _Table:
    """Re-renders the worker table on every refresh of the live display."""

    def __init__(self, owner: GridProgress) -> None:
        self.owner = owner

    def __rich__(self) -> Any:
        return self.owner.table() if self.owner.workers else ""
