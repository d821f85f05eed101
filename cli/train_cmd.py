"""``vheval train sum`` and ``vheval train apm``: fine-tune checkpoints on a benchmark."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from vheval_cli._common import DataOpt, JsonOpt, console

_Out = Annotated[Path, typer.Option("--out", help="Output folder (resumes when it holds a run).")]
_Init = Annotated[str, typer.Option(help="tiny (random tiny model) or a checkpoint folder.")]
_Steps = Annotated[int | None, typer.Option(help="Optimiser steps (default: measured per objective).")]
_Lr = Annotated[float | None, typer.Option(help="Peak AdamW learning rate.")]
_Batch = Annotated[int | None, typer.Option(help="Examples per step.")]
_Seed = Annotated[int, typer.Option(help="Seed (data order, init, sampling).")]
_Bench = Annotated[str, typer.Option(help="Benchmark name (demo, vh7).")]
_Summ = Annotated[str, typer.Option(help="Summaries: oracle | reference.")]
_Threads = Annotated[int, typer.Option(help="Torch CPU threads (1 measured fastest).")]
_Quiet = Annotated[bool, typer.Option("--no-progress", help="No progress bar.")]


def _report(card: dict[str, Any], out: Path, as_json: bool) -> None:
    import json

    if as_json:
        typer.echo(json.dumps({"out": str(out), **card}, indent=2, default=str))
        return
    from rich.table import Table

    table = Table(title=f"{card['kind']} {card['arch']} ({card['objective']}): held-out validation")
    table.add_column("metric")
    table.add_column("value", justify="right")
    for key, value in card["final_validation"].items():
        table.add_row(key, f"{value:.4f}" if isinstance(value, float) else str(value))
    console.print(table)
    console.print(f"checkpoint: [bold]{out}[/] ({card['elapsed_s']:.1f}s)", highlight=False)


def train_sum(
    arch: Annotated[str, typer.Option(help="blip | git | vision-encoder-decoder.")],
    out: _Out,
    init: _Init = "tiny",
    data: DataOpt = None,
    benchmark: _Bench = "demo",
    view: Annotated[str, typer.Option(help="auto | first-person | front-person.")] = "auto",
    summaries: _Summ = "oracle",
    steps: _Steps = None,
    lr: _Lr = None,
    batch_size: _Batch = None,
    label_smoothing: Annotated[float, typer.Option(help="Cross-entropy label smoothing.")] = 0.0,
    seed: _Seed = 0,
    threads: _Threads = 1,
    no_progress: _Quiet = False,
    as_json: JsonOpt = False,
) -> None:
    """Fine-tune a captioner (SUM) with cross-entropy on rendered observation -> summary."""
    from vheval.models.train.sum import sum_settings
    from vheval.models.train.sum import train_sum as run

    settings = sum_settings(out, arch=arch, init=init, benchmark=benchmark, data=data, view=view,
                            summaries=summaries, steps=steps, lr=lr, batch_size=batch_size,
                            label_smoothing=label_smoothing, seed=seed, threads=threads)
    report = run(settings, progress=not no_progress)
    _report(report.card, report.out, as_json)


def train_apm(
    arch: Annotated[str, typer.Option(help="bart | t5 | bert | roberta.")],
    out: _Out,
    init: _Init = "tiny",
    objective: Annotated[str, typer.Option(help="il (imitation) | reinforce.")] = "il",
    baseline: Annotated[str, typer.Option(help="REINFORCE baseline: greedy | beam-mean.")] = "beam-mean",
    reward: Annotated[str, typer.Option(help="REINFORCE reward: exec | success | gcr.")] = "exec",
    samples: Annotated[int, typer.Option(help="REINFORCE: sequences per input (k).")] = 4,
    sampling: Annotated[str, typer.Option(help="REINFORCE: sample | beam.")] = "sample",
    il_weight: Annotated[float, typer.Option(help="REINFORCE: weight of an added imitation term.")] = 0.0,
    data: DataOpt = None,
    benchmark: _Bench = "demo",
    summaries: _Summ = "oracle",
    mode: Annotated[str, typer.Option(help="program | next_step.")] = "program",
    steps: _Steps = None,
    lr: _Lr = None,
    batch_size: _Batch = None,
    label_smoothing: Annotated[float, typer.Option(help="Imitation label smoothing.")] = 0.1,
    no_grammar: Annotated[bool, typer.Option("--no-grammar", help="Unconstrained decoding.")] = False,
    seed: _Seed = 0,
    threads: _Threads = 1,
    tokenizer: Annotated[str | None, typer.Option(
        help="--init tiny tokenizer: word (default) | bpe | wordpiece | unigram.")] = None,
    vocab_size: Annotated[int, typer.Option(help="Sub-word tokenizer vocabulary size.")] = 2000,
    no_progress: _Quiet = False,
    as_json: JsonOpt = False,
) -> None:
    """Fine-tune an APM by imitation or by REINFORCE with interpreter rewards."""
    from vheval.models.train.apm import apm_settings
    from vheval.models.train.apm import train_apm as run

    settings = apm_settings(
        out, arch=arch, init=init, objective=objective, benchmark=benchmark, data=data,
        summaries=summaries, mode=mode, reward=reward, baseline=baseline, samples=samples,
        sampling=sampling, steps=steps, lr=lr, batch_size=batch_size, seed=seed,
        label_smoothing=label_smoothing, il_weight=il_weight, grammar=not no_grammar,
        threads=threads, tokenizer=tokenizer, vocab_size=vocab_size)
    report = run(settings, progress=not no_progress)
    _report(report.card, report.out, as_json)


def register(app: typer.Typer, *, data: typer.Typer, bench: typer.Typer, setup: typer.Typer,
             train: typer.Typer) -> None:
    """Add ``train sum`` and ``train apm``."""
    train.command("sum")(train_sum)
    train.command("apm")(train_apm)
