"""``vheval bench grid``: the demo grid's wall time on the local and the Ray backend."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table
from vheval_cli._common import AddressOpt, JsonOpt, ShardsOpt, console, err_console


def bench_grid(
    as_json: JsonOpt = False,
    backend: Annotated[str, typer.Option(
        "--backend", help="Comma list of backends to time (local, ray).")] = "local,ray",
    grid: Annotated[Path | None, typer.Option(
        "--grid", help="Grid TOML (default reports/demo_grid.toml).")] = None,
    address: AddressOpt = None,
    shards: ShardsOpt = None,
) -> None:
    """Run the grid cold on each backend in this process; wall times and Ray's per-task cost."""
    from vheval.bench.grid import bench_grid as measure

    report = measure(backends=[b.strip() for b in backend.split(",") if b.strip()], grid=grid,
                     address=address, shards=shards or 1,
                     log=lambda msg: err_console.print(msg, highlight=False))
    if as_json:
        typer.echo(json.dumps(report, indent=2))
        return
    table = Table("backend", "cells", "wall s", "tasks", "phases s", "per-task s",
                  title=f"vheval bench grid ({report['cpu_count']} CPUs)")
    for r in report["results"]:
        over = r.get("task_overhead", {})
        table.add_row(r["backend"], str(r["cells"]), f"{r['wall_s']:.1f}", str(r.get("tasks", "")),
                      ", ".join(f"{k} {v:.1f}" for k, v in r.get("phases", {}).items()),
                      f"{over['per_task_s']:.4f}" if over else "")
    console.print(table)
    if "ray_vs_local" in report:
        console.print(f"ray / local wall: {report['ray_vs_local']}x; "
                      f"(ray - local) / tasks: {report['overhead_per_task_s']} s", highlight=False)


def register(app: typer.Typer, *, bench: typer.Typer, **_: typer.Typer) -> None:
    bench.command("grid")(bench_grid)
