"""``vheval bench llm``: the LLM APM's requests/s and tokens/s, concurrent vs one at a time."""

from __future__ import annotations

import json
from typing import Annotated

import typer
from rich.table import Table
from vheval_cli._common import JsonOpt, console, err_console


def bench_llm(
    base_url: Annotated[str | None, typer.Option(
        "--base-url", help="An OpenAI-compatible API root (with --model).",
        show_default="a local transformers serve with the tiny chat LM")] = None,
    model: Annotated[str | None, typer.Option(help="Model name at --base-url.")] = None,
    requests: Annotated[int, typer.Option(min=1, help="Requests per pass.")] = 12,
    concurrency: Annotated[int, typer.Option(min=1, help="Requests in flight, concurrent side.")] = 8,
    repeats: Annotated[int, typer.Option(min=1, help="Passes per side (interleaved; median).")] = 3,
    max_tokens: Annotated[int, typer.Option(min=1, help="Completion tokens per reply.")] = 64,
    continuous_batching: Annotated[bool, typer.Option(
        help="Start the local server with --continuous-batching.")] = False,
    as_json: JsonOpt = False,
) -> None:
    """Requests/s and tokens/s: concurrent requests vs one at a time, same server, same run."""
    from vheval.bench.llm import bench_llm as measure

    rows = measure(base_url=base_url, model=model, requests=requests, concurrency=concurrency,
                   repeats=repeats, max_tokens=max_tokens,
                   continuous_batching=continuous_batching,
                   log=lambda msg: err_console.print(msg, highlight=False, markup=False))
    if as_json:
        typer.echo(json.dumps([r.to_json() for r in rows], indent=2))
        return
    table = Table(title=f"vheval bench llm ({rows[0].server})")  # no markup is parsed
    for col in ("mode", "in flight", "requests", "wall s", "req/s", "completion tok/s",
                "total tok/s", "speedup", "equal"):
        table.add_column(col)
    for r in rows:
        table.add_row(r.mode, str(r.concurrency), str(r.requests), f"{r.wall_s:.2f}",
                      f"{r.requests_per_s:.2f}", f"{r.completion_tokens_per_s:.1f}",
                      f"{r.total_tokens_per_s:.1f}", f"{r.speedup:.2f}x", str(r.outputs_equal))
    console.print(table)


def register(app: typer.Typer, *, bench: typer.Typer, **_: typer.Typer) -> None:
    bench.command("llm")(bench_llm)
