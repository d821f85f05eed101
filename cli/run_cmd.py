"""``vheval run`` (the main job) and ``vheval bench pipeline``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer
from vheval_cli._common import DataOpt, JsonOpt, console, err_console

_Str = Annotated[str | None, typer.Option()]


def run(
    data: DataOpt = None,
    benchmark: Annotated[str | None, typer.Option(help="Benchmark name (demo, vh7).")] = None,
    envs: Annotated[str | None, typer.Option(help="Environments: 1,2,.. or env1,.. (default all).")] = None,
    split: Annotated[str | None, typer.Option(help="in-distribution | novel | all.")] = None,
    eval_set: Annotated[str | None, typer.Option(help="held-out (never trained on) | all.")] = None,
    sum_: Annotated[str | None, typer.Option("--sum", help="SUM: NAME or NAME=CHECKPOINT (oracle, blip..).")] = None,
    apm: Annotated[str | None, typer.Option("--apm", help="APM: NAME or NAME=CHECKPOINT (retrieval, bart..).")] = None,
    mode: Annotated[str | None, typer.Option(help="open | closed loop.")] = None,
    view: Annotated[str | None, typer.Option(help="auto | first-person | front-person.")] = None,
    seeds: Annotated[str | None, typer.Option(help="Comma-separated seeds (default 0).")] = None,
    batch_size: Annotated[int | None, typer.Option(help="Episodes per model call.")] = None,
    num_beams: Annotated[int | None, typer.Option(help="Beam width (1 = greedy).")] = None,
    device: Annotated[str | None, typer.Option(help="cpu | cuda.")] = None,
    limit: Annotated[int | None, typer.Option(help="Only the first N episodes.")] = None,
    output: Annotated[Path | None, typer.Option(help="Run directory (default runs/<auto-name>).")] = None,
    config: Annotated[Path | None, typer.Option("--config", help="TOML file with the same settings.")] = None,
    observations: Annotated[Path | None, typer.Option(help="Pre-rendered images manifest (JSONL).")] = None,
    metrics: Annotated[str | None, typer.Option(help="Text metrics (default all).")] = None,
    max_steps: Annotated[int | None, typer.Option(help="Closed loop: most actions per episode.")] = None,
    threads: Annotated[int | None, typer.Option(help="Torch CPU threads (default 1, measured).")] = None,
    objective: _Str = None,
    regime: _Str = None,
    name: _Str = None,
    no_cache: Annotated[bool, typer.Option("--no-cache", help="Do not read or write the output cache.")] = False,
    allow_pickle: Annotated[bool, typer.Option("--allow-pickle", help="Accept pickle checkpoints.")] = False,
    trust_remote_code: Annotated[bool, typer.Option("--trust-remote-code")] = False,
    no_progress: Annotated[bool, typer.Option("--no-progress", help="No progress bar.")] = False,
) -> None:
    """Run SUM -> APM -> interpreter on a benchmark and write manifest, records and scores."""
    from vheval.pipeline import RunConfig, summary_table
    from vheval.pipeline import run as run_pipeline

    flags: dict[str, Any] = {
        "data": data, "benchmark": benchmark, "envs": envs, "split": split, "eval_set": eval_set, "sum": sum_,
        "apm": apm, "mode": mode, "view": view, "seeds": seeds, "batch_size": batch_size,
        "num_beams": num_beams, "device": device, "limit": limit, "output": output,
        "observations": observations, "metrics": metrics, "max_steps": max_steps, "threads": threads,
        "objective": objective, "regime": regime, "name": name,
        "cache": False if no_cache else None, "allow_pickle": allow_pickle or None,
        "trust_remote_code": trust_remote_code or None,
        "progress": False if no_progress else None,
    }
    cfg = RunConfig.from_toml(config, **flags) if config else RunConfig.from_mapping(flags)
    result = run_pipeline(cfg)
    console.print(summary_table(result.scores, title=f"vheval run: {cfg.sum} -> {cfg.apm} ({cfg.mode} loop)"))
    seen = "not evaluated (--eval-set all adds them)" if cfg.eval_set == "held-out" else "included"
    console.print(f"{result.n_records} records ({result.n_new} new; cache {result.cache_hits} hits, "
                  f"{result.cache_misses} misses) in {result.elapsed_s:.1f}s; "
                  f"{result.n_train} training episodes {seen}", highlight=False)
    console.print(f"run directory: [bold]{result.run_dir}[/]", highlight=False)


def bench_pipeline(
    as_json: JsonOpt = False,
    limit: Annotated[int | None, typer.Option(help="Episodes per measurement (default all).")] = None,
    tiny: Annotated[bool, typer.Option(help="Include the tiny HF models (needs torch).")] = True,
) -> None:
    """Episodes/s of open and closed loop, baselines and tiny models, cold vs cached."""
    from vheval.bench.pipeline import bench_pipeline as measure
    from vheval.bench.pipeline import results_table

    report = measure(limit=limit, tiny=tiny, log=lambda msg: err_console.print(msg, highlight=False))
    if as_json:
        typer.echo(json.dumps(report, indent=2))
    else:
        console.print(results_table(report))


def register(app: typer.Typer, *, bench: typer.Typer, **_: typer.Typer) -> None:
    app.command("run")(run)
    bench.command("pipeline")(bench_pipeline)
