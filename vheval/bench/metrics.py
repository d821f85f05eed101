"""``vheval bench metrics``: a naive per-cell pycocoevalcap loop vs vheval's grid scoring.

Both run in one process on the same cells, built from real VirtualHome programs: refs = a
program's action words and its description, hyp = a deterministically perturbed copy of the
action words (a step dropped, two steps swapped, a verb replaced, or the description with its
punctuation and case changed). The naive loop is what people write: for each cell a fresh
``PTBTokenizer`` for refs and hyps, and fresh ``Bleu``, ``Meteor`` (a JVM and its paraphrase table
per cell), ``Rouge`` and ``Cider``. vheval scores the same grid with one tokenizer pass and one
METEOR JVM (started inside the timed region). The numbers must be identical; the ratio of the
two wall times is the speed-up (target >= 30x for 63 cells).
"""

from __future__ import annotations

import contextlib
import io
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from vheval.errors import DataError
from vheval.paths import data_root

__all__ = [
    "BENCH_METRICS",
    "MetricsBenchResult",
    "bench_cells",
    "bench_pairs",
    "grid_scores",
    "load_program_texts",
    "naive_scores",
    "run_metrics_bench",
]

#: the metrics both sides compute (SPICE needs CoreNLP and is scored per item anyway)
BENCH_METRICS = ("Bleu_1", "Bleu_2", "Bleu_3", "Bleu_4", "METEOR", "ROUGE_L", "CIDEr")

Pair = tuple[str, list[str], str]
Cells = dict[str, tuple[dict[str, list[str]], dict[str, str]]]
Scores = dict[str, dict[str, tuple[float, list[float]]]]


def _is_program(name: str) -> bool:
    return "executable_programs/" in name and name.endswith(".txt")


def load_program_texts(data: Path | None = None, *, limit: int | None = None
                       ) -> list[tuple[str, str]]:
    """``(member, text)`` of the official dataset's program files under ``data``.

    ``data`` is a data root (dir, ``.zip`` or ``.tar.*``) or a folder that holds such an archive
    (``programs_processed*``, directly or in ``virtualhome/``); default: the one data-root rule of
    :func:`vheval.paths.data_root` (``$VHEVAL_DATA``, the user data dir, ``../shared/virtualhome``).

    Raises:
        DataError: no program files found.
    """
    from vheval.data.sources import is_archive, open_source

    root = data_root(data)
    candidates = [root]
    for folder in (root, root / "virtualhome"):
        if folder.is_dir():
            candidates += sorted(p for p in folder.iterdir()
                                 if p.name.startswith("programs_processed") and is_archive(p))
    for path in candidates:
        if not path.exists():
            continue
        texts = []
        for name, raw in open_source(path).iter_members(_is_program):
            texts.append((name, raw.decode("utf-8", "replace")))
            if limit is not None and len(texts) >= limit:
                break
        if texts:
            return sorted(texts)
    raise DataError("no VirtualHome program files (executable_programs/**/*.txt) found",
                    path=root, hint="pass --data pointing at the program dataset (dir or archive)")


def _perturb_steps(steps: list[str], i: int) -> list[str]:
    steps = list(steps)
    kind = i % 4
    if kind == 0 and len(steps) > 1:
        del steps[i % len(steps)]
    elif kind == 1 and len(steps) > 1:
        j = i % (len(steps) - 1)
        steps[j], steps[j + 1] = steps[j + 1], steps[j]
    elif kind == 2 and steps:
        j = i % len(steps)
        steps[j] = "[LOOKAT]" + steps[j].split("]", 1)[-1]
    return steps


def bench_pairs(texts: Sequence[tuple[str, str]], n_pairs: int) -> list[Pair]:
    """``n_pairs`` deterministic ``(id, refs, hyp)`` triples (cycling through ``texts``)."""
    from vheval.program import program_to_words

    if not texts:
        raise DataError("no program texts to build benchmark pairs from")
    pairs: list[Pair] = []
    for i in range(n_pairs):
        name, text = texts[i % len(texts)]
        lines = text.split("\n")
        description = lines[1].strip() if len(lines) > 1 else ""
        steps = [ln for ln in lines[2:] if ln.strip()]
        refs = [program_to_words("\n".join(steps)), description or lines[0]]
        if i % 5 == 4:
            hyp = (description.upper() if i % 2 else description.replace(",", " ,")) + " ."
        else:
            hyp = program_to_words("\n".join(_perturb_steps(steps, i)))
        pairs.append((f"{i}:{name}", refs, hyp))
    return pairs


def bench_cells(pairs: Sequence[Pair], n_cells: int) -> Cells:
    """Round-robin the pairs into ``n_cells`` cells (``cell00`` ...)."""
    cells: Cells = {}
    width = len(str(n_cells - 1))
    for i, (k, refs, hyp) in enumerate(pairs):
        r, h = cells.setdefault(f"cell{i % n_cells:0{width}d}", ({}, {}))
        r[k] = refs
        h[k] = hyp
    return cells


def naive_scores(cells: Cells, *, on_cell: Callable[[int], None] | None = None,
                 verbose: bool = False) -> Scores:
    """Each cell with fresh pycocoevalcap objects, as a per-cell evaluation loop does.

    pycocoevalcap's JVMs print to the inherited stderr; that chatter is hidden unless
    ``verbose`` (see :func:`vheval.metrics.java.java_chatter_hidden`).
    """
    from vheval.metrics.java import java_chatter_hidden

    out: Scores = {}
    for n, (cell, (refs, hyps)) in enumerate(cells.items()):
        with java_chatter_hidden(verbose=verbose):
            out[cell] = _naive_cell(refs, hyps)
        if on_cell is not None:
            on_cell(n + 1)
    return out


def _naive_cell(refs: dict[str, list[str]], hyps: dict[str, str]
                ) -> dict[str, tuple[float, list[float]]]:
    from pycocoevalcap.bleu.bleu import Bleu
    from pycocoevalcap.cider.cider import Cider
    from pycocoevalcap.meteor.meteor import Meteor
    from pycocoevalcap.rouge.rouge import Rouge
    from pycocoevalcap.tokenizer.ptbtokenizer import PTBTokenizer

    gts = PTBTokenizer().tokenize({k: [{"caption": r} for r in v] for k, v in refs.items()})
    res = PTBTokenizer().tokenize({k: [{"caption": hyps[k]}] for k in refs})
    scores: dict[str, tuple[float, list[float]]] = {}
    with contextlib.redirect_stdout(io.StringIO()):  # Bleu prints its counts
        bleu, bleus = Bleu(4).compute_score(gts, res)
    for j in range(4):
        scores[f"Bleu_{j + 1}"] = (float(bleu[j]), [float(x) for x in bleus[j]])
    meteor = Meteor()
    try:
        m, ms = meteor.compute_score(gts, res)
    finally:
        meteor.__del__()  # stop its JVM now rather than at garbage collection
    scores["METEOR"] = (float(m), [float(x) for x in ms])
    r, rs = Rouge().compute_score(gts, res)
    scores["ROUGE_L"] = (float(r), [float(x) for x in rs])
    c, cs = Cider().compute_score(gts, res)
    scores["CIDEr"] = (float(c), [float(x) for x in cs])
    return scores


def grid_scores(cells: Cells) -> Scores:
    """The same grid through :func:`vheval.metrics.score_grid_detailed` with its own METEOR JVM."""
    from vheval.metrics.java import MeteorProcess
    from vheval.metrics.text import score_grid_detailed

    meteor = MeteorProcess()
    try:
        got = score_grid_detailed(cells, metrics=list(BENCH_METRICS), meteor=meteor)
    finally:
        meteor.close()
    out: Scores = {}
    for cell, ts in got.items():
        out[cell] = {}
        for key in BENCH_METRICS:
            value = ts.corpus[key]
            if value is None:
                raise DataError(f"{key} unavailable in cell {cell}: {ts.unavailable.get(key)}")
            out[cell][key] = (value, list(ts.items[key]))
    return out


@dataclass(frozen=True, slots=True)
class MetricsBenchResult:
    """Timings and agreement of the two ways of scoring one grid."""

    n_pairs: int
    """scored pairs"""
    n_cells: int
    """cells of the grid"""
    naive_s: float
    """wall time of the naive per-cell loop"""
    grid_s: float
    """wall time of vheval's grid scoring (METEOR JVM start included)"""
    speedup: float
    """``naive_s / grid_s``"""
    max_abs_diff: float
    """largest |naive - grid| over every cell, metric and item"""
    identical: bool
    """whether every number agrees within 1e-12"""
    metrics: tuple[str, ...]
    """the metrics compared"""
    jvm_starts_naive: int
    """JVMs the naive loop started (2 tokenizers + 1 METEOR per cell)"""
    jvm_starts_grid: int
    """JVMs vheval started (1 tokenizer + 1 METEOR)"""

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return {"schema_version": 1, "bench": "metrics", **asdict(self),
                "metrics": list(self.metrics)}

    def summary(self) -> str:
        """Human-readable lines."""
        return (f"{self.n_pairs} pairs in {self.n_cells} cells, metrics {', '.join(self.metrics)}\n"
                f"naive per-cell pycocoevalcap: {self.naive_s:8.1f} s "
                f"({self.jvm_starts_naive} JVM starts)\n"
                f"vheval score_grid:            {self.grid_s:8.1f} s "
                f"({self.jvm_starts_grid} JVM starts)\n"
                f"speed-up {self.speedup:.1f}x; max |diff| {self.max_abs_diff:.3g} -> "
                + ("identical" if self.identical else "NUMBERS DIFFER"))


def _max_diff(a: Scores, b: Scores) -> float:
    worst = 0.0
    for cell, scores in a.items():
        for key, (corpus, items) in scores.items():
            other_corpus, other_items = b[cell][key]
            if len(items) != len(other_items):
                return float("inf")
            worst = max(worst, abs(corpus - other_corpus),
                        *(abs(x - y) for x, y in zip(items, other_items, strict=True)))
    return worst


def run_metrics_bench(data: Path | None = None, *, n_pairs: int = 500, n_cells: int = 63,
                      progress: bool = False, verbose: bool = False) -> MetricsBenchResult:
    """Build the grid from real programs, time both ways, compare every number.

    ``verbose`` lets pycocoevalcap's Java chatter through to stderr (hidden otherwise).
    """
    if n_cells > n_pairs:
        raise DataError(f"--cells {n_cells} exceeds --pairs {n_pairs}: every cell needs a pair")
    cells = bench_cells(bench_pairs(load_program_texts(data), n_pairs), n_cells)
    start = time.perf_counter()
    grid = grid_scores(cells)
    grid_s = time.perf_counter() - start

    def tick(n: int) -> None:
        if progress:
            print(f"\rnaive loop: cell {n}/{len(cells)}", end="", file=sys.stderr, flush=True)

    start = time.perf_counter()
    naive = naive_scores(cells, on_cell=tick, verbose=verbose)
    naive_s = time.perf_counter() - start
    if progress:
        print(file=sys.stderr)
    diff = _max_diff(naive, grid)
    return MetricsBenchResult(n_pairs, len(cells), naive_s, grid_s, naive_s / grid_s, diff,
                              diff <= 1e-12, BENCH_METRICS, 3 * len(cells), 2)
