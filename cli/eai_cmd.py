"""``vheval eai ...``: EAI (Embodied Agent Interface) action sequencing as its users run it."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from vheval_cli._common import console

DATA_HELP = "VirtualHome data root (default: $VHEVAL_DATA, the user data dir, ../shared/virtualhome)."


def prompts_cmd(
    output_dir: Annotated[Path, typer.Option("--output-dir", help="Where to write "
                                             "virtualhome/generate_prompts/action_sequencing/"
                                             "helm_prompt.json (eai-eval's layout).")] = Path("output"),
    data: Annotated[Path | None, typer.Option("--data", help=DATA_HELP)] = None,
) -> None:
    """EAI's generate_prompts mode: the action-sequencing prompt of each of the 342 tasks."""
    from vheval.eai.prompts import generate_prompts, prompts_path, write_prompts
    from vheval.eai.tasks import load_task_set
    from vheval.fileio import check_output_path
    from vheval.paths import data_root

    tasks = load_task_set(data_root(data))
    target = prompts_path(output_dir)
    target.parent.mkdir(parents=True, exist_ok=True)
    check_output_path(target, option="--output-dir")
    path = write_prompts(generate_prompts(tasks), output_dir)
    console.print(f"wrote {len(tasks.specs)} prompts to {path}")


def evaluate_cmd(
    llm_response_path: Annotated[Path, typer.Option(
        "--llm-response-path", help="Folder with virtualhome/action_sequencing/"
        "<model>_outputs.json (eai-eval's layout), or the *_outputs.json files themselves.")],
    output_dir: Annotated[Path, typer.Option("--output-dir", help="Where to write "
                                             "virtualhome/evaluate_results/action_sequencing/"
                                             "<model>/ (eai-eval's layout).")] = Path("output"),
    jobs: Annotated[int, typer.Option("--jobs", min=1, help="Worker processes (tasks are "
                                      "split between them; results do not depend on it).")] = 1,
    data: Annotated[Path | None, typer.Option("--data", help=DATA_HELP)] = None,
) -> None:
    """EAI's evaluate_results mode: eai-eval 1.0.5's figures reproduced, and vheval's corrected
    evaluation beside them, with every plan where they differ."""
    import os

    from vheval import __version__
    from vheval.eai.output import write_evaluation
    from vheval.eai.runner import evaluate_models, find_outputs, load_inputs
    from vheval.eai.tasks import load_task_set
    from vheval.eai.view import side_by_side
    from vheval.fileio import check_output_dir
    from vheval.paths import data_root
    from vheval.terminal import styled

    paths = find_outputs(llm_response_path)
    check_output_dir(output_dir, inputs=paths, option="--output-dir")
    tasks = load_task_set(data_root(data))
    models = load_inputs(paths, tasks)
    ev = evaluate_models(tasks, models, jobs=jobs)
    root = write_evaluation(ev, output_dir, meta={"vheval": __version__,
                                                  "reproduces": "eai-eval 1.0.5"})
    console.print(side_by_side(ev))
    if os.environ.get("PYTHONHASHSEED") is None:
        console.print("note: PYTHONHASHSEED is not set; EAI's order of action goals (and so a "
                      "few task successes) follows the hash seed, as in eai-eval itself. Set it "
                      "(e.g. PYTHONHASHSEED=0) for figures that repeat.")
    for m in models:
        crash = ev.results["compat"][m.model].crash
        if crash is not None:
            console.print(styled(("warning:", "bold yellow"),
                                 f" eai-eval 1.0.5 aborts on {m.model} ({crash}); no EAI "
                                 "summary.json is written for it, only vheval's corrected one."),
                          highlight=False)
    console.print(f"wrote {root}")


def bench_eai_cmd(
    llm_response_path: Annotated[Path | None, typer.Option(
        "--llm-response-path", help="EAI response folder to time (default: the nine generated "
        "kinds of plans for all 342 tasks).")] = None,
    jobs: Annotated[int, typer.Option("--jobs", min=1, help="vheval's worker processes.")] = 1,
    hash_seed: Annotated[str, typer.Option("--hash-seed", help="PYTHONHASHSEED of both "
                                           "sides.")] = "0",
    out: Annotated[Path | None, typer.Option("--out", help="Write the result as JSON.")] = None,
    workdir: Annotated[Path | None, typer.Option("--workdir", help="Keep both sides' files "
                                                 "here (default: a temporary folder).")] = None,
    data: Annotated[Path | None, typer.Option("--data", help=DATA_HELP)] = None,
) -> None:
    """eai-eval 1.0.5 and `vheval eai evaluate` on the same files, side by side (wall, CPU, peak
    RSS, ratios), with the compat figures checked plan for plan."""
    import json

    from vheval.eai.bench import run_bench
    from vheval.errors import CheckFailed
    from vheval.fileio import write_text_atomic
    from vheval.paths import data_root

    r = run_bench(data_root(data), llm_response_path=llm_response_path, jobs=jobs,
                  hash_seed=hash_seed, workdir=workdir)
    for label, side in (("eai-eval 1.0.5", r.eai_eval), ("vheval eai evaluate", r.vheval)):
        console.print(f"{label:>20}: wall {side.wall_s:8.1f} s  CPU {side.cpu_s:8.1f} s  "
                      f"peak RSS {side.peak_rss_mb:7.1f} MiB  exit {side.returncode}")

    def ratio(x: float | None) -> str:
        return "n/a" if x is None else f"{x:.1f}x"

    console.print(f"{r.models} models, {r.plans} plans, --jobs {r.jobs}, PYTHONHASHSEED="
                  f"{r.hash_seed}: wall ratio {ratio(r.wall_ratio)}, CPU ratio "
                  f"{ratio(r.cpu_ratio)}; compat mismatches: {len(r.mismatches)}")
    if out is not None:
        write_text_atomic(out, json.dumps(r.to_json(), indent=2))
    if r.mismatches:
        for m in r.mismatches[:20]:
            console.print(f"  {m}", highlight=False)
        raise CheckFailed(f"{len(r.mismatches)} difference(s) between eai-eval and vheval's "
                          "compat evaluation")


def register(app: typer.Typer, **kw: typer.Typer) -> None:
    eai_app = typer.Typer(help="EAI's VirtualHome action sequencing: prompts and evaluation "
                               "(eai-eval's files and layout).", no_args_is_help=True)
    eai_app.command("prompts")(prompts_cmd)
    eai_app.command("evaluate")(evaluate_cmd)
    app.add_typer(eai_app, name="eai")
    kw["bench"].command("eai")(bench_eai_cmd)
