"""Held-out comparison of APMs: zero-shot, retrieval, fine-tuned (greedy, with/without grammar).

``heldout_table`` reproduces the acceptance numbers of docs/design/training.md: each system
predicts programs for the held-out episodes of a benchmark (the same split as training) and
:func:`score_programs` executes them. Retrieval is fitted on the training split only.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .apm import build_grammar, generation_budget, load_apm
from .data import ApmExample, SummarySource, apm_examples, episode_summary, split_episodes
from .evaluate import episode_contexts, score_programs
from .imitation import predict_programs

if TYPE_CHECKING:
    from vheval.data.episode import Episode

__all__ = ["Row", "format_table", "heldout_table"]


@dataclass(frozen=True, slots=True)
class Row:
    """One system's scores on one held-out set."""

    system: str
    """Label (``retrieval``, ``zero-shot tiny``, ``il``, ``il+grammar``...)."""
    split: str
    """``val`` (held-out in-distribution episodes) or ``novel``."""
    scores: dict[str, float]
    """:func:`score_programs` output."""
    programs: list[str]
    """The predicted programs, in episode order."""


def _retrieval(train: Sequence[Episode], examples: Sequence[ApmExample],
               episodes: Sequence[Episode],
               graph_of: Callable[[Episode], Mapping[str, Any]],
               summaries: Mapping[str, str]) -> list[str]:
    from vheval.models import build_predictor
    from vheval.models.types import ActionRequest

    model = build_predictor("retrieval")
    model.fit(train)
    reqs = [ActionRequest(e.id, e.env_id, e.task_title, e.description, summaries[e.id],
                          graph=dict(graph_of(e))) for e in episodes]
    return model.predict(reqs)


def heldout_table(
    systems: Mapping[str, tuple[str, str | Path]],
    *,
    episodes: Sequence[Episode],
    graph_of: Callable[[Episode], Mapping[str, Any]],
    summaries: SummarySource = "oracle",
    val_fraction: float = 0.25,
    split_seed: int = 0,
    zero_shot: str | Path | None = None,
) -> list[Row]:
    """Scores of retrieval and of each checkpoint (greedy, unconstrained and grammar-constrained)
    on the held-out and novel episodes.

    Args:
        systems: label -> (arch, checkpoint folder).
        episodes: the benchmark's episodes.
        graph_of: episode -> initial graph.
        summaries: the summaries the APMs were trained with.
        val_fraction, split_seed: the training split (must match the checkpoints' cards).
        zero_shot: an untrained tiny checkpoint folder (arch bart) to score as "zero-shot".
    """
    splits = split_episodes(episodes, val_fraction=val_fraction, seed=split_seed)
    train_targets = [e.target for e in apm_examples(splits.train, summaries=summaries,
                                                    graph_of=graph_of)]
    rows: list[Row] = []
    all_systems = dict(systems)
    tmp = None
    if zero_shot == "tiny":
        tmp = tempfile.TemporaryDirectory(prefix="vheval-zero-shot-")
        zero_shot = _zero_shot_tiny(Path(tmp.name), episodes, graph_of, summaries,
                                    splits.train)
    if zero_shot is not None:
        all_systems = {"zero-shot tiny": ("bart", zero_shot), **all_systems}
    for split_name, eps in (("val", splits.val), ("novel", splits.novel)):
        if not eps:
            continue
        examples = apm_examples(eps, summaries=summaries, graph_of=graph_of)
        contexts = episode_contexts(eps, graph_of)
        by_id = {e.id: episode_summary(e, graph_of(e), summaries) for e in eps}
        progs = _retrieval(splits.train, examples, eps, graph_of, by_id)
        rows.append(Row("retrieval", split_name, score_programs(examples, progs, contexts), progs))
        for label, (arch, folder) in all_systems.items():
            model, tokenizer = load_apm(arch, folder)
            vocab = int(model.get_output_embeddings().weight.shape[0])
            grammars = {"": None,
                        " +grammar": build_grammar(tokenizer, vocab, train_targets, reached=False),
                        " +grammar+reached": build_grammar(tokenizer, vocab, train_targets)}
            for suffix, grammar in grammars.items():
                progs = predict_programs(model, tokenizer, examples, grammar=grammar,
                                         max_new_tokens=generation_budget(tokenizer,
                                                                          train_targets))
                name = label + suffix
                rows.append(Row(name, split_name, score_programs(examples, progs, contexts),
                                progs))
    if tmp is not None:
        tmp.cleanup()
    return rows


def _zero_shot_tiny(folder: Path, episodes: Sequence[Episode],
                    graph_of: Callable[[Episode], Mapping[str, Any]], summaries: SummarySource,
                    train: Sequence[Episode]) -> Path:
    """The untrained tiny BART that ``vheval train apm --init tiny`` starts from (same
    tokenizer texts, seed 0)."""
    from vheval.models.tiny import build_tiny

    from .apm import _tokenizer_texts

    examples = apm_examples(train, summaries=summaries, graph_of=graph_of)
    return build_tiny("bart", folder, texts=_tokenizer_texts(
        examples, [graph_of(e) for e in episodes]), seed=0)


def main(argv: Sequence[str]) -> None:
    """``python -m vheval.models.train.measure LABEL=DIR ...``: the acceptance table (bart)."""
    from vheval.data import load_benchmark, load_graph

    bench = load_benchmark("demo")
    systems = {a.split("=", 1)[0]: ("bart", a.split("=", 1)[1]) for a in argv}

    def graph_of(e: Episode) -> Mapping[str, Any]:
        return load_graph(e.graph)

    print(format_table(heldout_table(systems, episodes=bench.episodes, graph_of=graph_of,
                                     zero_shot="tiny")))



def format_table(rows: Sequence[Row]) -> str:
    """A Markdown table of the rows (fractions x100)."""
    head = ("| split | system | n | executable | exec rate | success | GCR | distinct/gold |\n"
            "|---|---|---|---|---|---|---|---|")
    lines = [head]
    for r in rows:
        s = r.scores
        lines.append(
            f"| {r.split} | {r.system} | {int(s['n'])} | {100 * s['executable']:.1f} | "
            f"{100 * s['exec_rate']:.1f} | {100 * s['success']:.1f} | {100 * s['gcr']:.1f} | "
            f"{int(s['distinct_outputs'])}/{int(s['distinct_gold'])} |")
    return "\n".join(lines)


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])
