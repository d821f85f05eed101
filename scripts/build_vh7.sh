#!/usr/bin/env bash
# Build the vh7 benchmark from ../shared/virtualhome and train every checkpoint that
# reports/vh7_grid.toml names, on vh7's TRAIN partition (validation for the cards; test untouched):
# SUM blip (one run) and APMs bart, t5, bert, roberta by imitation then REINFORCE, three training
# seeds each (DIR/seed-N: the trials), the untrained references (every APM architecture and the
# SUM: the zero-shot vs trained 2x2), and the SUM trained by REINFORCE through a frozen BERT APM
# (sum-blip-reinforce/seed-N: from sum-blip, through apm-bert-il/seed-N, text coupling, exec
# reward; the paper's REINFORCE-SUM table). The paper's MLP / MLP-1 / LSTM policies are not built
# (they do not fit the hour's budget; docs/design/report.md, "vh7").
# REINFORCE recipe: exec reward, beam-mean baseline, k = 4, --il-weight 2: what the pre-declared
# selection rule names on vh7's own validation partition (scripts/select_reinforce_vh7.sh,
# docs/design/training.md: success 5.7 / 5.7 / 25.5 % for --il-weight 0 / 1 / 2; the demo's
# validation had picked 1, on 8 episodes).
# Steps: every configuration alike, IL_STEPS / RL_STEPS (defaults below; the numbers used for the
# committed reports/vh7 are in docs/design/report.md, "vh7").
# JOBS=2 (default) trains two chains at once (SUM + t5 + roberta, bart + bert), one torch thread
# each; the SUM's REINFORCE trials follow bert in the second chain. JOBS=4: four chains
# (SUM + t5, bart, roberta, bert + the SUM's REINFORCE), for a machine other jobs keep busy.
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
SUM_RL_STEPS="${SUM_RL_STEPS:-100}"  # the measured default of `train sum --objective reinforce`
JOBS="${JOBS:-2}"
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 TOKENIZERS_PARALLELISM=false PYTHONHASHSEED=0
COMMON=(--benchmark vh7 --data "$DATA" --no-progress)
stamp() { echo "[$(date -u +%H:%M:%S)] $*"; }
# an untrained reference already saved (a rerun after an interruption; `train` resumes by itself)
built() { [ -f "$1/training_card.json" ] && echo "  $1 already built"; }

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
  built "$OUT/apm-$arch-untrained" || "$PY" -m vheval.models.train.zeroshot apm --arch "$arch" --seed 0 --benchmark vh7 \
    --data "$DATA" --out "$OUT/apm-$arch-untrained"
  stamp "apm $arch done"
}

sum_chain() {
  stamp "sum blip ($SUM_STEPS steps)"
  "$VHEVAL" train sum --arch blip --seed 0 --steps "$SUM_STEPS" --out "$OUT/sum-blip" \
    "${COMMON[@]}"
  stamp "sum blip untrained"
  built "$OUT/sum-blip-untrained" || "$PY" -m vheval.models.train.zeroshot sum --arch blip --seed 0 --benchmark vh7 \
    --data "$DATA" --out "$OUT/sum-blip-untrained"
  stamp "sum blip done"
}

sum_reinforce_chain() {  # needs sum-blip and apm-bert-il: trial N goes through BERT trial N
  local s
  if [ ! -f "$OUT/sum-blip/training_card.json" ]; then
    echo "build_vh7.sh: $OUT/sum-blip is not trained yet (the SUM's REINFORCE starts from it)" >&2
    return 2
  fi
  for s in ${SEEDS//,/ }; do
    stamp "sum blip reinforce through bert seed-$s ($SUM_RL_STEPS steps)"
    "$VHEVAL" train sum --arch blip --objective reinforce --init "$OUT/sum-blip" \
      --apm "bert=$OUT/apm-bert-il/seed-$s" --coupling text --reward exec --baseline beam-mean \
      --samples 4 --steps "$SUM_RL_STEPS" --seed "$s" --out "$OUT/sum-blip-reinforce/seed-$s" \
      "${COMMON[@]}"
  done
  stamp "sum blip reinforce done"
}

if [ "$JOBS" -ge 4 ]; then  # a busy shared machine: four chains take a larger share of it
  pids=()
  (sum_chain && apm_chain t5) & pids+=($!)
  apm_chain bart & pids+=($!)
  apm_chain roberta & pids+=($!)
  (apm_chain bert && sum_reinforce_chain) & pids+=($!)  # sum-blip is done within minutes
  for pid in "${pids[@]}"; do wait "$pid"; done
elif [ "$JOBS" -ge 2 ]; then  # two chains of about equal length (the SUM's REINFORCE needs bert)
  (sum_chain && apm_chain t5 && apm_chain roberta) & second=$!
  apm_chain bart && apm_chain bert && sum_reinforce_chain  # sum-blip is done within minutes
  wait "$second"
else
  sum_chain
  apm_chain bart
  apm_chain t5
  apm_chain bert
  apm_chain roberta
  sum_reinforce_chain
fi
stamp "all checkpoints built"
