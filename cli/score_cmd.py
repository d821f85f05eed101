"""``vheval score``, ``vheval setup spice`` and ``vheval bench metrics``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table
from vheval_cli._common import DataOpt, JsonOpt, console

MetricsOpt = Annotated[
    str | None,
    typer.Option("--metrics", help="Comma-separated: Bleu,METEOR,ROUGE_L,CIDEr,SPICE (default all)."),
]


def score(
    refs: Annotated[Path, typer.Option("--refs", help="References: JSON {id: \\[ref, ...]} or JSONL {id, refs}.")],
    hyps: Annotated[Path, typer.Option("--hyps", help="Hypotheses: JSON {id: \\[hyp]} or JSONL {id, hyp}.")],
    metrics: MetricsOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Score hypotheses against references with pycocoevalcap's metrics (fractions; table x100)."""
    from vheval.metrics import score_grid_detailed
    from vheval.metrics.files import load_hyps, load_refs

    result = score_grid_detailed({"all": (load_refs(refs), load_hyps(hyps))}, metrics=metrics,
                                 strict=True)["all"]
    if as_json:
        typer.echo(json.dumps({**result.corpus, "n": result.n, "cider_scope": "all items scored",
                               "unavailable": result.unavailable}, indent=2))
        return
    table = Table("metric", "score (x100)", title=f"vheval score (n={result.n})",
                  caption=f"CIDEr IDF over the {result.n} items scored together")
    for key, value in result.corpus.items():
        table.add_row(key, "n/a [1]" if value is None else f"{100 * value:.2f}")
    console.print(table)
    for i, (key, why) in enumerate(result.unavailable.items(), 1):
        console.print(f"[{i}] {key} unavailable: {why}", highlight=False)


def setup_spice(
    dest: Annotated[Path | None, typer.Option("--dest", help="Folder for the jars (default: vheval's cache).")] = None,
) -> None:
    """Download Stanford CoreNLP 3.6.0 (SPICE's parser) from Maven Central, checking hashes."""
    from vheval.metrics.spice import setup_spice as install

    result = install(dest)
    verb = "downloaded" if result.downloaded else "already present"
    console.print(f"CoreNLP 3.6.0 {verb} in {result.folder}", highlight=False)
    for jar, digest in result.sha256.items():
        console.print(f"  {jar}  sha256 {digest}", highlight=False)


def bench_metrics(
    data: DataOpt = None,
    pairs: Annotated[int, typer.Option("--pairs", min=1, help="Scored pairs in total.")] = 500,
    cells: Annotated[int, typer.Option("--cells", min=1, help="Cells of the grid (7 envs x 9 pairs = 63).")] = 63,
    as_json: JsonOpt = False,
    verbose: Annotated[bool, typer.Option("--verbose", help="Show the Java tools' own stderr output (hidden by default).")] = False,
) -> None:
    """Naive per-cell pycocoevalcap loop vs vheval's grid scoring, same data, same run."""
    from vheval.bench.metrics import run_metrics_bench

    result = run_metrics_bench(data, n_pairs=pairs, n_cells=cells, progress=not as_json,
                               verbose=verbose)
    if as_json:
        typer.echo(json.dumps(result.to_json(), indent=2))
        return
    console.print(result.summary(), highlight=False)
    if not result.identical:
        raise typer.Exit(1)


def register(app: typer.Typer, *, data: typer.Typer, bench: typer.Typer, setup: typer.Typer,
             train: typer.Typer) -> None:
    app.command("score")(score)
    setup.command("spice")(setup_spice)
    bench.command("metrics")(bench_metrics)
