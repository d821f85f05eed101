"""Random-weight base-size BLIP and BART checkpoints for timing ``vheval run`` at real size.

    python scripts/build_random_base.py OUT [--size base|large] [--benchmark vh7 --data ROOT]

writes ``OUT/blip`` and ``OUT/bart``: the public repos' configs (vheval.models.hub_configs) at
their real sizes and output vocabularies, random weights, tokenizers of each family trained on
the benchmark's texts (2000 pieces), and ``min_new_tokens`` in ``generation_config.json`` set
to the mean gold-program (BART) / oracle-summary (BLIP) length in that tokenizer, because
random weights stop anywhere (random BART emits ``</s>`` first). Then e.g.
``vheval run --benchmark vh7 --sum blip=OUT/blip --apm bart=OUT/bart --limit 200``.
Nothing is downloaded. The outputs are noise: this measures time and memory only.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--size", default="base", choices=("base", "large"))
    parser.add_argument("--benchmark", default="demo")
    parser.add_argument("--data", default=None)
    parser.add_argument("--benchmarks", default=None)
    args = parser.parse_args()

    from vheval.bench.models import _mean_tokens
    from vheval.data import load_benchmark, load_graph
    from vheval.models.hub_configs import repos_for
    from vheval.models.spec_build import save_spec_checkpoint
    from vheval.models.tokenizers import train_family_tokenizer
    from vheval.models.train.data import episode_summary, normalise_program

    kwargs = {"data": args.data} if args.data else {}
    if args.benchmarks:
        kwargs["benchmarks"] = args.benchmarks
    episodes = list(load_benchmark(args.benchmark, **kwargs).episodes)[:300]
    gold = [normalise_program(e.program_text) for e in episodes]
    summaries = [episode_summary(e, load_graph(e.graph), "oracle") for e in episodes]
    corpus = [*gold, *summaries, *(f"{e.task_title} {e.description}" for e in episodes)]
    for arch, texts, cap in (("blip", summaries, 40), ("bart", gold, 256)):
        spec = next(s for s in repos_for(args.size) if s.arch == arch)
        folder = args.out / arch
        tokenizer = train_family_tokenizer(spec.family, corpus, vocab_size=2000,
                                           prefix_bos=arch == "blip")  # what the save trains
        length = _mean_tokens(tokenizer, texts, cap)
        save_spec_checkpoint(spec, folder, texts=corpus, vocab_size=2000, tiny=False,
                             min_new_tokens=length)
        print(f"{folder}: {spec.repo} ({args.size}), min_new_tokens {length}")


if __name__ == "__main__":
    main()
