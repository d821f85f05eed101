"""The table model: what every renderer (LaTeX, HTML, Markdown) draws.

Values are already ×100 and formatted here once, so the renderers only lay them out and escape
names. Highlighting (bold = best per column within a block, top = best summary value across
blocks, shown in orange bold in LaTeX) is decided on the *displayed* numbers so ties look tied,
and only where there is a real comparison: at least two competing cells (learned, not collapsed,
not a reference or baseline row or column) with different values, not all zero.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from vheval.metrics.stats import mean_std

__all__ = [
    "DDOF",
    "FOOTNOTES",
    "Block",
    "Cell",
    "CellStatus",
    "Column",
    "Row",
    "Table",
    "highlight",
    "make_cell",
]

#: std across trials uses the sample standard deviation (ddof=1), stated in every caption
DDOF = 1

CellStatus = Literal["ok", "unavailable", "absent"]

#: footnote text per non-ok status; renderers add a marker and print these under the table
FOOTNOTES: dict[str, str] = {
    "unavailable": "n/a: metric unavailable in these runs (e.g. SPICE without CoreNLP); "
                   "not counted as 0.",
    "absent": "n/a: no run covers this cell.",
}


@dataclass(frozen=True, slots=True)
class Cell:
    """One table cell: mean ± std across trials (training runs of a configuration), ×100."""

    status: CellStatus
    """``ok``, ``unavailable`` (a run recorded null) or ``absent`` (no run)."""
    mean: float | None = None
    """Mean across trials ×100 (``None`` unless ``ok``)."""
    std: float | None = None
    """Std across trials ×100 with ``DDOF``; ``None`` for a single trial."""
    n_trials: int = 0
    """How many trials the cell aggregates."""
    mean_text: str = ""
    """``mean`` formatted with the table's decimals."""
    std_text: str | None = None
    """``std`` formatted, or ``None`` when no ± is printed (one trial, or identical trials)."""
    identical: bool = False
    """Two or more trials, all with the same value at the printed precision: printed without ±
    (the caption says so) rather than as a ±0.00 that reads like agreement between
    independent runs."""
    best: bool = False
    """Best in its column within its block (bold)."""
    top: bool = False
    """Best summary value of its column across blocks (orange bold in LaTeX)."""


@dataclass(frozen=True, slots=True)
class Column:
    """A value column."""

    key: str
    """Stable identifier (metric or env id)."""
    label: str
    """Header text (unescaped)."""
    group: str | None = None
    """Upper header spanning adjacent columns with the same group, or ``None``."""
    kind: Literal["item", "average"] = "item"
    """``average`` for an Average column (candidates for ``top`` in column-average tables)."""
    role: Literal["reference", "baseline"] | None = None
    """A context column (e.g. the oracle SUM in an APM × SUM matrix): never marked."""


@dataclass(frozen=True, slots=True)
class Row:
    """A row: label plus one cell per column."""

    label: str
    cells: tuple[Cell, ...]
    kind: Literal["item", "average"] = "item"
    """``average`` for the Average row of a block."""
    role: Literal["reference", "baseline", "collapsed", "untrained"] | None = None
    """A context row (``gold`` / ``oracle`` references, the ``retrieval`` / ``noop``
    baselines), a collapsed configuration (one program for (nearly) every episode) or an
    untrained one (random init, no optimiser step: nothing learned to compare): shown, never
    marked best or top."""


@dataclass(frozen=True, slots=True)
class Block:
    """Rows sharing a label in the first column (``\\multirow`` in LaTeX)."""

    label: str | None
    rows: tuple[Row, ...]
    mark: str = ""
    """What a context or collapsed block is (``[collapsed: 1 distinct program over 12
    episodes]``), printed beside the label (LaTeX: on its own line, so the label row stays
    narrow)."""

    @property
    def full_label(self) -> str:
        """The label with its mark."""
        return " ".join(p for p in (self.label or "", self.mark) if p)


@dataclass(frozen=True, slots=True)
class Table:
    """A whole table, independent of output format."""

    id: str
    """File stem (``table1_env_blocks``)."""
    title: str
    caption: str
    block_header: str | None
    """Header of the block column, or ``None`` when the table has no block column."""
    row_header: str
    columns: tuple[Column, ...]
    blocks: tuple[Block, ...]
    top_legend: str = ""
    """What the ``top`` mark means in this table (legend text), empty when unused."""
    notes: tuple[str, ...] = ()
    """Everything a reader needs that is not what the table shows (benchmark, budget, trials,
    seeds, selection, metric definitions, ceilings): printed under the table, not in the
    caption."""
    number: str = ""
    """The number the PDF prints (``1``, ``3a``): the file name's ``tableN`` plus a letter
    when several files share N; set by :func:`vheval.report.layouts.build_tables`."""

    @property
    def footnotes(self) -> tuple[tuple[str, str], ...]:
        """(marker, text) for every non-ok status present, in a fixed order."""
        present = {c.status for b in self.blocks for r in b.rows for c in r.cells}
        marks = {"unavailable": "a", "absent": "b"}
        return tuple((marks[s], FOOTNOTES[s]) for s in ("unavailable", "absent") if s in present)

    @property
    def has_top(self) -> bool:
        """Whether any cell carries the across-blocks ``top`` mark."""
        return any(c.top for b in self.blocks for r in b.rows for c in r.cells)

    @property
    def column_groups(self) -> tuple[tuple[str | None, int], ...]:
        """Consecutive (group, span) runs over the columns (empty when no column has a group)."""
        if all(c.group is None for c in self.columns):
            return ()
        runs: list[tuple[str | None, int]] = []
        for col in self.columns:
            if runs and runs[-1][0] == col.group:
                runs[-1] = (col.group, runs[-1][1] + 1)
            else:
                runs.append((col.group, 1))
        return tuple(runs)


def make_cell(values: Sequence[float], *, decimals: int = 2, present: bool = True) -> Cell:
    """Aggregate per-trial fractions into a display cell (×100, mean ± std with ``DDOF``).

    ``values`` holds one value per trial (each already its mean over decoding seeds), ``NaN``
    where a run recorded null; any NaN makes the cell ``unavailable`` (a partial mean would
    silently mix trials). ``present=False`` or no values gives ``absent``. One trial: no std.
    Trials that are all equal at the printed precision: ``identical`` and no ± printed.

    Example:
        >>> make_cell([0.5, 0.5, 0.5]).identical, make_cell([0.5, 0.5, 0.5]).std_text
        (True, None)
        >>> make_cell([0.25, 0.75]).std_text
        '35.36'
    """
    if not present or len(values) == 0:
        return Cell("absent")
    arr = np.asarray(values, dtype=float)
    if np.isnan(arr).any():
        return Cell("unavailable", n_trials=len(arr))
    stats = mean_std(arr * 100.0, ddof=DDOF)
    mean, std = stats.mean, stats.std
    # identical as printed: trials that differ only below the table's precision (e.g. BLEU-4 of
    # 0 vs 1e-9) would otherwise show a ±0.00 that reads like agreement of independent runs
    shown = {f"{v * 100.0:.{decimals}f}" for v in arr}
    identical = len(arr) > 1 and len(shown) == 1
    return Cell(
        "ok", mean, std, len(arr),
        mean_text=f"{mean:.{decimals}f}",
        std_text=None if std is None or identical else f"{std:.{decimals}f}",
        identical=identical,
    )


def _display(cell: Cell) -> float:
    return float(cell.mean_text) if cell.status == "ok" else -math.inf


def highlight(
    blocks: Sequence[Block],
    columns: Sequence[Column],
    *,
    top_rows: Literal["average", "all", "none"],
    top_columns: Literal["all", "average"] = "all",
) -> tuple[Block, ...]:
    """Mark ``best`` (per column within each block, over item rows) and ``top`` cells.

    Args:
        top_rows: which rows compete for ``top`` across blocks: the Average rows, all rows,
            or none (no ``top`` marks).
        top_columns: whether every column gets a ``top`` mark or only Average columns.

    Higher is better for every table metric. Ties are all marked, but when every candidate
    ties there is nothing to single out and nothing is marked; likewise a lone candidate or
    an all-zero column. Context rows and columns (``role``: references, baselines, collapsed
    configurations) never compete.
    """
    out = [list(b.rows) for b in blocks]
    for j, col in enumerate(columns):
        if col.role is not None:
            continue
        for rows in out:
            items = [i for i, r in enumerate(rows) if r.kind == "item" and r.role is None
                     and r.cells[j].status == "ok"]
            shown = {_display(rows[i].cells[j]) for i in items}
            if not _comparable(shown):
                continue
            best = max(shown)
            for i in items:
                if _display(rows[i].cells[j]) == best:
                    rows[i] = _set(rows[i], j, best=True)
        if top_rows == "none" or (top_columns == "average" and col.kind != "average"):
            continue
        cand = [(b, i) for b, rows in enumerate(out) for i, r in enumerate(rows)
                if (top_rows == "all" or r.kind == "average") and r.role is None
                and r.cells[j].status == "ok"]
        values = {_display(out[b][i].cells[j]) for b, i in cand}
        if not _comparable(values):
            continue
        top = max(values)
        for b, i in cand:
            if _display(out[b][i].cells[j]) == top:
                out[b][i] = _set(out[b][i], j, top=True)
    return tuple(replace(b, rows=tuple(rows)) for b, rows in zip(blocks, out, strict=True))


def _comparable(shown: set[float]) -> bool:
    """A real comparison: two or more different displayed values, not all zero."""
    return len(shown) >= 2 and max(shown) > 0


def _set(row: Row, j: int, *, best: bool | None = None, top: bool | None = None) -> Row:
    cells = list(row.cells)
    cell = cells[j]
    cells[j] = replace(cell, best=cell.best if best is None else best,
                       top=cell.top if top is None else top)
    return replace(row, cells=tuple(cells))
