"""``vheval bench models``: SUM / APM adapters at real size against the naive loop."""

from __future__ import annotations

import json
from typing import Annotated

import typer
from rich.table import Table
from vheval_cli._common import DataOpt, JsonOpt, console


def bench_models(
    size: Annotated[str, typer.Option(help="base | large (real configs, random weights).")] = "base",
    models: Annotated[str | None, typer.Option(
        help="Comma-separated subset of blip,git,bart,t5,bert,latent (latent: blip -> projection -> bert).")] = None,
    batches: Annotated[str, typer.Option(help="Batch sizes, comma-separated.")] = "1,8,32",
    items: Annotated[int, typer.Option(min=1, help="Inputs per batched measurement.")] = 32,
    naive_items: Annotated[int | None, typer.Option(
        min=1, help="Inputs for the naive loop (default: the same --items).")] = None,
    device: Annotated[str, typer.Option(help="auto | cpu | cuda (auto: cuda when present).")] = "auto",
    dtype: Annotated[str, typer.Option(help="float32 | bfloat16 | float16 (float16: GPU only).")] = "float32",
    threads: Annotated[int, typer.Option(min=1, help="Torch CPU threads (1 measured fastest).")] = 1,
    benchmark: Annotated[str | None, typer.Option(
        help="Also time SUM episodes/s on this benchmark's episodes (e.g. vh7): each distinct "
        "observation once vs the naive per-episode loop.")] = None,
    limit: Annotated[int, typer.Option(min=1, help="Episodes of --benchmark.")] = 200,
    data: DataOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Items per second of vheval's batched adapters vs a naive per-episode loop, same run."""
    from vheval.bench.models import bench_models as run

    rows = run(size, models=models.split(",") if models else None,
               batches=_batch_sizes(batches), items=items,
               naive_items=naive_items, device=device, dtype=dtype, threads=threads)
    extra = (_distinct(benchmark, data, limit, size, device, naive_items or 4)
             if benchmark else None)
    if as_json:
        out = [r.to_json() for r in rows]
        print(json.dumps(out if extra is None else {"rows": out, "distinct": extra}, indent=2))
        return
    table = Table(title=f"vheval bench models --size {size}")
    for col in ("role", "model", "batch", "items/s", "naive/s", "speedup", "cpu speedup",
                "equal", "peak MB", "max_new_tokens"):
        table.add_column(col)
    for r in rows:
        table.add_row(r.role, r.model, str(r.batch), f"{r.items_per_s:.2f}",
                      f"{r.naive_items_per_s:.2f}", f"{r.speedup:.2f}x", f"{r.cpu_speedup:.2f}x",
                      str(r.outputs_equal),
                      f"{r.peak_rss_mb:.0f}", str(r.max_new_tokens))
    console.print(table)
    if extra is not None:
        console.print(extra)


def _distinct(benchmark: str, data: object, limit: int, size: str, device: str,
              naive_items: int) -> dict[str, object]:
    from pathlib import Path

    from vheval.bench.models import distinct_observation_bench, observations_of, resolve_device
    from vheval.data import load_benchmark
    from vheval.models.checkpoint import Checkpoint
    from vheval.models.hf_sum import SUM_DECODING, HFCaptioner
    from vheval.models.hub_configs import repos_for
    from vheval.models.spec_build import model_from_spec, special_ids_of
    from vheval.models.tokenizers import train_family_tokenizer

    eps = load_benchmark(benchmark, data=data if isinstance(data, (str, Path)) else None)
    episodes = list(eps.episodes)[:limit]
    spec = next(s for s in repos_for(size) if s.arch == "blip")
    tok = train_family_tokenizer("wordpiece", [e.description for e in episodes], vocab_size=2000)
    dev = resolve_device(device)
    model = model_from_spec(spec, ids=special_ids_of(tok)).to(dev)
    from vheval.bench.models import _exact_length, _processor
    from vheval.models.types import Decoding

    # every caption exactly 20 tokens in both loops (about the oracle summaries' mean, 19 in
    # the bench's BLIP tokenizer): random weights would otherwise stop anywhere
    cap = _exact_length(model, min(20, SUM_DECODING.max_new_tokens))
    captioner = HFCaptioner("blip", Checkpoint(spec.repo, Path("."), True, "sha256:random"),
                            model, _processor(spec), tok, dev, Decoding(max_new_tokens=cap))
    return {"benchmark": benchmark, "model": spec.repo,
            **distinct_observation_bench(observations_of(episodes), captioner,
                                         naive_items=naive_items)}


def register(app: typer.Typer, *, data: typer.Typer, bench: typer.Typer, setup: typer.Typer,
             train: typer.Typer) -> None:
    """Add ``bench models``."""
    bench.command("models")(bench_models)


def _batch_sizes(text: str) -> tuple[int, ...]:
    """``--batches`` as positive integers; anything else is a usage error (exit 2)."""
    from vheval.errors import ConfigError

    try:
        sizes = tuple(int(b) for b in text.split(","))
    except ValueError:
        sizes = ()
    if not sizes or min(sizes) < 1:
        raise ConfigError(f"--batches {text!r} is not a comma-separated list of positive integers",
                          hint="e.g. --batches 1,8,32")
    return sizes
