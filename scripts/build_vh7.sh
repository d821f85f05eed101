#!/usr/bin/env bash
# Build the vh7 benchmark from ../shared/virtualhome and train every checkpoint that
# reports/vh7_grid.toml names, on vh7's TRAIN partition (validation for the cards; test untouched):
# SUM blip (one run) and APMs bart, t5 by imitation then REINFORCE (the demo's recipe, chosen on
# the demo's validation partition), three training seeds each (DIR/seed-N: the trials), and the
# untrained references.
# Then `vheval tables --grid reports/vh7_grid.toml --out reports/vh7`. Run with nice on a
# shared machine; see docs/design/report.md ("vh7") for measured times.
set -euo pipefail
cd "$(dirname "$0")/.."
VHEVAL="${VHEVAL:-.venv/bin/vheval}"
PY="${PY:-.venv/bin/python}"
DATA="${DATA:-../shared/virtualhome}"
OUT="${OUT:-ckpt-vh7}"
SEEDS="${SEEDS:-0,1,2}"
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 TOKENIZERS_PARALLELISM=false PYTHONHASHSEED=0
COMMON=(--benchmark vh7 --data "$DATA" --no-progress)
"$VHEVAL" data build --benchmark vh7 --data "$DATA" --seed 0
"$VHEVAL" train sum --arch blip --seed 0 --out "$OUT/sum-blip" "${COMMON[@]}"
for arch in bart t5; do
  "$VHEVAL" train apm --arch "$arch" --objective il --seeds "$SEEDS" \
    --out "$OUT/apm-$arch-il" "${COMMON[@]}"
  "$VHEVAL" train apm --arch "$arch" --objective reinforce --init "$OUT/apm-$arch-il" \
    --reward exec --baseline beam-mean --samples 4 --il-weight 2 --seeds "$SEEDS" \
    --out "$OUT/apm-$arch-reinforce" "${COMMON[@]}"
  "$PY" -m vheval.models.train.zeroshot apm --arch "$arch" --seed 0 --benchmark vh7 \
    --data "$DATA" --out "$OUT/apm-$arch-untrained"
done
