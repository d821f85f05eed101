"""How many documents a per-environment CIDEr-D needs before its IDF means something.

Measured on vh7's env1 (its 518 programs; the benchmark `vheval data build --benchmark vh7`
writes): for each N, 200 random sets of N episodes, hypothesis = another episode's program (a
wrong retrieval), tokens = vheval's program words. For each set, the CIDEr-D with the set's own
IDF (``cider_scope = env``) is compared with the mean of the same items' CIDEr-D under the whole
environment's IDF; printed: the median and 90th percentile of |env - whole| / whole.
The ``env`` scope's threshold (``vheval.pipeline.cider_scope.MIN_IDF_DOCUMENTS``) is where the
median falls below one half (docs/design/metrics.md).

    python scripts/cider_idf_documents.py [N ...]
"""

from __future__ import annotations

import json
import random
import statistics
import sys

from pycocoevalcap.cider.cider import Cider

from vheval.paths import benchmarks_dir
from vheval.program import program_to_words


def main(sizes: list[int]) -> None:
    doc = json.loads((benchmarks_dir() / "vh7" / "benchmark.json").read_text(encoding="utf-8"))
    words = {e["id"]: program_to_words(e["program_text"]) for e in doc["episodes"]
             if e["env_id"] == "env1"}
    ids = sorted(words)
    gts = {i: [words[i]] for i in ids}
    res = {i: [words[ids[(k + 7) % len(ids)]]] for k, i in enumerate(ids)}
    _, items = Cider().compute_score(gts, res)
    whole = dict(zip(gts, items, strict=True))
    for n in sizes:
        rng = random.Random(n)
        devs = []
        for _ in range(200):
            sub = rng.sample(ids, n)
            own, _ = Cider().compute_score({i: gts[i] for i in sub}, {i: res[i] for i in sub})
            ref = statistics.mean(whole[i] for i in sub)
            devs.append(abs(own - ref) / max(ref, 1e-9))
        print(f"N={n:3d}  median {statistics.median(devs):.2f}  p90 {sorted(devs)[179]:.2f}")


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [1, 2, 3, 4, 5, 6, 8, 9, 10, 11, 12, 16, 32, 64])
