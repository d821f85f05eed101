"""``vheval train sum`` and ``vheval train apm``: fine-tune checkpoints on a benchmark."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Annotated, Any

import typer
from vheval_cli._common import DataOpt, JsonOpt, console, finite_in, seed_option

_Out = Annotated[Path, typer.Option("--out", help="Output folder (resumes when it holds a run; a "
                                    "folder vheval did not write is refused unless --force).")]
_Init = Annotated[str, typer.Option(help="tiny (random tiny model) or a checkpoint folder.")]
_Steps = Annotated[int | None, typer.Option(
    min=1, help="Optimiser steps (default: measured per objective).")]
_Lr = Annotated[float | None, typer.Option(help="Peak AdamW learning rate.",
                                           callback=finite_in(0, low_open=True))]
_Batch = Annotated[int | None, typer.Option(min=1, help="Examples per step.")]
_Seed = Annotated[int, seed_option("Seed (data order, init, sampling).")]
_Bench = Annotated[str, typer.Option(help="Benchmark name (demo, vh7).")]
_Summ = Annotated[str, typer.Option(help="Summaries: oracle | reference.")]
_Threads = Annotated[int, typer.Option(min=0, help="Torch CPU threads (1 measured fastest; "
                                                   "0 = torch's choice).")]
_Force = Annotated[bool, typer.Option(
    "--force", help="Write into an existing --out folder vheval did not write (same-named "
                    "files are replaced).")]
_Quiet = Annotated[bool, typer.Option("--no-progress", help="No progress bar.")]
_ThroughApm = Annotated[str | None, typer.Option(
    "--apm", help="Train the SUM through this frozen APM (NAME=CKPT, e.g. bert=DIR).")]
_Coupling = Annotated[str, typer.Option(help="How the APM reads the SUM: text | latent.")]
_Seeds = Annotated[str | None, typer.Option(
    "--seeds", help="Train one trial per seed (comma list, e.g. 0,1,2) into OUT/seed-N, each "
                    "with its card; an --init folder of trials gives trial N its seed-N.")]


#: files of a checkpoint folder written before vheval marked its folders (still vheval's)
_LEGACY = ("training_card.json", "checkpoint-last/trainer_state.json", "seed-*/training_card.json",
           "seed-*/checkpoint-last/trainer_state.json")


def _trials(out: Path, init: str, seed: int, seeds: str | None, *, force: bool = False,
            reads: tuple[str | None, ...] = ()) -> list[tuple[int, Path, str]]:
    """(seed, out, init) per training run: one, or one per ``--seeds`` trial.

    Every output folder is claimed first (``vheval.fileio.claim_output_dir``): a folder vheval
    did not write, or one that is an input (``--init``, a ``--sum``/``--apm`` checkpoint), is
    refused before any work, and each is marked as vheval's before its training writes."""
    from vheval.fileio import claim_output_dir

    inputs = [init if init != "tiny" else None,
              *(spec.partition("=")[2] or None for spec in reads if spec)]
    if seeds is None:
        plan = [(seed, out, init)]
    else:
        from vheval.errors import ConfigError
        from vheval.models.train.loop import parse_seeds, trial_plan

        if seed != 0:
            raise ConfigError("pass either --seed or --seeds, not both")
        claim_output_dir(out, kind="checkpoint", force=force, inputs=inputs, legacy=_LEGACY)
        plan = [(t.seed, t.out, t.init) for t in trial_plan(out, parse_seeds(seeds), init)]
    for _seed, t_out, t_init in plan:
        claim_output_dir(t_out, kind="checkpoint", force=force, legacy=_LEGACY,
                         inputs=[*inputs, t_init if t_init != "tiny" else None])
    return plan


@contextmanager
def _start(out: Path, trials_of: Path | None) -> Iterator[Path]:
    """Mark ``out`` (and ``trials_of``, the ``--seeds`` folder above it) as vheval's while its
    training writes (see :func:`_trials`); a training that fails before writing leaves no
    folder behind."""
    from vheval.fileio import marked_output_dir

    with ExitStack() as stack:
        if trials_of is not None:
            stack.enter_context(marked_output_dir(trials_of, kind="checkpoint"))
        yield stack.enter_context(marked_output_dir(out, kind="checkpoint"))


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
    from vheval.terminal import styled

    console.print(styled("checkpoint: ", (str(out), "bold"), f" ({card['elapsed_s']:.1f}s)"),
                  highlight=False)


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
    label_smoothing: Annotated[float, typer.Option(help="Cross-entropy label smoothing.",
                                                   callback=finite_in(0, 1))] = 0.0,
    seed: _Seed = 0,
    seeds: _Seeds = None,
    threads: _Threads = 1,
    no_progress: _Quiet = False,
    as_json: JsonOpt = False,
    objective: Annotated[str, typer.Option(
        help="ce (captioning cross-entropy) | il | reinforce (both through a frozen --apm).")] = "ce",
    apm: _ThroughApm = None,
    coupling: _Coupling = "latent",
    projection: Annotated[str, typer.Option(
        help="Latent projection: auto (identity at equal widths) | linear | identity.")] = "auto",
    samples: Annotated[int, typer.Option(help="REINFORCE: captions per observation (k).")] = 4,
    baseline: Annotated[str, typer.Option(help="REINFORCE baseline: greedy | beam-mean.")] = "beam-mean",
    reward: Annotated[str, typer.Option(help="REINFORCE reward: exec | success | gcr.")] = "exec",
    force: _Force = False,
) -> None:
    """Fine-tune a captioner (SUM): captioning cross-entropy, or through a frozen APM."""
    if apm is not None or objective != "ce":
        from vheval.models.train.through_apm import through_settings, train_sum_through_apm

        for t_seed, t_out, t_init in _trials(out, init, seed, seeds, force=force, reads=(apm,)):
            through = through_settings(
                t_out, objective=objective, apm=apm, init=t_init, arch=arch, coupling=coupling,
                projection=projection, benchmark=benchmark, data=data, view=view, steps=steps,
                lr=lr, batch_size=batch_size, samples=samples, baseline=baseline, reward=reward,
                seed=t_seed, threads=threads)
            with _start(t_out, out if seeds else None):
                report = train_sum_through_apm(through, progress=not no_progress)
            _report(report.card, report.out, as_json)
        return
    from vheval.models.train.sum import sum_settings
    from vheval.models.train.sum import train_sum as run

    for t_seed, t_out, t_init in _trials(out, init, seed, seeds, force=force):
        settings = sum_settings(t_out, arch=arch, init=t_init, benchmark=benchmark, data=data,
                                view=view, summaries=summaries, steps=steps, lr=lr,
                                batch_size=batch_size, label_smoothing=label_smoothing,
                                seed=t_seed, threads=threads)
        with _start(t_out, out if seeds else None):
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
    il_weight: Annotated[float, typer.Option(help="REINFORCE: weight of an added imitation term.",
                                             callback=finite_in(0))] = 0.0,
    data: DataOpt = None,
    benchmark: _Bench = "demo",
    summaries: _Summ = "oracle",
    mode: Annotated[str, typer.Option(help="program | next_step.")] = "program",
    steps: _Steps = None,
    lr: _Lr = None,
    batch_size: _Batch = None,
    label_smoothing: Annotated[float, typer.Option(help="Imitation label smoothing.",
                                                   callback=finite_in(0, 1))] = 0.1,
    no_grammar: Annotated[bool, typer.Option("--no-grammar", help="Unconstrained decoding.")] = False,
    seed: _Seed = 0,
    seeds: _Seeds = None,
    threads: _Threads = 1,
    tokenizer: Annotated[str | None, typer.Option(
        help="--init tiny tokenizer: word (default) | bpe | wordpiece | unigram.")] = None,
    vocab_size: Annotated[int, typer.Option(help="Sub-word tokenizer vocabulary size.")] = 2000,
    no_progress: _Quiet = False,
    as_json: JsonOpt = False,
    sum_: Annotated[str | None, typer.Option(
        "--sum", help="Train on this frozen SUM's outputs (NAME=CKPT) instead of --summaries.")] = None,
    coupling: _Coupling = "text",
    projection: Annotated[str, typer.Option(
        help="--sum with latent coupling: auto | linear | identity (when the SUM has none).")] = "auto",
    force: _Force = False,
) -> None:
    """Fine-tune an APM by imitation or by REINFORCE with interpreter rewards."""
    from vheval.models.train.apm import apm_settings
    from vheval.models.train.apm import train_apm as run

    for t_seed, t_out, t_init in _trials(out, init, seed, seeds, force=force, reads=(sum_,)):
        settings = apm_settings(
            t_out, arch=arch, init=t_init, objective=objective, benchmark=benchmark, data=data,
            summaries=summaries, mode=mode, reward=reward, baseline=baseline, samples=samples,
            sampling=sampling, steps=steps, lr=lr, batch_size=batch_size, seed=t_seed,
            label_smoothing=label_smoothing, il_weight=il_weight, grammar=not no_grammar,
            threads=threads, tokenizer=tokenizer, vocab_size=vocab_size)
        if sum_ is None and coupling != "text":
            from vheval.errors import ConfigError

            raise ConfigError("--coupling latent trains the APM on a SUM's hidden states",
                              hint="name the frozen SUM with --sum NAME=CKPT")
        with _start(t_out, out if seeds else None):
            if sum_ is not None:
                from vheval.models.train.apm_on_sum import train_apm_on_sum

                report = train_apm_on_sum(settings, sum_spec=sum_, coupling=coupling,
                                          projection=projection, progress=not no_progress)
            else:
                report = run(settings, progress=not no_progress)
        _report(report.card, report.out, as_json)


def register(app: typer.Typer, *, data: typer.Typer, bench: typer.Typer, setup: typer.Typer,
             train: typer.Typer) -> None:
    """Add ``train sum`` and ``train apm``."""
    train.command("sum")(train_sum)
    train.command("apm")(train_apm)
