"""``vheval run`` (the main job) and ``vheval bench pipeline``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer
from vheval_cli._common import DataOpt, JsonOpt, console, err_console

BenchmarkOpt = Annotated[str | None, typer.Option(help="Benchmark name (demo, vh7).")]
EnvsOpt = Annotated[str | None, typer.Option(help="Environments: 1,2,.. or env1,.. (default all).")]
SplitOpt = Annotated[str | None, typer.Option(help="in-distribution | novel | all.")]
EvalSetOpt = Annotated[
    str | None, typer.Option(help="held-out (episodes no APM was fitted on, default) | test "
                                  "(what the tables report) | validation | all.")
]
SumOpt = Annotated[
    str | None, typer.Option("--sum", help="SUM: NAME or NAME=CHECKPOINT (oracle, blip...).")
]
ApmOpt = Annotated[
    str | None, typer.Option("--apm", help="APM: NAME or NAME=CHECKPOINT (retrieval, gold, bart).")
]
ModeOpt = Annotated[str | None, typer.Option(help="open | closed loop.")]
ViewOpt = Annotated[str | None, typer.Option(help="auto | first-person | front-person.")]
SeedsOpt = Annotated[str | None, typer.Option(help="Comma-separated seeds (default 0).")]
BatchSizeOpt = Annotated[int | None, typer.Option(help="Episodes per model call.")]
NumBeamsOpt = Annotated[
    int | None, typer.Option(help="Beam width (1 = the adapter's default decoding).")
]
DeviceOpt = Annotated[str | None, typer.Option(help="cpu | cuda.")]
LimitOpt = Annotated[int | None, typer.Option(help="Only the first N selected episodes.")]
OutputOpt = Annotated[Path | None, typer.Option(help="Run directory (default runs/<auto-name>).")]
ConfigOpt = Annotated[
    Path | None, typer.Option("--config", help="TOML file with the same settings (flags win).")
]
ObservationsOpt = Annotated[
    Path | None, typer.Option(help="Pre-rendered images: JSONL of episode_id, step, view, image.")
]
MetricsOpt = Annotated[
    str | None, typer.Option(help="Text metrics (default all: Bleu,METEOR,ROUGE_L,CIDEr,SPICE).")
]
MaxStepsOpt = Annotated[int | None, typer.Option(help="Closed loop: most actions per episode.")]
ThreadsOpt = Annotated[int | None, typer.Option(help="Torch CPU threads (default 1, measured).")]
ObjectiveOpt = Annotated[str | None, typer.Option(help="Label: APM objective (il, reinforce).")]
RegimeOpt = Annotated[str | None, typer.Option(help="Label: fine-tuned or zero-shot.")]
NameOpt = Annotated[
    str | None, typer.Option(help="Run name in reports (default: the directory's name).")
]
NoCacheOpt = Annotated[
    bool, typer.Option("--no-cache", help="Do not read or write the model-output cache.")
]
AllowPickleOpt = Annotated[
    bool, typer.Option("--allow-pickle", help="Accept pickle (.bin) checkpoints.")
]
TrustRemoteCodeOpt = Annotated[
    bool, typer.Option("--trust-remote-code", help="Allow code shipped in checkpoints.")
]
NoProgressOpt = Annotated[bool, typer.Option("--no-progress", help="No progress bar.")]
BenchLimitOpt = Annotated[
    int | None, typer.Option(help="Episodes per measurement (default: the demo's held-out set).")
]


def run(
    data: DataOpt = None,
    benchmark: BenchmarkOpt = None,
    envs: EnvsOpt = None,
    split: SplitOpt = None,
    eval_set: EvalSetOpt = None,
    sum_: SumOpt = None,
    apm: ApmOpt = None,
    mode: ModeOpt = None,
    view: ViewOpt = None,
    seeds: SeedsOpt = None,
    batch_size: BatchSizeOpt = None,
    num_beams: NumBeamsOpt = None,
    device: DeviceOpt = None,
    limit: LimitOpt = None,
    output: OutputOpt = None,
    config: ConfigOpt = None,
    observations: ObservationsOpt = None,
    metrics: MetricsOpt = None,
    max_steps: MaxStepsOpt = None,
    threads: ThreadsOpt = None,
    objective: ObjectiveOpt = None,
    regime: RegimeOpt = None,
    name: NameOpt = None,
    no_cache: NoCacheOpt = False,
    allow_pickle: AllowPickleOpt = False,
    trust_remote_code: TrustRemoteCodeOpt = False,
    no_progress: NoProgressOpt = False,
) -> None:
    """Run SUM -> APM -> interpreter on a benchmark; write manifest, records and scores."""
    from vheval.pipeline import RunConfig, summary_table
    from vheval.pipeline import run as run_pipeline

    flags: dict[str, Any] = {
        "data": data, "benchmark": benchmark, "envs": envs, "split": split, "eval_set": eval_set,
        "sum": sum_, "apm": apm, "mode": mode, "view": view, "seeds": seeds,
        "batch_size": batch_size, "num_beams": num_beams, "device": device, "limit": limit,
        "output": output, "observations": observations, "metrics": metrics,
        "max_steps": max_steps, "threads": threads, "objective": objective, "regime": regime,
        "name": name, "cache": False if no_cache else None,
        "allow_pickle": allow_pickle or None, "trust_remote_code": trust_remote_code or None,
        "progress": False if no_progress else None,
    }
    cfg = RunConfig.from_toml(config, **flags) if config else RunConfig.from_mapping(flags)
    result = run_pipeline(cfg)
    console.print(summary_table(result.scores, title=f"vheval run: {cfg.sum} -> {cfg.apm} "
                                f"({cfg.mode} loop)"))
    seen = "included" if cfg.eval_set == "all" else "not evaluated (--eval-set all adds them)"
    console.print(f"{result.n_records} records ({result.n_new} new; cache {result.cache_hits} "
                  f"hits, {result.cache_misses} misses) in {result.elapsed_s:.1f}s; "
                  f"{result.n_train} training episodes {seen}", highlight=False)
    for metric, why in sorted(result.scores.get("unavailable", {}).items()):
        console.print(f"n/a {metric}: {why}", highlight=False, markup=False)
    console.print(f"run directory: [bold]{result.run_dir}[/]", highlight=False)


def bench_pipeline(
    as_json: JsonOpt = False,
    limit: BenchLimitOpt = None,
    tiny: Annotated[bool, typer.Option(help="Include the tiny HF models (needs torch).")] = True,
) -> None:
    """Episodes/s of open and closed loop, baselines and tiny models, cold vs cached."""
    from vheval.bench.pipeline import bench_pipeline as measure
    from vheval.bench.pipeline import results_table

    report = measure(limit=limit, tiny=tiny,
                     log=lambda msg: err_console.print(msg, highlight=False))
    if as_json:
        typer.echo(json.dumps(report, indent=2))
    else:
        console.print(results_table(report))


def register(app: typer.Typer, *, bench: typer.Typer, **_: typer.Typer) -> None:
    app.command("run")(run)
    bench.command("pipeline")(bench_pipeline)
