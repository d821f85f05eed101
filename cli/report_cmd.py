"""``vheval report``, ``vheval tables`` and ``vheval compare`` (the CI gate).

Thin: parse options, call one ``vheval.report`` function, render. Exit codes: 0 ok, 1 a
significant regression (compare) or a data error, 2 a usage error (``ConfigError``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table as RichTable
from vheval_cli._common import (
    AddressOpt,
    BackendOpt,
    ShardsOpt,
    console,
    err_console,
    finite_in,
    seed_option,
)

from vheval.terminal import styled

__all__ = ["register"]

OutOpt = Annotated[Path, typer.Option("--out", help="Output directory (a folder vheval did not "
                                      "write is refused unless --force).")]
ForceOpt = Annotated[bool, typer.Option(
    "--force", help="Write into an existing folder vheval did not write (same-named files "
                    "are replaced).")]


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
    max_episodes: Annotated[int, typer.Option(
        "--max-episodes", min=1, help="Most episodes in the HTML episode browser, shared "
                                      "evenly by the runs.")] = 1000,
    force: ForceOpt = False,
) -> None:
    """Tables (LaTeX, Markdown, CSV) and the self-contained HTML report from run directories."""
    from vheval.report import write_report

    result = write_report(runs, out, formats=format.split(","), title=title,
                          image_roots=images_from or (), separate=separate,
                          max_episodes=max_episodes, force=force)
    for path in result.files:
        console.print(str(path), highlight=False)
    for table_id, reason in result.skipped:
        err_console.print(f"skipped {table_id}: {reason}", highlight=False)


def tables(
    grid: Annotated[Path, typer.Option("--grid", help="Grid TOML (see reports/demo_grid.toml).")],
    out: OutOpt,
    format: Annotated[str, typer.Option("--format", help="Comma list of latex,html,md,csv.")
                      ] = "latex,html,md,csv",
    backend: BackendOpt = "local",
    address: AddressOpt = None,
    shards: ShardsOpt = None,
    force: ForceOpt = False,
) -> None:
    """Run (or reuse) every run a grid needs, then write all tables, the HTML and the manifest."""
    from vheval.fileio import claim_output_dir
    from vheval.pipeline.backends import make_backend
    from vheval.report.grid import run_grid

    claim_output_dir(out, kind="report", force=force, inputs=[grid])  # before a backend starts
    where = make_backend(backend, address=address, shards=shards)
    result = run_grid(grid, out, formats=format.split(","),
                      backend=None if where.name == "local" else where, force=force)
    console.print(f"{len(result.cells)} cell(s), {result.n_reused} reused; wrote "
                  f"{len(result.report.files)} file(s) under {result.report.out}", highlight=False)


def compare(
    baseline: Annotated[str, typer.Argument(
        help="Baseline run directory or scores.json (always that path, whatever characters it "
             "holds); with --trials, a quoted glob naming the trials of one configuration.")],
    current: Annotated[str, typer.Argument(
        help="Current run directory or scores.json (or, with --trials, its trials' glob).")],
    trials: Annotated[bool, typer.Option(
        "--trials", help="Read BASELINE and CURRENT as glob patterns ('runs/il-seed-*'), each "
                         "naming the trials (training seeds) of one configuration.")] = False,
    metric: Annotated[list[str] | None, typer.Option(
        "--metric", help="Metric to gate on (repeatable; TARGET.METRIC to disambiguate).")] = None,
    tolerance: Annotated[float, typer.Option(
        help="Allowed drop, in the metric's units (0.01 = one table point).",
        callback=finite_in(0))] = 0.0,
    alpha: Annotated[float, typer.Option(help="1 - confidence level of the interval.",
                                         callback=finite_in(0, 1, low_open=True,
                                                            high_open=True))] = 0.05,
    markdown: Annotated[Path | None, typer.Option(
        help="Also write the comparison as Markdown (e.g. $GITHUB_STEP_SUMMARY).")] = None,
    seed: Annotated[int, seed_option("Bootstrap seed.")] = 0,
) -> None:
    """Compare CURRENT with BASELINE; exit 1 when a metric is significantly worse.

    Episodes are paired; with several trials on a side its trials are resampled too (the
    caption says which bootstrap ran). The directories read are printed first."""
    from vheval.report import compare_runs, render_comparison_markdown
    from vheval.report.compare import expand_side, expand_trials

    sides = [expand_trials(s) if trials else expand_side(s) for s in (baseline, current)]
    if markdown is not None:
        _check_markdown(markdown, sides)
    result = compare_runs(sides[0], sides[1], metrics=metric, tolerance=tolerance, alpha=alpha,
                          seed=seed)
    for label, runs in (("baseline", result.baseline_runs), ("current", result.current_runs)):
        console.print(f"{label} ({len(runs)} run{'s' if len(runs) != 1 else ''} read): "
                      + ", ".join(runs), highlight=False, markup=False, soft_wrap=True)
    if markdown is not None:
        from vheval.fileio import append_text_atomic

        append_text_atomic(markdown, render_comparison_markdown(result), option="--markdown")
    for part in comparison_tables(result, width=console.width):
        console.print(part)
    if not result.ok:
        listed = ", ".join(f"{r.target}.{r.metric}@{r.env}" for r in result.regressions)
        err_console.print(styled(("regression:", "bold red"), " ", listed), highlight=False)
        raise typer.Exit(1)
    console.print("no significant regression", highlight=False)


def _check_markdown(markdown: Path, sides: list[list[Path]]) -> None:
    """``--markdown`` may not be a file the comparison reads (scores, records, manifest) of any
    trial on either side."""
    from vheval.fileio import check_output_path

    inputs: list[Path] = []
    for run in (run for side in sides for run in side):
        inputs.append(run)
        if run.is_dir():
            inputs += [run / "scores.json", run / "records.jsonl", run / "manifest.json"]
    check_output_path(markdown, inputs=inputs, option="--markdown")


#: below this many columns the comparison is one small table per metric (nothing may be cut)
NARROW = 110


def comparison_tables(result: Any, *, width: int) -> list[RichTable]:
    """The comparison as rich tables: one wide table, or one per metric on a narrow terminal.

    Numbers and intervals never wrap or shorten; on a narrow terminal the target and metric
    move into each table's title, which leaves the numeric columns room at 80 columns.
    """
    def pct(v: float | None, signed: bool = False) -> str:
        return "n/a" if v is None else (f"{v * 100:+.2f}" if signed else f"{v * 100:.2f}")

    def interval(r: Any) -> str:
        return "—" if r.low is None else f"[{pct(r.low, True)}, {pct(r.high, True)}]"

    title = f"{result.current} vs {result.baseline} (×100)"
    numeric = ("baseline", "current", "delta", "interval", "verdict")
    if width >= NARROW:
        table = RichTable(title=title, caption=result.note)
        for col in ("target", "metric", "env", *numeric):
            table.add_column(col, justify="right" if col in ("baseline", "current", "delta")
                             else "left", overflow="fold", no_wrap=col in numeric)
        for r in result.rows:
            table.add_row(r.target, r.metric, r.env, pct(r.baseline), pct(r.current),
                          pct(r.delta, True), interval(r), r.verdict,
                          style="bold red" if r.verdict == "regression" else None)
        return [table]
    groups: dict[tuple[str, str], list[Any]] = {}
    for r in result.rows:
        groups.setdefault((r.target, r.metric), []).append(r)
    tables = []
    for i, ((target, metric), rows) in enumerate(groups.items()):
        table = RichTable(title=(title + "\n" if i == 0 else "") + f"{target} · {metric}",
                          caption=result.note if i == len(groups) - 1 else None)
        table.add_column("env", overflow="fold")
        for col in numeric:
            table.add_column(col, justify="right" if col in ("baseline", "current", "delta")
                             else "left", no_wrap=True)
        for r in rows:
            table.add_row(r.env, pct(r.baseline), pct(r.current), pct(r.delta, True),
                          interval(r), r.verdict,
                          style="bold red" if r.verdict == "regression" else None)
        tables.append(table)
    return tables


def register(app: typer.Typer, *, data: typer.Typer, bench: typer.Typer, setup: typer.Typer,
             train: typer.Typer) -> None:
    """Add ``report``, ``tables`` and ``compare`` to the root app."""
    app.command("report")(report)
    app.command("tables")(tables)
    app.command("compare")(compare)
