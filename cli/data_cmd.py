"""``vheval data info | fetch | build``: inspect, download and build VirtualHome data."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table
from vheval_cli._common import DataOpt, JsonOpt, console, finite_in, seed_option

from vheval.terminal import styled


def info_cmd(data: DataOpt = None, as_json: JsonOpt = False) -> None:
    """Inventory a data root: scenes, programs, goal specs, and files that fail to parse."""
    from vheval.data.inventory import inventory
    from vheval.paths import data_root

    inv = inventory(data_root(data))
    if as_json:
        typer.echo(json.dumps(inv.to_json(), indent=1))
        _fail_if_unreadable(inv)
        return
    table = Table("scene", "env", "nodes", "edges", "rooms", "geometry nodes",
                  title=f"data root {inv.root}")
    for s in inv.scenes:
        table.add_row(str(s.scene), s.env_id, str(s.nodes), str(s.edges), ", ".join(s.rooms),
                      "-" if s.geometry_nodes is None else str(s.geometry_nodes))
    console.print(table)
    per_scene = ", ".join(f"{k}: {v}" for k, v in inv.programs_per_scene.items()) or "-"
    console.print(f"programs: {inv.programs} ({per_scene}); {inv.titles} task titles; "
                  f"graph files: {inv.graph_files}; goal specs: {inv.goal_specs} "
                  f"({inv.goal_specs_matched} match a program, {inv.goal_titles} titles); resources: "
                  f"{', '.join(f'{k} ({v})' for k, v in inv.resources.items()) or '-'}",
                  highlight=False)
    for p in inv.problems:
        console.print(styled(("problem:", "red"), f" {p.path}"
                             f"{'' if p.line is None else f':{p.line}'}: {p.reason}"),
                      highlight=False)
    console.print(f"{len(inv.problems)} problem(s); {inv.seconds:.1f} s", highlight=False)
    _fail_if_unreadable(inv)


def _fail_if_unreadable(inv: Any) -> None:
    """Nothing readable at all (a corrupt archive, a stray file) is an input error, not a report."""
    from vheval.errors import DataError

    found = (inv.scenes or inv.programs or inv.graph_files or inv.goal_specs or inv.resources)
    if inv.problems and not found:
        first = inv.problems[0]
        raise DataError(f"nothing readable in this data root ({len(inv.problems)} problem(s); "
                        f"first: {first.reason})", path=inv.root,
                        hint="point --data at a VirtualHome data folder or archive")


def fetch_cmd(
    data: DataOpt = None,
    timeout: Annotated[float, typer.Option(
        "--timeout", help="Connect/read timeout (s).",
        callback=finite_in(0, low_open=True))] = 5.0,
) -> None:
    """Download the official VirtualHome releases (programs, scene graphs, resources), verified."""
    from vheval.data.fetch import fetch
    from vheval.paths import download_root

    root = download_root(data)  # created; never the shared folder data_root() may read
    for r in fetch(root, timeout=timeout):
        console.print(f"{r.status:>10}  {r.target}  {r.size} B  sha256 {r.sha256[:12]}",
                      highlight=False)
    console.print(f"data root: {root}", highlight=False)


def build_cmd(
    benchmark: Annotated[str, typer.Option("--benchmark", help="Benchmark to build (vh7).")],
    data: DataOpt = None,
    seed: Annotated[int, seed_option("Seed of the novel-title split.")] = 0,
    out: Annotated[Path | None, typer.Option(
        "--out", help="Folder of built benchmarks: writes OUT/<benchmark>/ (default "
        "$VHEVAL_BENCHMARKS, else benchmarks/ in vheval's user data dir; never inside --data "
        "unless given). `vheval run --benchmarks OUT` reads it.")] = None,
    as_json: JsonOpt = False,
    force: Annotated[bool, typer.Option(
        "--force", help="Write into an existing OUT/<benchmark>/ folder vheval did not write "
                        "(same-named files are replaced).")] = False,
) -> None:
    """Build a benchmark from the data root (vh7: every task in each of the 7 apartments)."""
    from vheval.data.build import build_benchmark
    from vheval.paths import data_root

    report = build_benchmark(benchmark, data_root(data), seed=seed, out=out, force=force)
    if as_json:
        typer.echo(json.dumps(report.to_json(), indent=1))
        return
    table = Table("env", "programs", "kept", "dropped", "why dropped (top)",
                  title=f"{benchmark} -> {report.path}")
    for env, row in report.per_env.items():
        reasons: dict[str, Any] = row["dropped_by_reason"]
        top = ", ".join(f"{k} {v}" for k, v in sorted(reasons.items(), key=lambda kv: -kv[1])[:3])
        table.add_row(env, str(row["programs"]), str(row["kept"]), str(row["dropped"]), top)
    console.print(table)
    console.print(f"{report.kept} episodes kept ({report.novel} novel), {report.dropped} dropped;"
                  f" counts saved to {report.counts_path}", highlight=False)


def register(app: typer.Typer, *, data: typer.Typer, bench: typer.Typer, setup: typer.Typer,
             train: typer.Typer) -> None:
    """Add ``data info``, ``data fetch`` and ``data build``."""
    data.command("info")(info_cmd)
    data.command("fetch")(fetch_cmd)
    data.command("build")(build_cmd)
