"""Reports: the tidy frame of run results, the paper's tables (LaTeX, HTML, Markdown, CSV), the
self-contained HTML report, run-vs-baseline comparison and grid regeneration.

Design notes: docs/design/report.md. Nothing here imports ``vheval.models`` or re-scores runs.
"""

from vheval.report.build import FORMATS, ReportFiles, parse_formats, write_report
from vheval.report.compare import Comparison, MetricDelta, compare_runs, render_comparison_markdown
from vheval.report.frame import COLUMNS, SCHEMA_VERSION, load_frame, read_scores, resolve_source
from vheval.report.layouts import LAYOUTS, TableSet, build_tables
from vheval.report.render import (
    frame_to_csv,
    render_html_table,
    render_latex,
    render_latex_document,
    render_markdown,
)
from vheval.report.table import Block, Cell, Column, Row, Table

__all__ = [
    "COLUMNS",
    "FORMATS",
    "LAYOUTS",
    "SCHEMA_VERSION",
    "Block",
    "Cell",
    "Column",
    "Comparison",
    "MetricDelta",
    "ReportFiles",
    "Row",
    "Table",
    "TableSet",
    "build_tables",
    "compare_runs",
    "frame_to_csv",
    "load_frame",
    "parse_formats",
    "read_scores",
    "render_comparison_markdown",
    "render_html_table",
    "render_latex",
    "render_latex_document",
    "render_markdown",
    "resolve_source",
    "write_report",
]
