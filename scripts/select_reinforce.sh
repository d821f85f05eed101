#!/usr/bin/env bash
# Choose the REINFORCE recipe on the VALIDATION partition only (docs/design/training.md,
# "Selection on validation"). Trains each candidate from the bundled imitation checkpoint
# (training seed 0) and prints `python -m vheval.models.train.measure`, whose val / novel rows
# are the validation partition (held-out in-distribution / novel tasks); the test partition
# that the tables report is never read here. Rule, fixed before looking: the highest validation
# success (val + novel), then executability, then distinct programs; ties keep the earlier
# candidate in the list below. 8-16 minutes per candidate on a 2-core machine shared with other
# sessions (load 9-13), 2.5-4 min at load 6-11; w1 is the selected, bundled recipe, so $OUT/w1
# may be a link to checkpoints/apm-bart-reinforce (its training run is the same, bit for bit).
set -euo pipefail
cd "$(dirname "$0")/.."
VHEVAL="${VHEVAL:-.venv/bin/vheval}"
PY="${PY:-.venv/bin/python}"
OUT="${OUT:-/tmp/vheval-select-reinforce}"
export SOURCE_DATE_EPOCH="${SOURCE_DATE_EPOCH:-0}" PYTHONHASHSEED=0
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 TOKENIZERS_PARALLELISM=false
mkdir -p "$OUT"
declare -A CANDIDATES=(
  [w0]="--reward exec --il-weight 0"
  [w1]="--reward exec --il-weight 1"
  [w2]="--reward exec --il-weight 2"
)
ARGS=()
for name in w0 w1 w2; do
  if [ ! -f "$OUT/$name/training_card.json" ]; then
    # shellcheck disable=SC2086
    "$VHEVAL" train apm --arch bart --objective reinforce --init checkpoints/apm-bart-il \
      --baseline beam-mean --samples 4 ${CANDIDATES[$name]} --seed 0 --no-progress \
      --out "$OUT/$name" > "$OUT/$name.log"
  fi
  ARGS+=("$name=$OUT/$name")
done
"$PY" -m vheval.models.train.measure il=checkpoints/apm-bart-il "${ARGS[@]}"
