"""``vheval report``, ``vheval tables`` and ``vheval compare`` (the CI gate).

Thin: parse options, call one ``vheval.report`` function, render. Exit codes: 0 ok, 1 a
significant regression (compare) or a data error, 2 a usage error (``ConfigError``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table as RichTable
from vheval_cli._common import console, err_console

__all__ = ["register"]

OutOpt = Annotated[Path, typer.Option("--out", help="Output directory.")]


def report(
    runs: Annotated[list[Path], typer.Argument(help="Run directories or scores.json files.")],
    out: OutOpt,
    format: Annotated[str, typer.Option("--format", help="Comma list of latex,html,md,csv.")
                      ] = "latex,html,md,csv",
    title: Annotated[str, typer.Option(help="Report title.")] = "vheval report",
    images_from: Annotated[list[Path] | None, typer.Option(
        "--images-from", help="Folder of pre-rendered observations the HTML may inline "
                              "(repeatable; run directories are always allowed).")] = None,
    separate: Annotated[bool, typer.Option(
        "--separate", help="Runs on different benchmarks, semantics profiles or episode sets "
                           "get their own tables (OUT/<benchmark>-<semantics>/); without it "
                           "such runs are refused (exit 2).")] = False,
) -> None:
    """Tables (LaTeX, Markdown, CSV) and the self-contained HTML report from run directories."""
    from vheval.report import write_report

    result = write_report(runs, out, formats=format.split(","), title=title,
                          image_roots=images_from or (), separate=separate)
    for path in result.files:
        console.print(str(path), highlight=False)
    for table_id, reason in result.skipped:
        err_console.print(f"skipped {table_id}: {reason}", highlight=False)


def tables(
    grid: Annotated[Path, typer.Option("--grid", help="Grid TOML (see reports/demo_grid.toml).")],
    out: OutOpt,
    format: Annotated[str, typer.Option("--format", help="Comma list of latex,html,md,csv.")
                      ] = "latex,html,md,csv",
) -> None:
    """Run (or reuse) every run a grid needs, then write all tables, the HTML and the manifest."""
    from vheval.report.grid import run_grid

    result = run_grid(grid, out, formats=format.split(","))
    console.print(f"{len(result.cells)} cell(s), {result.n_reused} reused; wrote "
                  f"{len(result.report.files)} file(s) under {result.report.out}", highlight=False)


def compare(
    baseline: Annotated[str, typer.Argument(
        help="Baseline run directory or scores.json; several trials of one configuration as a "
             "comma list or a quoted glob ('runs/il-seed-*').")],
    current: Annotated[str, typer.Argument(
        help="Current run directory or scores.json (or its trials, as for BASELINE).")],
    metric: Annotated[list[str] | None, typer.Option(
        "--metric", help="Metric to gate on (repeatable; TARGET.METRIC to disambiguate).")] = None,
    tolerance: Annotated[float, typer.Option(
        help="Allowed drop, in the metric's units (0.01 = one table point).")] = 0.0,
    alpha: Annotated[float, typer.Option(help="1 - confidence level of the interval.")] = 0.05,
    markdown: Annotated[Path | None, typer.Option(
        help="Also write the comparison as Markdown (e.g. $GITHUB_STEP_SUMMARY).")] = None,
    seed: Annotated[int, typer.Option(help="Bootstrap seed.")] = 0,
) -> None:
    """Compare CURRENT with BASELINE; exit 1 when a metric is significantly worse.

    Episodes are paired; with several trials on a side its trials are resampled too (the
    caption says which bootstrap ran)."""
    from vheval.report import compare_runs, render_comparison_markdown

    result = compare_runs(baseline, current, metrics=metric, tolerance=tolerance, alpha=alpha,
                          seed=seed)
    if markdown is not None:
        with markdown.open("a", encoding="utf-8") as handle:
            handle.write(render_comparison_markdown(result))
    console.print(_rich(result))
    if not result.ok:
        listed = ", ".join(f"{r.target}.{r.metric}@{r.env}" for r in result.regressions)
        err_console.print(f"[bold red]regression:[/] {listed}", highlight=False)
        raise typer.Exit(1)
    console.print("no significant regression", highlight=False)


def _rich(result: Any) -> RichTable:
    def pct(v: float | None, signed: bool = False) -> str:
        return "n/a" if v is None else (f"{v * 100:+.2f}" if signed else f"{v * 100:.2f}")

    table = RichTable(title=f"{result.current} vs {result.baseline} (×100)", caption=result.note)
    for col in ("target", "metric", "env", "baseline", "current", "delta", "interval", "verdict"):
        table.add_column(col, justify="right" if col in ("baseline", "current", "delta") else
                         "left")
    for r in result.rows:
        interval = "—" if r.low is None else f"[{pct(r.low, True)}, {pct(r.high, True)}]"
        style = "bold red" if r.verdict == "regression" else None
        table.add_row(r.target, r.metric, r.env, pct(r.baseline), pct(r.current),
                      pct(r.delta, True), interval, r.verdict, style=style)
    return table


def register(app: typer.Typer, *, data: typer.Typer, bench: typer.Typer, setup: typer.Typer,
             train: typer.Typer) -> None:
    """Add ``report``, ``tables`` and ``compare`` to the root app."""
    app.command("report")(report)
    app.command("tables")(tables)
    app.command("compare")(compare)
