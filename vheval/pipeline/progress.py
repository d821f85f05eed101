"""The run's progress bar (episodes/s, ETA), phase and cell status lines, and the summary table.

Everything here writes to stderr and only on a terminal: piped or redirected output (CI logs,
``2> file``) stays free of spinners and status lines.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator, Mapping
from typing import Any, Self

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    ProgressColumn,
    Task,
    TextColumn,
    TimeElapsedColumn,
)
from rich.table import Table
from rich.text import Text

from vheval.terminal import make_console

__all__ = ["RunProgress", "announce", "phase", "summary_table"]

_STDERR: Console | None = None


def _stderr() -> Console:
    global _STDERR
    if _STDERR is None:
        _STDERR = make_console(stderr=True)
    return _STDERR


@contextlib.contextmanager
def phase(message: str, *, enabled: bool = True, console: Console | None = None
          ) -> Iterator[None]:
    """A spinner with ``message`` while a phase without its own progress runs (scoring...).

    When it ends, one line says how long it took. Silent when disabled or not on a terminal.
    """
    con = console or _stderr()
    if not enabled or not con.is_terminal:
        yield
        return
    start = time.perf_counter()
    with con.status(message, spinner="dots"):
        yield
    con.print(f"{message.rstrip('.… ')}: done in {time.perf_counter() - start:.1f} s",
              highlight=False, markup=False)


def announce(message: str, *, enabled: bool = True, console: Console | None = None) -> None:
    """One status line on stderr (e.g. which grid cell runs); nothing when not a terminal."""
    con = console or _stderr()
    if enabled and con.is_terminal:
        con.print(message, highlight=False, markup=False)


def _rate(task: Task) -> float | None:
    """Episodes per second over the run so far: completed / elapsed. (rich's own ``speed``
    averages over the last 30 s of advances and needs two of them in that window: with
    base-size models a batch takes longer than that, and it never showed a rate or an ETA.)"""
    elapsed = task.elapsed
    if not task.completed or not elapsed:
        return None
    return task.completed / elapsed


class _RateColumn(ProgressColumn):
    """Episodes per second over the run so far."""

    def render(self, task: Task) -> Text:
        speed = _rate(task)
        if speed is None:
            return Text("-- ep/s", style="cyan")
        return Text(f"{speed:.2f} ep/s" if speed < 10 else f"{speed:.1f} ep/s", style="cyan")


class _EtaColumn(ProgressColumn):
    """Time left at the rate so far."""

    def render(self, task: Task) -> Text:
        speed = _rate(task)
        if speed is None or task.total is None:
            return Text("-:--:--", style="progress.remaining")
        left = max(0.0, task.total - task.completed) / speed
        hours, rest = divmod(round(left), 3600)
        return Text(f"{hours}:{rest // 60:02d}:{rest % 60:02d}", style="progress.remaining")


class RunProgress:
    """A progress bar on stderr; a no-op when disabled (tests, ``--no-progress``, pipes)."""

    def __init__(self, total: int, *, enabled: bool, description: str = "episodes") -> None:
        self.enabled = enabled and total > 0
        self._progress: Progress | None = None
        self._task: Any = None
        if self.enabled:
            self._progress = Progress(
                TextColumn("{task.description}", style="bold", markup=False), BarColumn(),
                MofNCompleteColumn(), _RateColumn(), TimeElapsedColumn(), TextColumn("eta"),
                _EtaColumn(), console=make_console(stderr=True), transient=False,
            )
            self._task = self._progress.add_task(description, total=total)

    def __enter__(self) -> Self:
        if self._progress is not None:
            self._progress.start()
        return self

    def advance(self, n: int = 1) -> None:
        if self._progress is not None:
            self._progress.advance(self._task, n)

    def __exit__(self, *exc: object) -> None:
        if self._progress is not None:
            self._progress.stop()


def _pct(value: Any) -> str:
    return "n/a" if value is None else f"{100 * float(value):.1f}"


def _cider_note(scores: Mapping[str, Any]) -> str:
    from vheval.pipeline.cider_scope import CIDER_SCOPES, describe

    scope = scores.get("cider_scope")
    return describe(scope) if scope in CIDER_SCOPES else f"IDF scope {scope or 'unrecorded'}"


def summary_table(scores: Mapping[str, Any], *, title: str = "") -> Table:
    """Per-environment table (seed-averaged, split ``all``): BLEU-4, ROUGE-L, CIDEr, METEOR of the
    program, caption CIDEr, execution rate, executability, success (all x100)."""
    rows = scores.get("rows", [])
    columns = [
        ("program", "Bleu_4", "B4"), ("program", "ROUGE_L", "R-L"),
        ("program", "METEOR", "MET"), ("program", "CIDEr", "CIDEr"),
        ("caption", "CIDEr", "SUM\nCIDEr"), ("execution", "exec_rate", "Exec\nrate"),
        ("execution", "executable", "Exec-\nutable"), ("execution", "success", "Succ-\ness"),
    ]
    acc: dict[tuple[str, str, str], list[float | None]] = {}
    ns: dict[str, int] = {}
    by_seed: dict[tuple[str, str, int], list[float | None]] = {}
    for row in rows:
        if row["split"] != "all":
            continue
        acc.setdefault((row["env"], row["target"], row["metric"]), []).append(row["value"])
        ns[row["env"]] = row["n"]
        if row["env"] != "all":
            by_seed.setdefault((row["target"], row["metric"], int(row["seed"])),
                               []).append(row["value"])
    # the tables' Average: per seed the unweighted mean over environments, then over seeds
    # (any unavailable environment makes it n/a, as in the tables)
    for (target, metric, _), values in sorted(by_seed.items()):
        mean = None if any(v is None for v in values) else sum(values) / len(values)  # type: ignore[arg-type]
        acc.setdefault(("Average", target, metric), []).append(mean)
    envs = sorted({env for env, _, _ in acc if env not in ("all", "Average")},
                  key=lambda e: (len(e), e)) + ["Average", "all"]
    refs = scores.get("caption_references") or ["authored"]
    ref_note = ("references" if refs == ["authored"]
                else "the oracle's scene text (no authored references)" if refs == ["oracle-text"]
                else "authored references or the oracle's scene text")
    table = Table(title=title or None, show_lines=False,
                  caption=f"x100; program metrics: APM vs gold; SUM: captions vs {ref_note}; "
                  f"CIDEr {_cider_note(scores)}; Average = unweighted mean over environments (as in the "
                  "tables); all (pooled) = every episode counted once; Success: an episode "
                  "with no known goal counts as not successful (as in the tables)")
    table.add_column("env")
    table.add_column("n", justify="right")
    for target, metric, label in columns:
        if any((e, target, metric) in acc for e in envs):
            table.add_column(label, justify="right")
    for env in envs:
        name: str | Text = (Text("Average", style="bold") if env == "Average"
                            else "all (pooled)" if env == "all" else env)
        cells: list[str | Text] = [name, str(ns.get(env, 0)) if env != "Average" else ""]
        for target, metric, _ in columns:
            if not any((e, target, metric) in acc for e in envs):
                continue
            values = acc.get((env, target, metric), [])
            known = [v for v in values if v is not None]
            if env == "Average" and len(known) != len(values):
                cells.append("n/a")
                continue
            cells.append(_pct(sum(known) / len(known)) if known else "n/a")
        table.add_row(*cells)
    return table
