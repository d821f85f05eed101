#!/usr/bin/env bash
# Build the vh7 benchmark from ../shared/virtualhome and train every checkpoint that
# reports/vh7_grid.toml names, on vh7's TRAIN partition (validation for the cards; test untouched):
# SUM blip (one run) and APMs bart, t5, bert by imitation then REINFORCE, three training seeds each
# (DIR/seed-N: the trials), and the untrained references.
# REINFORCE recipe: exec reward, beam-mean baseline, k = 4, --il-weight 2: what the pre-declared
# selection rule names on vh7's own validation partition (scripts/select_reinforce_vh7.sh,
# docs/design/training.md: success 5.7 / 5.7 / 25.5 % for --il-weight 0 / 1 / 2; the demo's
# validation had picked 1, on 8 episodes).
# Steps: every configuration alike, IL_STEPS / RL_STEPS (defaults below; the numbers used for the
# committed reports/vh7 are in docs/design/report.md, "vh7").
# JOBS=2 (default) trains two chains at once (SUM + t5, bart + bert), one torch thread each.
# Then `vheval tables --grid reports/vh7_grid.toml --out reports/vh7`. Run with nice on a
# shared machine; see docs/design/report.md ("vh7") for measured times.
set -euo pipefail
cd "$(dirname "$0")/.."
VHEVAL="${VHEVAL:-.venv/bin/vheval}"
PY="${PY:-.venv/bin/python}"
DATA="${DATA:-../shared/virtualhome}"
OUT="${OUT:-ckpt-vh7}"
SEEDS="${SEEDS:-0,1,2}"
IL_STEPS="${IL_STEPS:-400}"
RL_STEPS="${RL_STEPS:-150}"
SUM_STEPS="${SUM_STEPS:-400}"
JOBS="${JOBS:-2}"
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 TOKENIZERS_PARALLELISM=false PYTHONHASHSEED=0
COMMON=(--benchmark vh7 --data "$DATA" --no-progress)
stamp() { echo "[$(date -u +%H:%M:%S)] $*"; }

"$VHEVAL" data build --benchmark vh7 --data "$DATA" --seed 0

apm_chain() {  # one architecture: imitation trials, REINFORCE trials from them, untrained
  local arch="$1"
  stamp "apm $arch il ($IL_STEPS steps)"
  "$VHEVAL" train apm --arch "$arch" --objective il --steps "$IL_STEPS" --seeds "$SEEDS" \
    --out "$OUT/apm-$arch-il" "${COMMON[@]}"
  stamp "apm $arch reinforce ($RL_STEPS steps)"
  "$VHEVAL" train apm --arch "$arch" --objective reinforce --init "$OUT/apm-$arch-il" \
    --reward exec --baseline beam-mean --samples 4 --il-weight 2 --steps "$RL_STEPS" \
    --seeds "$SEEDS" --out "$OUT/apm-$arch-reinforce" "${COMMON[@]}"
  stamp "apm $arch untrained"
  "$PY" -m vheval.models.train.zeroshot apm --arch "$arch" --seed 0 --benchmark vh7 \
    --data "$DATA" --out "$OUT/apm-$arch-untrained"
  stamp "apm $arch done"
}

sum_chain() {
  stamp "sum blip ($SUM_STEPS steps)"
  "$VHEVAL" train sum --arch blip --seed 0 --steps "$SUM_STEPS" --out "$OUT/sum-blip" \
    "${COMMON[@]}"
  stamp "sum blip done"
}

if [ "$JOBS" -ge 2 ]; then
  (sum_chain && apm_chain t5) & second=$!
  apm_chain bart && apm_chain bert
  wait "$second"
else
  sum_chain
  apm_chain bart
  apm_chain t5
  apm_chain bert
fi
stamp "all checkpoints built"
