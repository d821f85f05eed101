"""``vheval run`` (the main job) and ``vheval bench pipeline``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape
from vheval_cli._common import (
    AddressOpt,
    BackendOpt,
    DataOpt,
    JsonOpt,
    ShardsOpt,
    console,
    err_console,
)

# Every option defaults to None so that a --config TOML value is only overridden by a flag the
# user gave; ``show_default`` states the RunConfig default (tests/pipeline/test_cli.py checks that
# each one matches vheval.pipeline.config.RunConfig).
BenchmarkOpt = Annotated[
    str | None, typer.Option(help="Benchmark name (demo, vh7).", show_default="demo")]
BenchmarksOpt = Annotated[Path | None, typer.Option(
    "--benchmarks", help="Folder of built benchmarks (`vheval data build --out`).",
    show_default="$VHEVAL_BENCHMARKS, else benchmarks/ in the user data dir")]
EnvsOpt = Annotated[
    str | None, typer.Option(help="Environments: 1,2,.. or env1,..", show_default="all")]
SplitOpt = Annotated[
    str | None, typer.Option(help="in-distribution | novel | all.", show_default="all")]
EvalSetOpt = Annotated[str | None, typer.Option(
    help="held-out (episodes no APM was fitted on) | test (what the tables report) | "
    "validation | all.", show_default="held-out")]
SumOpt = Annotated[str | None, typer.Option(
    "--sum", help="SUM: NAME or NAME=CHECKPOINT (oracle, blip...).",
    show_default="blip=bundled:sum-blip")]
ApmOpt = Annotated[str | None, typer.Option(
    "--apm", help="APM: NAME or NAME=CHECKPOINT (retrieval, gold, bart).",
    show_default="bart=bundled:apm-bart-reinforce")]
ModeOpt = Annotated[str | None, typer.Option(help="open | closed loop.", show_default="open")]
ViewOpt = Annotated[
    str | None, typer.Option(help="auto | first-person | front-person.", show_default="auto")]
SeedsOpt = Annotated[str | None, typer.Option(
    help="Comma-separated seeds, each 0 <= seed < 2**32, at most 1000.", show_default="0")]
BatchSizeOpt = Annotated[int | None, typer.Option(help="Episodes per model call.",
                                                  show_default="16")]
NumBeamsOpt = Annotated[int | None, typer.Option(
    help="Beam width (1 = the adapter's default decoding).", show_default="1")]
DeviceOpt = Annotated[str | None, typer.Option(
    help="auto | cpu | cuda (auto: cuda when torch sees one; the manifest records which).",
    show_default="cpu")]
DtypeOpt = Annotated[str | None, typer.Option(
    help="float32 | bfloat16 | float16 (float16 on a GPU only; reduced precision changes outputs).",
    show_default="float32")]
LimitOpt = Annotated[int | None, typer.Option(help="Only the first N selected episodes.",
                                              show_default="no limit")]
OutputOpt = Annotated[Path | None, typer.Option(help="Run directory.",
                                                show_default="runs/<auto-name>")]
ConfigOpt = Annotated[
    Path | None, typer.Option("--config", help="TOML file with the same settings (flags win).")
]
ObservationsOpt = Annotated[Path | None, typer.Option(
    help="Pre-rendered images: JSONL of episode_id, step, view, image.",
    show_default="rendered by vheval")]
MetricsOpt = Annotated[str | None, typer.Option(
    help="Text metrics (Bleu,METEOR,ROUGE_L,CIDEr,SPICE).", show_default="all")]
MaxStepsOpt = Annotated[int | None, typer.Option(help="Closed loop: most actions per episode.",
                                                 show_default="30")]
SemanticsOpt = Annotated[str | None, typer.Option(
    help="Interpreter semantics: vh-dataset (the 2019 executor) | vh-current (VirtualHome 2.3).",
    show_default="vh-dataset")]
IdModeOpt = Annotated[str | None, typer.Option(
    "--id-mode", help="How a predicted (N) is read: class (the N-th <name>, grounded by class) | "
    "node (graph node N).", show_default="class")]
ThreadsOpt = Annotated[int | None, typer.Option(
    help="Torch CPU threads (0 = torch's choice).", show_default="$VHEVAL_THREADS, else 1")]
ObjectiveOpt = Annotated[str | None, typer.Option(
    help="Label: APM objective (il, reinforce).", show_default="from the training card")]
RegimeOpt = Annotated[str | None, typer.Option(
    help="Label: fine-tuned or zero-shot.", show_default="from the training card")]
NameOpt = Annotated[str | None, typer.Option(help="Run name in reports.",
                                             show_default="the directory's name")]
NoCacheOpt = Annotated[
    bool, typer.Option("--no-cache", help="Do not read or write the model-output cache.")
]
AllowPickleOpt = Annotated[
    bool, typer.Option("--allow-pickle", help="Accept pickle (.bin) checkpoints.")
]
TrustRemoteCodeOpt = Annotated[
    bool, typer.Option("--trust-remote-code", help="Allow code shipped in checkpoints.")
]
CouplingOpt = Annotated[
    str | None, typer.Option(help="How the APM reads the SUM: text (caption) | latent (hidden states).")
]
NoProgressOpt = Annotated[bool, typer.Option("--no-progress", help="No progress bar.")]
BenchLimitOpt = Annotated[
    int | None, typer.Option(help="Episodes per measurement (default: the demo's held-out set).")
]


def run(
    data: DataOpt = None,
    benchmark: BenchmarkOpt = None,
    benchmarks: BenchmarksOpt = None,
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
    dtype: DtypeOpt = None,
    limit: LimitOpt = None,
    output: OutputOpt = None,
    config: ConfigOpt = None,
    observations: ObservationsOpt = None,
    metrics: MetricsOpt = None,
    max_steps: MaxStepsOpt = None,
    semantics: SemanticsOpt = None,
    threads: ThreadsOpt = None,
    objective: ObjectiveOpt = None,
    regime: RegimeOpt = None,
    name: NameOpt = None,
    no_cache: NoCacheOpt = False,
    allow_pickle: AllowPickleOpt = False,
    trust_remote_code: TrustRemoteCodeOpt = False,
    no_progress: NoProgressOpt = False,
    id_mode: IdModeOpt = None,
    backend: BackendOpt = "local",
    address: AddressOpt = None,
    shards: ShardsOpt = None,
    coupling: CouplingOpt = None,
) -> None:
    """Run SUM -> APM -> interpreter on a benchmark; write manifest, records and scores."""
    from vheval.pipeline import RunConfig, summary_table
    from vheval.pipeline.backends import make_backend, run_one

    flags: dict[str, Any] = {
        "data": data, "benchmark": benchmark, "benchmarks": benchmarks, "envs": envs,
        "split": split, "eval_set": eval_set, "sum": sum_, "apm": apm, "mode": mode, "view": view, "seeds": seeds,
        "batch_size": batch_size, "num_beams": num_beams, "device": device, "dtype": dtype, "limit": limit,
        "output": output, "observations": observations, "metrics": metrics,
        "max_steps": max_steps, "semantics": semantics, "threads": threads,
        "objective": objective, "regime": regime,
        "name": name, "cache": False if no_cache else None,
        "allow_pickle": allow_pickle or None, "trust_remote_code": trust_remote_code or None,
        "progress": False if no_progress else None, "id_mode": id_mode, "coupling": coupling,
    }
    cfg = RunConfig.from_toml(config, **flags) if config else RunConfig.from_mapping(flags)
    where = make_backend(backend, address=address, shards=shards, progress=cfg.progress)
    result = run_one(cfg, where)
    console.print(summary_table(result.scores, title=f"vheval run: {cfg.sum} -> {cfg.apm} "
                                f"({cfg.mode} loop)"))
    seen = "included" if cfg.eval_set == "all" else "not evaluated (--eval-set all adds them)"
    console.print(f"{result.n_records} records ({result.n_new} new; cache {result.cache_hits} "
                  f"hits, {result.cache_misses} misses) in {result.elapsed_s:.1f}s; "
                  f"{result.n_train} training episodes {seen}", highlight=False)
    for warning in result.warnings:
        err_console.print(f"[bold yellow]warning:[/] {escape(warning)}", highlight=False,
                          soft_wrap=True)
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
