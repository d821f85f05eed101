"""``vheval run`` (the main job) and ``vheval bench pipeline``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer
from vheval_cli._common import (
    AddressOpt,
    BackendOpt,
    DataOpt,
    JsonOpt,
    ShardsOpt,
    console,
    err_console,
)

from vheval.terminal import styled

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
    bool, typer.Option("--trust-remote-code", help="Load a checkpoint that declares code of its "
                       "own (auto_map) into vheval's built-in class; the shipped code never runs.")
]
CouplingOpt = Annotated[
    str | None, typer.Option(help="How the APM reads the SUM: text (caption) | latent (hidden states).")
]
CiderScopeOpt = Annotated[str | None, typer.Option(
    "--cider-scope", help="CIDEr IDF scope: split (the whole evaluated split; each cell the mean of "
    "its episodes) | env (each environment's own episodes; n/a below 10).", show_default="split")]
NoProgressOpt = Annotated[bool, typer.Option("--no-progress", help="No progress bar.")]
_LLM = "LLM APM (--apm openai=MODEL)"
BaseUrlOpt = Annotated[str | None, typer.Option(
    "--base-url", help="OpenAI-compatible API root, e.g. http://127.0.0.1:8000/v1.",
    show_default="$OPENAI_BASE_URL, else https://api.openai.com/v1", rich_help_panel=_LLM)]
ApiKeyEnvOpt = Annotated[str | None, typer.Option(
    "--api-key-env", help="Environment variable holding the API key (never a flag).",
    show_default="OPENAI_API_KEY", rich_help_panel=_LLM)]
PromptOpt = Annotated[str | None, typer.Option(
    "--prompt", help="vh-program | vh-fewshot | vh-json | eai-action-sequencing | FILE.toml.",
    show_default="vh-program", rich_help_panel=_LLM)]
ShotsOpt = Annotated[int | None, typer.Option(
    help="Few-shot examples from the training split.", show_default="the prompt's",
    rich_help_panel=_LLM)]
ShotsSeedOpt = Annotated[int | None, typer.Option(
    help="Seed choosing the few-shot examples.", show_default="0", rich_help_panel=_LLM)]
TemperatureOpt = Annotated[float | None, typer.Option(
    help="0 = greedy; > 0 samples with each --seeds value as the request seed.",
    show_default="0", rich_help_panel=_LLM)]
TopPOpt = Annotated[float | None, typer.Option(help="Nucleus mass.", show_default="1",
                                               rich_help_panel=_LLM)]
MaxTokensOpt = Annotated[int | None, typer.Option(
    help="Most completion tokens per reply.", show_default="256", rich_help_panel=_LLM)]
StopOpt = Annotated[list[str] | None, typer.Option(
    help="Stop sequence (repeatable, at most 4).", show_default="none", rich_help_panel=_LLM)]
GuidedOpt = Annotated[str | None, typer.Option(
    help="none | json-schema (constrain JSON replies where the server supports it).",
    show_default="none", rich_help_panel=_LLM)]
MaxConcurrencyOpt = Annotated[int | None, typer.Option(
    help="Requests in flight at once (at most --batch-size).", show_default="8",
    rich_help_panel=_LLM)]
RequestTimeoutOpt = Annotated[float | None, typer.Option(
    help="Seconds per HTTP request.", show_default="120", rich_help_panel=_LLM)]
MaxRetriesOpt = Annotated[int | None, typer.Option(
    help="Retries on 429/5xx/connection errors (backoff + jitter, Retry-After honoured).",
    show_default="5", rich_help_panel=_LLM)]
MaxRequestsOpt = Annotated[int | None, typer.Option(
    help="Budget: stop after this many requests (records kept; rerun resumes).",
    show_default="no limit", rich_help_panel=_LLM)]
MaxTokensTotalOpt = Annotated[int | None, typer.Option(
    help="Budget: stop after this many prompt + completion tokens.", show_default="no limit",
    rich_help_panel=_LLM)]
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
    base_url: BaseUrlOpt = None,
    api_key_env: ApiKeyEnvOpt = None,
    prompt: PromptOpt = None,
    shots: ShotsOpt = None,
    shots_seed: ShotsSeedOpt = None,
    temperature: TemperatureOpt = None,
    top_p: TopPOpt = None,
    max_tokens: MaxTokensOpt = None,
    stop: StopOpt = None,
    guided: GuidedOpt = None,
    max_concurrency: MaxConcurrencyOpt = None,
    request_timeout: RequestTimeoutOpt = None,
    max_retries: MaxRetriesOpt = None,
    max_requests: MaxRequestsOpt = None,
    max_tokens_total: MaxTokensTotalOpt = None,
    cider_scope: CiderScopeOpt = None,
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
        "cider_scope": cider_scope,
    }
    llm = {"base_url": base_url, "api_key_env": api_key_env, "prompt": prompt, "shots": shots,
           "shots_seed": shots_seed, "temperature": temperature, "top_p": top_p,
           "max_tokens": max_tokens, "stop": stop or None, "guided": guided,
           "max_concurrency": max_concurrency, "timeout_s": request_timeout,
           "max_retries": max_retries, "max_requests": max_requests,
           "max_tokens_total": max_tokens_total}
    flags["llm"] = {k: v for k, v in llm.items() if v is not None} or None
    cfg = RunConfig.from_toml(config, **flags) if config else RunConfig.from_mapping(flags)
    where = make_backend(backend, address=address, shards=shards, progress=cfg.progress)
    result = run_one(cfg, where)
    console.print(summary_table(result.scores, title=f"vheval run: {cfg.sum} -> {cfg.apm} "
                                f"({cfg.mode} loop)"))
    seen = "included" if cfg.eval_set == "all" else "not evaluated (--eval-set all adds them)"
    console.print(f"{result.n_records} records ({result.n_new} new; cache {result.cache_hits} "
                  f"hits, {result.cache_misses} misses) in {result.elapsed_s:.1f}s; "
                  f"{result.n_train} training episodes {seen}", highlight=False)
    if result.usage:
        u = result.usage
        console.print(f"LLM: {u['requests']} requests ({u['retries']} retries, "
                      f"{u['cached_replies']} replies from the cache), {u['prompt_tokens']} prompt "
                      f"+ {u['completion_tokens']} completion tokens"
                      + (f"; {u['cut_at_max_tokens']} replies cut at --max-tokens"
                         if u.get("cut_at_max_tokens") else ""), highlight=False)
    for warning in result.warnings:
        err_console.print(styled(("warning:", "bold yellow"), " ", warning), highlight=False,
                          soft_wrap=True)
    for metric, why in sorted(result.scores.get("unavailable", {}).items()):
        console.print(f"n/a {metric}: {why}", highlight=False, markup=False)
    console.print(styled("run directory: ", (str(result.run_dir), "bold")), highlight=False)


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
