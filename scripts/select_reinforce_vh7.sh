#!/usr/bin/env bash
# Choose vh7's REINFORCE recipe on vh7's VALIDATION partition only (docs/design/training.md,
# "Selection on validation"; the test partition the tables report is never read here).
# Candidates: --il-weight 0 / 1 / 2 (exec reward, beam-mean baseline, k = 4, 150 steps), each
# trained from the t5 imitation trial ckpt-vh7/apm-t5-il/seed-0 (training seed 0; t5 because
# tiny BART's imitation trials collapse to one program on vh7, so nothing could be told apart
# from them). Scores: each card's final validation (grammar-constrained greedy decoding, as the
# tables decode) on the 130 in-distribution validation episodes. Rule, the same as the demo's
# and fixed before looking: the highest validation success, then executability, then distinct
# programs; ties keep the earlier candidate. Needs ckpt-vh7/apm-t5-il (scripts/build_vh7.sh
# with the step that trains it). About 1-3 min per candidate on an idle 2-core machine.
set -euo pipefail
cd "$(dirname "$0")/.."
VHEVAL="${VHEVAL:-.venv/bin/vheval}"
PY="${PY:-.venv/bin/python}"
DATA="${DATA:-../shared/virtualhome}"
OUT="${OUT:-/tmp/vheval-select-reinforce-vh7}"
INIT="${INIT:-ckpt-vh7/apm-t5-il/seed-0}"
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 TOKENIZERS_PARALLELISM=false PYTHONHASHSEED=0
mkdir -p "$OUT"
for w in 0 1 2; do
  if [ ! -f "$OUT/w$w/training_card.json" ]; then
    "$VHEVAL" train apm --arch t5 --objective reinforce --init "$INIT" --reward exec \
      --baseline beam-mean --samples 4 --il-weight "$w" --steps 150 --seed 0 \
      --benchmark vh7 --data "$DATA" --no-progress --out "$OUT/w$w" > "$OUT/w$w.log"
  fi
done
"$PY" - "$OUT" <<'PY'
import json, sys
from pathlib import Path
out = Path(sys.argv[1])
rows = []
for i, w in enumerate(("w0", "w1", "w2")):
    v = json.loads((out / w / "training_card.json").read_text())["final_validation"]
    rows.append((w, v))
    print(f"{w}: n={int(v['n'])} success={100 * v['success']:.1f} "
          f"executable={100 * v['executable']:.1f} exec_rate={100 * v['exec_rate']:.1f} "
          f"gcr={100 * v['gcr']:.1f} distinct={int(v['distinct_outputs'])}/{int(v['distinct_gold'])}")
best = max(enumerate(rows), key=lambda t: (t[1][1]["success"], t[1][1]["executable"],
                                          t[1][1]["distinct_outputs"], -t[0]))[1][0]
print(f"selected: {best}")
PY
