"""``vheval execute``, ``vheval check`` and ``vheval bench interpreter``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table
from vheval_cli._common import DataOpt, JsonOpt, console, err_console
from vheval_cli.fast_execute import DEFAULT_ID_MODE, DEFAULT_SEMANTICS, execute_files

EquivalenceOpt = Annotated[
    Path | None,
    typer.Option("--equivalence", help="class_name_equivalence.json, used to ground (script) ids."),
]
SemanticsOpt = Annotated[
    str,
    typer.Option("--semantics", help="Executor profile: vh-dataset (2019, default) or vh-current."),
]


IdModeOpt = Annotated[
    str,
    typer.Option("--id-mode", help="How a bare (N) is read: node (graph node N, as the "
                 "reference executors read it; default) | class (the N-th <name>, grounded by "
                 "class, for model outputs)."),
]


def execute_cmd(
    input: Annotated[Path, typer.Option("--input", help="JSONL: {id, program_text, graph, goal?}.")],
    output: Annotated[Path, typer.Option("--output", help="JSONL verdicts: line k answers "
                                         "input line k (and carries \"line\": k); - for stdout.")],
    semantics: SemanticsOpt = DEFAULT_SEMANTICS,
    id_mode: IdModeOpt = DEFAULT_ID_MODE,
    jobs: Annotated[int, typer.Option("--jobs", min=1, help="Worker processes.")] = 1,
    equivalence: EquivalenceOpt = None,
) -> None:
    """Execute programs from a JSONL file; bad lines are reported in their output line."""
    from vheval.fileio import is_stdout

    summary = execute_files(input, output, semantics=semantics, id_mode=id_mode, jobs=jobs,
                            equivalence=equivalence or None)
    # with --output - the verdicts are stdout: the summary goes to stderr
    (err_console if is_stdout(output) else console).print(summary, highlight=False, markup=False)


def check_cmd(
    program: Annotated[Path, typer.Argument(help="Program text file.")],
    graph: Annotated[Path, typer.Option("--graph", help="Graph JSON (bare or init_and_final).")],
    semantics: SemanticsOpt = DEFAULT_SEMANTICS,
    id_mode: IdModeOpt = DEFAULT_ID_MODE,
    equivalence: EquivalenceOpt = None,
) -> None:
    """Print a step-by-step trace of one program; exit 1 when it is not executable."""
    from vheval.env.batch import load_equivalence, load_graph_file, read_program_file
    from vheval.env.executor import execute
    from vheval.env.trace import trace_rows
    from vheval.program import parse_program

    text = read_program_file(program)
    eq = load_equivalence(equivalence) if equivalence else None
    parsed = parse_program(text)
    res = execute(parsed, load_graph_file(graph), semantics=semantics, equivalence=eq,
                  id_mode=id_mode)
    table = Table("#", "line", "step", "verdict", "why",
                  title=f"{program.name} ({res.semantics}, id mode {res.id_mode})")
    styles = {"ok": "", "FAILED": "bold red", "not run": "dim"}
    for row in trace_rows(text, parsed, res):
        table.add_row(str(row.index), str(row.line), row.text, row.verdict, row.why,
                      style=styles[row.verdict])
    console.print(table)
    for w in res.warnings:
        console.print(f"warning: {w}", highlight=False, markup=False)
    verdict = "executable" if res.executable else f"not executable (step {res.first_failed_step})"
    console.print(f"{verdict}; exec_rate {res.exec_rate:.3f} ({res.n_executed}/{res.n_steps})",
                  highlight=False)
    if not res.executable:
        raise typer.Exit(1)


def bench_interpreter(
    data: DataOpt = None,
    as_json: JsonOpt = False,
    repeats: Annotated[int, typer.Option("--repeats", min=1,
                                         help="Timed runs per program per side (best kept).")] = 3,
    limit: Annotated[int | None, typer.Option("--limit", min=1,
                                              help="Only the first N graph files.")] = None,
) -> None:
    """vheval vs the peer executor (virtualhome-eval, when installed), measured in one run."""
    from vheval.bench.interpreter import find_data_root, run_benchmark

    r = run_benchmark(find_data_root(data), repeats=repeats, limit=limit)
    if as_json:
        typer.echo(json.dumps(r, indent=2))
        return
    peer = r.get("peer")
    table = Table("measure", "vheval", "peer", "peer / vheval",
                  title=f"interpreter: {r['programs']} programs, {r['graphs']} graphs "
                        f"({r['semantics']}, parse included; vheval core: "
                        f"{r.get('core', '?')})")
    rows = [("median ms / program (best of repeats, batched)", "median_ms_per_program"),
            ("median ms / program (interleaved program by program)",
             "median_ms_per_program_interleaved"),
            ("ms / step", "ms_per_step"), ("total ms, all programs", "total_ms"),
            ("median graph load ms (JSON + full index)", "median_graph_load_ms")]

    def cell(v: Any) -> str:
        return "" if v is None else f"{v:.4g}"

    for label, key in rows:
        table.add_row(label, cell(r.get(f"vheval_{key}")), cell(r.get(f"peer_{key}")),
                      cell(r.get(f"ratio_{key}")))
    if r.get("vheval_median_graph_load_lazy_ms") is not None:
        table.add_row("median graph load ms as execute does it (lazy index)",
                      cell(r["vheval_median_graph_load_lazy_ms"]), "", "")
    if "vheval_command_s" in r:
        table.add_row(f"whole command s ({r['command_lines']} lines)", cell(r["vheval_command_s"]),
                      cell(r["peer_command_s"]), cell(r["ratio_command"]))
        table.add_row("whole command CPU s", cell(r["vheval_command_cpu_s"]),
                      cell(r["peer_command_cpu_s"]), cell(r["ratio_command_cpu"]))
        table.add_row("whole command peak RSS MiB", cell(r["vheval_command_peak_rss_mib"]),
                      cell(r["peer_command_peak_rss_mib"]), "")
        if r.get("vheval_jobs_command_s") is not None:
            table.add_row(f"whole command s, vheval --jobs {r['command_jobs']}",
                          cell(r["vheval_jobs_command_s"]), cell(r["peer_command_s"]),
                          cell(r["ratio_jobs_command"]))
    console.print(table)
    if peer is None:
        console.print("peer executor not installed: vheval's own times only, no ratio "
                      "(pip install --no-deps virtualhome-eval==0.1.1)", highlight=False)
    elif "command_verdicts_agree" in r:
        console.print(f"whole-command verdicts agree with the peer on "
                      f"{100 * r['command_verdicts_agree']:.2f}% of lines", highlight=False)


def register(app: typer.Typer, *, data: typer.Typer, bench: typer.Typer, setup: typer.Typer,
             train: typer.Typer) -> None:
    """Add the interpreter commands."""
    app.command("execute")(execute_cmd)
    app.command("check")(check_cmd)
    bench.command("interpreter")(bench_interpreter)
