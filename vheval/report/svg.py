"""Tiny inline-SVG charts for the HTML report (no matplotlib, no network).

Each function returns escaped ``Markup``: every label passes ``markupsafe.escape`` after its
control characters are made visible (:func:`vheval.report.visible.visible`). Numbers are
on a 0..``y_max`` scale (the report passes ×100 values).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from markupsafe import Markup
from markupsafe import escape as _escape

from vheval.report.visible import visible

__all__ = ["PALETTE", "LineSeries", "Series", "bar_chart", "line_chart"]


def escape(text: object) -> Markup:
    """Escape a label for SVG, with control and bidi characters shown visibly."""
    return _escape(visible(text))

#: colour-blind-safe palette (Okabe–Ito)
PALETTE = ("#0072B2", "#E69F00", "#009E73", "#CC79A7", "#56B4E9", "#D55E00", "#F0E442",
           "#000000")

_W, _H = 760, 300
_L, _R, _T, _B = 56, 16, 28, 64


@dataclass(frozen=True, slots=True)
class Series:
    """One bar series: a value (and optional error half-width) per group, ``None`` = no bar."""

    label: str
    values: tuple[float | None, ...]
    errors: tuple[float | None, ...]


@dataclass(frozen=True, slots=True)
class LineSeries:
    """One line: (x, y, n) points, ``n`` shown in the tooltip."""

    label: str
    points: tuple[tuple[float, float, int], ...]


def _nice_max(value: float) -> float:
    if value <= 0 or not math.isfinite(value):
        return 1.0
    exp = 10 ** math.floor(math.log10(value))
    for step in (1, 2, 2.5, 5, 10):
        if step * exp >= value:
            return float(step * exp)
    return float(10 * exp)


def _axes(y_max: float, y_label: str, title: str) -> list[str]:
    parts = [f'<text x="{_L}" y="16" class="t">{escape(title)}</text>']
    plot_h = _H - _T - _B
    for k in range(6):  # five intervals: 0..100 by 20, 0..25 by 5, 0..10 by 2
        v = y_max * k / 5
        y = _T + plot_h - plot_h * k / 5
        parts.append(f'<line x1="{_L}" y1="{y:.1f}" x2="{_W - _R}" y2="{y:.1f}" class="g"/>')
        parts.append(f'<text x="{_L - 6}" y="{y + 4:.1f}" class="yl">{v:g}</text>')
    parts.append(f'<text x="14" y="{_T + plot_h / 2:.1f}" class="ax" '
                 f'transform="rotate(-90 14 {_T + plot_h / 2:.1f})">{escape(y_label)}</text>')
    return parts


def _legend(labels: Sequence[str]) -> list[str]:
    parts = []
    x = _L
    for i, label in enumerate(labels):
        colour = PALETTE[i % len(PALETTE)]
        parts.append(f'<rect x="{x}" y="{_H - 18}" width="10" height="10" fill="{colour}"/>')
        parts.append(f'<text x="{x + 14}" y="{_H - 9}" class="lg">{escape(label)}</text>')
        x += 24 + 7 * len(label)
    return parts


def bar_chart(groups: Sequence[str], series: Sequence[Series], *, title: str, y_label: str,
              y_max: float | None = None) -> Markup:
    """Grouped bars with error bars (±errors), one colour per series."""
    tops = [v + (e or 0.0) for s in series for v, e in zip(s.values, s.errors, strict=True)
            if v is not None]
    ymax = y_max if y_max is not None else _nice_max(max(tops, default=1.0))
    plot_w, plot_h = _W - _L - _R, _H - _T - _B
    parts = _axes(ymax, y_label, title)
    n_groups, n_series = max(len(groups), 1), max(len(series), 1)
    gw = plot_w / n_groups
    bw = gw * 0.8 / n_series
    for g, group in enumerate(groups):
        x0 = _L + g * gw + gw * 0.1
        parts.append(f'<text x="{_L + g * gw + gw / 2:.1f}" y="{_T + plot_h + 16}" '
                     f'class="xl">{escape(group)}</text>')
        for s, ser in enumerate(series):
            value, err = ser.values[g], ser.errors[g]
            if value is None:
                continue
            h = plot_h * min(value, ymax) / ymax
            x = x0 + s * bw
            y = _T + plot_h - h
            tip = f"{ser.label} · {group}: {value:.2f}" + ("" if err is None else f" ± {err:.2f}")
            parts.append(f'<rect x="{x:.1f}" y="{y:.1f}" width="{bw * 0.92:.1f}" '
                         f'height="{h:.1f}" fill="{PALETTE[s % len(PALETTE)]}">'
                         f'<title>{escape(tip)}</title></rect>')
            if err is not None and err > 1e-9:
                cx = x + bw * 0.46
                lo = _T + plot_h - plot_h * max(value - err, 0.0) / ymax
                hi = _T + plot_h - plot_h * min(value + err, ymax) / ymax
                parts.append(f'<line x1="{cx:.1f}" y1="{lo:.1f}" x2="{cx:.1f}" y2="{hi:.1f}" '
                             f'class="eb"/>')
                for yy in (lo, hi):
                    parts.append(f'<line x1="{cx - 3:.1f}" y1="{yy:.1f}" x2="{cx + 3:.1f}" '
                                 f'y2="{yy:.1f}" class="eb"/>')
    parts += _legend([s.label for s in series])
    return _svg(parts, title)


def line_chart(series: Sequence[LineSeries], *, title: str, x_label: str, y_label: str,
               y_max: float = 100.0) -> Markup:
    """Lines with point markers over a numeric x axis."""
    xs = [p[0] for s in series for p in s.points]
    x_min, x_max = (min(xs), max(xs)) if xs else (0.0, 1.0)
    if x_max == x_min:
        x_min, x_max = x_min - 1, x_max + 1
    plot_w, plot_h = _W - _L - _R, _H - _T - _B
    parts = _axes(y_max, y_label, title)

    def px(x: float) -> float:
        return _L + plot_w * (x - x_min) / (x_max - x_min)

    def py(y: float) -> float:
        return _T + plot_h - plot_h * min(y, y_max) / y_max

    for x in sorted(set(xs)):
        parts.append(f'<text x="{px(x):.1f}" y="{_T + plot_h + 16}" class="xl">{x:g}</text>')
    parts.append(f'<text x="{_L + plot_w / 2:.1f}" y="{_T + plot_h + 34}" class="ax">'
                 f'{escape(x_label)}</text>')
    for s, ser in enumerate(series):
        colour = PALETTE[s % len(PALETTE)]
        pts = sorted(ser.points)
        if len(pts) > 1:
            path = " ".join(f"{px(x):.1f},{py(y):.1f}" for x, y, _ in pts)
            parts.append(f'<polyline points="{path}" fill="none" stroke="{colour}" '
                         f'stroke-width="2"/>')
        for x, y, n in pts:
            tip = f"{ser.label} · {x:g}: {y:.2f} (n={n})"
            parts.append(f'<circle cx="{px(x):.1f}" cy="{py(y):.1f}" r="3.5" fill="{colour}">'
                         f'<title>{escape(tip)}</title></circle>')
    parts += _legend([s.label for s in series])
    return _svg(parts, title)


def _svg(parts: list[str], title: str) -> Markup:
    body = "".join(parts)
    return Markup(f'<svg viewBox="0 0 {_W} {_H}" '
                  f'role="img" aria-label="{escape(title)}" class="chart">{body}</svg>')
