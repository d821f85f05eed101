"""Tiny inline-SVG charts for the HTML report (no matplotlib, no network).

Two primitives, both drawn for small multiples (one chart per configuration, or one row per
configuration) so no chart needs a colour per series: :func:`hbar_chart` (horizontal bars, one
labelled row each, so category labels can never overlap) and :func:`line_chart` (one series over
a numeric x axis, ticks thinned to fit). Values are table cells (:class:`~vheval.report.table.Cell`,
×100): a bar is the cell's mean, its whisker ± the cell's std across trials, its tooltip
(``<title>``) the full label, mean ± std and n. Every label passes ``markupsafe.escape`` after its
control characters are made visible (:func:`vheval.report.visible.visible`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from markupsafe import Markup
from markupsafe import escape as _escape

from vheval.report.table import Cell
from vheval.report.visible import visible

__all__ = ["CHAR_W", "ROLE_COLOURS", "Bar", "Point", "fit", "hbar_chart", "line_chart"]


def escape(text: object) -> Markup:
    """Escape a label for SVG, with control and bidi characters shown visibly."""
    return _escape(visible(text))


#: bar colour per row role (Okabe-Ito: colour-blind safe): learned models blue, references
#: (gold program, oracle summary) grey, baselines (retrieval, the empty program) orange,
#: collapsed configurations purple, untrained models light blue
ROLE_COLOURS: dict[str | None, str] = {None: "#0072B2", "reference": "#8C8C8C",
                                       "baseline": "#E69F00", "collapsed": "#CC79A7",
                                       "untrained": "#56B4E9"}

#: a generous average advance of an 11 px sans-serif character: labels are cut to fit with it
CHAR_W = 6.6
_ROW = 20
_FONT = 11


def fit(text: str, width: float) -> str:
    """``text`` cut (with "…") to at most ``width`` px at :data:`CHAR_W` per character."""
    room = max(int(width / CHAR_W), 2)
    return text if len(text) <= room else text[:room - 1].rstrip() + "…"


def _tip(label: str, cell: Cell, note: str) -> str:
    if cell.status != "ok":
        return f"{label}: n/a ({cell.status})"
    value = cell.mean_text if cell.std_text is None else f"{cell.mean_text} ± {cell.std_text}"
    n = f"n = {cell.n_trials} trial{'s' if cell.n_trials != 1 else ''}"
    if cell.identical:
        n += ", identical"
    return f"{label}: {value} ({n}{'; ' + note if note else ''})"


@dataclass(frozen=True, slots=True)
class Bar:
    """One row of a horizontal bar chart."""

    label: str
    """Drawn left of the bar (cut to fit; the whole in the tooltip)."""
    cell: Cell
    colour: str = ROLE_COLOURS[None]
    tooltip: str = ""
    """Tooltip label (default: ``label``)."""
    note: str = ""
    """Appended to the tooltip (e.g. how many episodes)."""
    data: tuple[tuple[str, str], ...] = ()
    """``data-*`` attributes of the bar (what it shows, for scripts and tests)."""


def _data(attrs: Sequence[tuple[str, str]]) -> str:
    return "".join(f' data-{k}="{escape(v)}"' for k, v in attrs)


def _ticks(lo: float, hi: float, room: float, min_gap: float) -> list[float]:
    """Nice tick values in [lo, hi], at least ``min_gap`` px apart over ``room`` px."""
    span = hi - lo
    if span <= 0:
        return [lo]
    for step in (1, 2, 5, 10, 20, 25, 50, 100, 200, 500, 1000):
        if room * step / span >= min_gap:
            break
    first = math.ceil(lo / step) * step
    out = []
    v = float(first)
    while v <= hi + 1e-9:
        out.append(v)
        v += step
    return out


def hbar_chart(bars: Sequence[Bar], *, title: str, x_label: str, width: int = 760,
               label_width: int = 120, x_max: float = 100.0) -> Markup:
    """Horizontal bars, one labelled row each, ± std whiskers, the mean printed at the bar.

    ``title`` is drawn above the bars (and is the chart's accessible name); pass ``""`` when
    the caller prints it outside the SVG (small multiples) and give ``x_label`` instead.
    """
    top = 24 if title else 6
    left, right = label_width, 48
    plot_w = width - left - right
    height = top + _ROW * len(bars) + 34
    base = top + _ROW * len(bars)
    parts = [f'<text x="4" y="15" class="t">{escape(fit(title, width - 8))}</text>'] if title else []
    for v in _ticks(0.0, x_max, plot_w, 36):
        x = left + plot_w * v / x_max
        parts.append(f'<line x1="{x:.1f}" y1="{top - 2}" x2="{x:.1f}" y2="{base}" class="g"/>')
        parts.append(f'<text x="{x:.1f}" y="{base + 13}" class="xl">{v:g}</text>')
    parts.append(f'<text x="{left + plot_w / 2:.1f}" y="{base + 28}" class="ax">'
                 f'{escape(fit(x_label, plot_w))}</text>')
    for i, bar in enumerate(bars):
        y = top + i * _ROW
        mid = y + _ROW / 2
        tip = escape(_tip(bar.tooltip or bar.label, bar.cell, bar.note))
        parts.append(f'<g class="row"><title>{tip}</title>'
                     f'<text x="{left - 6}" y="{mid + 4:.1f}" class="yl">'
                     f'{escape(fit(bar.label, left - 10))}</text>')
        cell = bar.cell
        if cell.status != "ok" or cell.mean is None:
            parts.append(f'<text x="{left + 4}" y="{mid + 4:.1f}" class="na">n/a</text></g>')
            continue
        value = min(max(cell.mean, 0.0), x_max)
        w = plot_w * value / x_max
        parts.append(f'<rect x="{left}" y="{y + 3}" width="{w:.1f}" height="{_ROW - 6}" '
                     f'fill="{bar.colour}" class="bar" data-mean="{escape(cell.mean_text)}"'
                     f' data-std="{escape(cell.std_text or "")}" data-n="{cell.n_trials}"'
                     f'{_data(bar.data)}/>')
        end = left + w
        if cell.std is not None and cell.std > 1e-9 and not cell.identical:
            lo = left + plot_w * max(value - cell.std, 0.0) / x_max
            hi = left + plot_w * min(value + cell.std, x_max) / x_max
            parts.append(f'<line x1="{lo:.1f}" y1="{mid:.1f}" x2="{hi:.1f}" y2="{mid:.1f}" '
                         f'class="eb"/>')
            for xx in (lo, hi):
                parts.append(f'<line x1="{xx:.1f}" y1="{mid - 4:.1f}" x2="{xx:.1f}" '
                             f'y2="{mid + 4:.1f}" class="eb"/>')
            end = max(end, hi)
        parts.append(f'<text x="{end + 4:.1f}" y="{mid + 4:.1f}" class="v">'
                     f'{escape(cell.mean_text)}</text></g>')
    return _svg(parts, title or x_label, width, height)


@dataclass(frozen=True, slots=True)
class Point:
    """One point of a line chart: a cell at a numeric x."""

    x: float
    cell: Cell
    note: str = ""


def line_chart(points: Sequence[Point], *, x_label: str, y_label: str, width: int = 360,
               height: int = 200, y_max: float = 100.0, colour: str = ROLE_COLOURS[None],
               label: str = "") -> Markup:
    """One series (points joined in x order, ± std whiskers) over a numeric x axis whose tick
    labels are thinned so that they never overlap. ``label`` prefixes each tooltip."""
    left, right, top, bottom = 40, 12, 8, 40
    plot_w, plot_h = width - left - right, height - top - bottom
    pts = sorted((p for p in points if p.cell.status == "ok" and p.cell.mean is not None),
                 key=lambda p: p.x)
    xs = [p.x for p in pts]
    x_min, x_max = (min(xs), max(xs)) if xs else (0.0, 1.0)
    if x_max == x_min:
        x_min, x_max = x_min - 1, x_max + 1

    def px(x: float) -> float:
        return left + plot_w * (x - x_min) / (x_max - x_min)

    def py(y: float) -> float:
        return top + plot_h - plot_h * min(max(y, 0.0), y_max) / y_max

    parts = []
    for v in _ticks(0.0, y_max, plot_h, 18):
        parts.append(f'<line x1="{left}" y1="{py(v):.1f}" x2="{width - right}" y2="{py(v):.1f}" '
                     f'class="g"/>')
        parts.append(f'<text x="{left - 4}" y="{py(v) + 4:.1f}" class="yl">{v:g}</text>')
    for v in _ticks(x_min, x_max, plot_w, 30):
        parts.append(f'<text x="{px(v):.1f}" y="{top + plot_h + 14}" class="xl">{v:g}</text>')
    parts.append(f'<text x="{left + plot_w / 2:.1f}" y="{top + plot_h + 30}" class="ax">'
                 f'{escape(fit(x_label, plot_w))}</text>')
    parts.append(f'<text x="10" y="{top + plot_h / 2:.1f}" class="ax" '
                 f'transform="rotate(-90 10 {top + plot_h / 2:.1f})">'
                 f'{escape(fit(y_label, plot_h))}</text>')
    if len(pts) > 1:
        path = " ".join(f"{px(p.x):.1f},{py(p.cell.mean or 0.0):.1f}" for p in pts)
        parts.append(f'<polyline points="{path}" fill="none" stroke="{colour}" '
                     f'stroke-width="1.5"/>')
    for p in pts:
        cell = p.cell
        mean = cell.mean or 0.0
        x, y = px(p.x), py(mean)
        if cell.std is not None and cell.std > 1e-9 and not cell.identical:
            lo, hi = py(mean - cell.std), py(mean + cell.std)
            parts.append(f'<line x1="{x:.1f}" y1="{lo:.1f}" x2="{x:.1f}" y2="{hi:.1f}" '
                         f'class="eb"/>')
        tip = _tip(f"{label + ' · ' if label else ''}{x_label} {p.x:g}", cell, p.note)
        parts.append(f'<circle cx="{x:.1f}" cy="{y:.1f}" r="3" fill="{colour}" class="pt" '
                     f'data-x="{p.x:g}" data-mean="{escape(cell.mean_text)}">'
                     f'<title>{escape(tip)}</title></circle>')
    return _svg(parts, x_label, width, height)


def _svg(parts: list[str], title: str, width: int, height: int) -> Markup:
    body = "".join(parts)
    return Markup(f'<svg viewBox="0 0 {width} {height}" width="{width}" height="{height}" '
                  f'role="img" aria-label="{escape(title)}" class="chart">{body}</svg>')
