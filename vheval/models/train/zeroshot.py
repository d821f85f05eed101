"""Zero-shot reference checkpoints: the tiny models exactly as training starts from them.

The seed paper's zero-shot rows use public pretrained checkpoints, which need the network. The
offline substitute bundled in ``checkpoints/`` is the untrained tiny model: the same tokenizer
and the same seeded random initialisation that ``vheval train apm|sum --init tiny`` starts
from, saved without a single optimiser step. Its card says ``regime: "untrained (random init)"``
(not "zero-shot", which names a *pretrained* checkpoint used without fine-tuning) and
``objective: "none"``, so the untrained vs fine-tuned tables compare the fine-tuned checkpoints
with their own starting point. The APM card declares no decoding grammar (a grammar's verb
arities are learned from training programs, which a zero-shot model has not seen).

``python -m vheval.models.train.zeroshot apm|sum --out DIR [--seed N]``
(scripts/build_checkpoints.sh).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .apm import _init_model, _pairs, apm_settings, untie_output_embeddings
from .card import versions, write_card
from .data import caption_examples, data_hash, split_episodes
from .evaluate import episode_contexts, score_programs
from .imitation import predict_programs
from .sum import _init, benchmark_geometry, sum_settings

#: the regime of a model no optimiser step has touched (tables: "untrained (random init)")
UNTRAINED = "untrained (random init)"

if TYPE_CHECKING:
    from vheval.data.episode import Episode

__all__ = ["NOTE", "build_zeroshot_apm", "build_zeroshot_sum", "main"]

#: what the cards say about these checkpoints
NOTE = ("random-init tiny model, no training: the tokenizer and seeded initialisation that "
        "`vheval train --init tiny` starts from (public pretrained checkpoints would need the "
        "network, so this offline stand-in is the zero-shot reference)")


def build_zeroshot_apm(out: Path, *, arch: str = "bart", seed: int = 0,
                       benchmark: str = "demo", data: Path | None = None,
                       episodes: Sequence[Episode] | None = None,
                       graph_of: Callable[[Episode], Mapping[str, Any]] | None = None,
                       ) -> dict[str, Any]:
    """Save the untrained tiny APM (tokenizer as ``train apm --init tiny``) to ``out``;
    returns the card (with its greedy, unconstrained scores on the validation episodes)."""
    import torch

    from vheval.data import load_benchmark, load_graph

    t0 = time.perf_counter()
    torch.set_num_threads(1)
    settings = apm_settings(out, arch=arch, seed=seed, benchmark=benchmark, data=data)
    all_eps = list(episodes if episodes is not None
                   else load_benchmark(benchmark, data=data).episodes)
    graph: Callable[[Episode], Mapping[str, Any]] = (
        graph_of if graph_of is not None else (lambda e: load_graph(e.graph)))
    splits = split_episodes(all_eps, val_fraction=settings.val_fraction, seed=settings.split_seed)
    train = _pairs(settings, splits.train, graph)
    val = _pairs(settings, splits.val, graph)
    model, tokenizer, init_info = _init_model(settings, train, [graph(e) for e in all_eps])
    if settings.untie_embeddings:  # the same starting weights as `train apm`
        untie_output_embeddings(model)
    model.eval()
    scores = (score_programs(val, predict_programs(model, tokenizer, val, grammar=None),
                             episode_contexts(splits.val, graph)) if val else {})
    out.mkdir(parents=True, exist_ok=True)
    model.save_pretrained(out, safe_serialization=True)
    tokenizer.save_pretrained(out)
    card = {
        "kind": "apm", "arch": arch, "objective": "none", "regime": UNTRAINED, "note": NOTE,
        "init": init_info, "seed": seed,
        "data": {"benchmark": benchmark, "tokenizer_texts_hash": data_hash(train),
                 "n_train": 0, "n_val": len(val), "summaries": settings.summaries,
                 "val_episodes": [e.id for e in splits.val], "split": splits.record()},
        "decoding": {"grammar": False, "strategy": "greedy"},
        "final_validation": scores,
        "elapsed_s": round(time.perf_counter() - t0, 2), "versions": versions(),
    }
    write_card(out, card)
    return card


def build_zeroshot_sum(out: Path, *, arch: str = "blip", seed: int = 0,
                       benchmark: str = "demo", data: Path | None = None) -> dict[str, Any]:
    """Save the untrained tiny SUM (tokenizer as ``train sum --init tiny``) to ``out``;
    returns the card."""
    import torch

    from vheval.data import load_benchmark

    t0 = time.perf_counter()
    torch.set_num_threads(1)
    settings = sum_settings(out, arch=arch, seed=seed, benchmark=benchmark, data=data)
    bench = load_benchmark(benchmark, data=data)
    splits = split_episodes(bench.episodes, val_fraction=settings.val_fraction,
                            seed=settings.split_seed)
    train = caption_examples(splits.train, view=settings.view, summaries=settings.summaries,
                             size=settings.image_size, graph_of=None,
                             geometry_of=benchmark_geometry(bench))
    captioner, info = _init(settings, train)
    out.mkdir(parents=True, exist_ok=True)
    captioner.model.save_pretrained(out, safe_serialization=True)
    captioner.tokenizer.save_pretrained(out)
    captioner.processor.save_pretrained(out)
    card = {
        "kind": "sum", "arch": arch, "objective": "none", "regime": UNTRAINED, "note": NOTE,
        "init": info, "seed": seed,
        "data": {"benchmark": benchmark, "tokenizer_texts_hash": data_hash(train), "n_train": 0,
                 "view": settings.view, "summaries": settings.summaries,
                 "split": splits.record()},
        "elapsed_s": round(time.perf_counter() - t0, 2), "versions": versions(),
    }
    write_card(out, card)
    return card


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m vheval.models.train.zeroshot apm|sum --out DIR [--arch A] [--seed N]``."""
    parser = argparse.ArgumentParser(prog="python -m vheval.models.train.zeroshot",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("kind", choices=("apm", "sum"))
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--arch", default=None)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--benchmark", default="demo")
    parser.add_argument("--data", type=Path, default=None)
    args = parser.parse_args(argv)
    where = {"benchmark": args.benchmark, "data": args.data}
    if args.kind == "apm":
        card = build_zeroshot_apm(args.out, arch=args.arch or "bart", seed=args.seed, **where)
    else:
        card = build_zeroshot_sum(args.out, arch=args.arch or "blip", seed=args.seed, **where)
    print(f"{args.out}: {card['kind']} {card['arch']} untrained (random init) "
          f"{card.get('final_validation', {})}")


if __name__ == "__main__":
    main()
