"""Render table models to LaTeX, Markdown and HTML fragments, and the tidy frame to CSV.

All text goes through Jinja2 with ``StrictUndefined`` (a template typo fails loudly). LaTeX uses
``((* *))`` / ``((( )))`` delimiters so braces stay literal; every name passes the ``tex`` filter.
HTML autoescapes; Markdown escapes table syntax and HTML. Model outputs never reach these tables
(only configuration names do), but they are escaped all the same.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import replace
from functools import cache
from pathlib import Path

import jinja2
import pandas as pd
from markupsafe import Markup, escape

from vheval.report.frame import COLUMNS
from vheval.report.shorten import short_labels
from vheval.report.table import Block, Cell, Table
from vheval.report.visible import html_text, visible

__all__ = [
    "TEMPLATES",
    "frame_to_csv",
    "md_escape",
    "render_html_table",
    "render_latex",
    "render_latex_document",
    "render_markdown",
    "render_tabular",
    "tex_escape",
]

TEMPLATES = Path(__file__).resolve().parent / "templates"

_TEX = {
    "\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
    "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}",
    "<": r"\textless{}", ">": r"\textgreater{}", "|": r"\textbar{}",
    "×": r"$\times$", "±": r"$\pm$", "–": "--", "−": "$-$", "\n": " ", "\r": " ", "\t": " ",
}
_TEX_RE = re.compile("|".join(re.escape(k) for k in _TEX))


def tex_escape(text: object) -> str:
    """Escape LaTeX's special characters (and map × ± to math) in a plain-text name.

    Control characters, bidi controls and lone surrogates become ASCII marks (``[U+001B]``,
    ``[RLO]``) first: pdflatex cannot typeset them, and they must not act on the text.
    """
    flat = re.sub("\r\n|[\r\u2028\u2029]", " ", str(text))
    return _TEX_RE.sub(lambda m: _TEX[m.group(0)], visible(flat, ascii_only=True))


_MD_RE = re.compile(r"([\\`*_\[\]|#<>&])")
_MD_HTML = {"<": "&lt;", ">": "&gt;", "&": "&amp;"}


def md_escape(text: object) -> str:
    """Escape Markdown table syntax and HTML so a name renders as the literal text.

    Whitespace runs (any line separator included) become one space; other control characters,
    bidi controls and lone surrogates become visible marks (see :mod:`vheval.report.visible`).
    """
    flat = visible(" ".join(str(text).split()))
    return _MD_RE.sub(lambda m: _MD_HTML.get(m.group(1), "\\" + m.group(1)), flat)


def _pct(value: float | None, signed: bool = False) -> str:
    """A fraction ×100 with two decimals (``n/a`` for ``None``)."""
    if value is None:
        return "n/a"
    return f"{value * 100:+.2f}" if signed else f"{value * 100:.2f}"


_MARKS = {"unavailable": "a", "absent": "b"}


def _tex_cell(cell: Cell) -> str:
    if cell.status != "ok":
        return rf"n/a\textsuperscript{{{_MARKS[cell.status]}}}"
    text = cell.mean_text if cell.std_text is None else rf"{cell.mean_text}$\pm${cell.std_text}"
    if cell.top:
        return rf"\textcolor{{orange}}{{\textbf{{{text}}}}}"
    if cell.best:
        return rf"\textbf{{{text}}}"
    return text


def _md_cell(cell: Cell) -> str:
    if cell.status != "ok":
        return f"n/a<sup>{_MARKS[cell.status]}</sup>"
    text = cell.mean_text if cell.std_text is None else f"{cell.mean_text}±{cell.std_text}"
    if cell.top:
        return f"***{text}***"
    if cell.best:
        return f"**{text}**"
    return text


def _html_cell(cell: Cell) -> Markup:
    if cell.status != "ok":
        return Markup('<span class="na">n/a<sup>{}</sup></span>').format(_MARKS[cell.status])
    text = cell.mean_text if cell.std_text is None else f"{cell.mean_text} ± {cell.std_text}"
    cls = "top" if cell.top else "best" if cell.best else ""
    if cls:
        return Markup('<span class="{}">{}</span>').format(cls, text)
    return escape(text)


#: untrusted texts longer than this (characters) collapse in the HTML report
LONG_TEXT = 600
_SHORT = 120


def _visible_plain(value: object) -> object:
    return value if isinstance(value, Markup) or not isinstance(value, str) else visible(value)


def _short(text: object) -> Markup:
    """One-line untrusted text (a summary line): cut at 120 characters, the whole on hover."""
    raw = "" if text is None else str(text)
    if len(raw) <= _SHORT:
        return html_text(raw)
    return Markup('<span title="{}">{}… <span class="muted">(+{} characters)</span></span>').format(
        visible(raw), html_text(raw[:_SHORT]), f"{len(raw) - _SHORT:,}")


@cache
def _env(kind: str) -> jinja2.Environment:
    common: dict[str, object] = {
        "loader": jinja2.FileSystemLoader(str(TEMPLATES)),
        "undefined": jinja2.StrictUndefined,
        "trim_blocks": True,
        "lstrip_blocks": True,
        "keep_trailing_newline": True,
    }
    if kind == "latex":
        env = jinja2.Environment(
            block_start_string="((*", block_end_string="*))",
            variable_start_string="(((", variable_end_string=")))",
            comment_start_string="((=", comment_end_string="=))",
            autoescape=False, **common,  # type: ignore[arg-type]
        )
        env.filters["tex"] = tex_escape
        env.filters["tex_cell"] = _tex_cell
    elif kind == "md":
        env = jinja2.Environment(autoescape=False, **common)  # type: ignore[arg-type]
        env.filters["md"] = md_escape
        env.filters["md_cell"] = _md_cell
        env.filters["pct"] = _pct
    else:
        # finalize: every plain string printed by any template (attributes too) has its control
        # characters made visible before it is escaped; ``ut``/``ut_long`` add <bdi> isolation
        env = jinja2.Environment(autoescape=True, finalize=_visible_plain,
                                 **common)  # type: ignore[arg-type]
        env.filters["html_cell"] = _html_cell
        env.filters["ut"] = html_text
        env.filters["ut_long"] = lambda text: html_text(text, collapse_over=LONG_TEXT)
        env.filters["ut_short"] = _short
    return env


#: most body rows (block headers included) in one float: a longer table continues in the next
#: float with the same number (caption's \ContinuedFloat), so no row runs off the page
ROWS_PER_PART = 36


def _has(table: Table, what: str) -> bool:
    return any(getattr(c, what) for b in table.blocks for r in b.rows for c in r.cells)


def marks_legend(table: Table, *, bold: str, top: str) -> str:
    """What the marks present mean (empty when nothing is marked)."""
    parts = []
    if _has(table, "best"):
        parts.append(f"{bold}: best in its column within a block (learned, non-collapsed "
                     "rows only)")
    if table.has_top:
        parts.append(f"{top}: {table.top_legend}")
    return ("; ".join(parts) + ".") if parts else ""


def _parts(table: Table) -> list[tuple[Block, ...]]:
    """The blocks split into runs of at most :data:`ROWS_PER_PART` rows (a block is never
    split unless it alone is longer)."""
    parts: list[list[Block]] = [[]]
    size = 0
    header = 2 if table.block_header is not None else 0
    for block in table.blocks:
        rows = list(block.rows)
        while rows:
            room = ROWS_PER_PART - size - header
            if room < min(len(rows), 4) and parts[-1]:
                parts.append([])
                size, room = 0, ROWS_PER_PART - header
            take, rows = rows[:room], rows[room:]
            parts[-1].append(replace(block, rows=tuple(take)))
            size += len(take) + header
    return [tuple(p) for p in parts if p]


def render_tabular(table: Table, blocks: Sequence[Block] | None = None) -> str:
    r"""The bare ``tabular`` (booktabs, xcolor): what a paper ``\input``-s inside its own
    ``table`` and ``\resizebox``; all rows unless ``blocks`` is given."""
    return _env("latex").get_template("tabular.tex.j2").render(
        table=table, blocks=table.blocks if blocks is None else blocks)


def render_latex(table: Table) -> str:
    """The table as floats (caption, label, tabular scaled to the text width, notes); a long
    table continues over several floats with one number. Needs booktabs, xcolor, adjustbox
    and caption."""
    parts = [render_tabular(table, p) for p in _parts(table)]
    marks = marks_legend(table, bold="Bold", top="orange bold")
    return _env("latex").get_template("table.tex.j2").render(table=table, parts=parts,
                                                              marks=marks)


def render_latex_document(tables: Sequence[Table]) -> str:
    """A standalone document holding every table, compilable with pdflatex; each table
    printed with the number its file name carries (``table3_...`` -> Table 3a / 3b)."""
    bodies = [(t.number or t.id, render_latex(t)) for t in tables]
    return _env("latex").get_template("document.tex.j2").render(bodies=bodies)


#: the paragraph report.md opens with: how to put a table into a paper
LATEX_USAGE = (
    "Using the LaTeX tables: `tables/<id>.tex` is a ready float (caption, label `tab:<id>`, "
    "the tabular scaled to the text width, notes; long tables continue over several floats "
    "with one number) and needs `\\usepackage{booktabs,xcolor,adjustbox,caption}`. "
    "`tables/<id>_tabular.tex` is the bare `tabular` only, for your own float: "
    "`\\begin{table}\\caption{...}\\resizebox{\\linewidth}{!}{\\input{tables/<id>_tabular.tex}}"
    "\\end{table}` (needs booktabs and xcolor). `tables.tex` compiles every table with "
    "pdflatex; its table numbers are the file names' (Table 3b = the second `table3_` file).")


def render_markdown(tables: Sequence[Table], *, title: str = "vheval report",
                    usage: bool = False) -> str:
    """GitHub-flavoured Markdown (for ``$GITHUB_STEP_SUMMARY``); ``usage`` adds how to use
    the LaTeX files (report.md)."""
    template = _env("md").get_template("table.md.j2")
    parts = [f"## {md_escape(title)}\n\n"] + ([LATEX_USAGE + "\n\n"]
                                               if usage else [])
    parts += [template.render(table=t, marks=marks_legend(
        t, bold="**bold**", top="***bold italic***")) for t in tables]
    return "".join(parts)


def render_md_template(name: str, **context: object) -> str:
    """Render any Markdown template (``md``/``pct`` filters available)."""
    return _env("md").get_template(name).render(**context)


#: how the marks line names each row role (Row.role)
_ROLE_NAMES = {"reference": "references", "baseline": "baselines",
               "collapsed": "collapsed configurations (one program for nearly every episode)",
               "untrained": "untrained models"}


def _html_marks(table: Table) -> list[tuple[str, str, str]]:
    """(CSS class, word, meaning) of each mark the table uses: the legend line under it."""
    cells = [c for b in table.blocks for r in b.rows for c in r.cells]
    marks = []
    if any(c.best for c in cells):
        where = " within its block" if table.block_header is not None else ""
        marks.append(("best", "bold", f"best in its column{where}"))
    if table.has_top:
        marks.append(("top", "orange bold", table.top_legend or "best across blocks"))
    roles = sorted({r.role for b in table.blocks for r in b.rows if r.role})
    if roles:
        names = ", ".join(_ROLE_NAMES.get(r, r) for r in roles)
        marks.append(("ctx", "grey italic rows", f"{names}: shown for context, never marked"))
    return marks


def render_html_table(table: Table) -> Markup:
    """A sortable ``<table>`` fragment (autoescaped) for the HTML report: sticky label
    columns with short labels (the whole label on hover), and a line explaining its marks."""
    labels = [b.label for b in table.blocks if b.label is not None]
    rows = [r.label for b in table.blocks for r in b.rows]
    short = {**short_labels(labels), **short_labels(rows)}
    wide = max((len(short[r]) for r in rows), default=0) > 20  # row labels get the room
    return Markup(_env("html").get_template("table.html.j2").render(
        table=table, short=short, marks=_html_marks(table), wide_rows=wide))


def html_env() -> jinja2.Environment:
    """The autoescaping HTML environment (shared with the report page)."""
    return _env("html")


def frame_to_csv(frame: pd.DataFrame) -> str:
    """The tidy frame as CSV, columns in :data:`COLUMNS` order, unavailable values empty.

    Text is kept as it is (CSV is data), except a lone surrogate, which UTF-8 cannot hold: it is
    written as its escape (``\\ud800``).
    """
    cols = [c for c in COLUMNS if c in frame.columns]
    ordered = frame[cols].sort_values(
        ["sum", "apm", "objective", "regime", "env", "split", "seed", "target", "metric"],
        kind="stable")
    text = str(ordered.to_csv(index=False, lineterminator="\n"))
    return text.encode("utf-8", "backslashreplace").decode("utf-8")
