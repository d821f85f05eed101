#!/usr/bin/env bash
# Rebuild the bundled checkpoints under checkpoints/ from the embedded demo benchmark with the
# `vheval train` commands (docs/design/training.md). Deterministic: seeded, one thread, and
# SOURCE_DATE_EPOCH makes the cards omit wall-clock times, so a rebuild with the same torch /
# transformers / tokenizers versions on the same kind of CPU gives the same bytes
# (check: `git status checkpoints/` stays clean). About 6 minutes on one core (run it with
# `nice -n 10` on a shared machine).
#
# Trials: the APMs are trained three times (training seeds 0, 1, 2) so the tables' ± is the std
# across training runs. Seed 0 is the bundled default (checkpoints/apm-bart-il,
# checkpoints/apm-bart-reinforce); checkpoints/apm-bart-{il,reinforce}-trials/seed-N are the
# trials (seed-0 a symlink to the bundled one), named in grids as
# bart=checkpoints/apm-bart-il-trials/seed-*. Every setting below was chosen on the validation
# partition only (docs/design/training.md, "Selection on validation").
set -euo pipefail
cd "$(dirname "$0")/.."
VHEVAL="${VHEVAL:-.venv/bin/vheval}"
export SOURCE_DATE_EPOCH="${SOURCE_DATE_EPOCH:-0}" PYTHONHASHSEED=0
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 TOKENIZERS_PARALLELISM=false
OUT=checkpoints

# a stale folder would be resumed from its checkpoint-last/: start clean
rm -rf "$OUT/apm-bart-il" "$OUT/apm-bart-reinforce" "$OUT/sum-blip" \
  "$OUT/apm-bart-zeroshot" "$OUT/sum-blip-zeroshot" "$OUT/apm-bart-il-trials" \
  "$OUT/apm-bart-reinforce-trials"
mkdir -p "$OUT"

# APM imitation (400 steps, tiny BART from scratch, oracle summaries, program targets)
"$VHEVAL" train apm --arch bart --objective il --seed 0 --no-progress --out "$OUT/apm-bart-il"
# APM REINFORCE from the imitation checkpoint (exec reward, beam-mean baseline, k=4, 150 steps,
# plus the imitation loss with weight 1: the recipe scripts/select_reinforce.sh selects on the
# validation partition by its fixed rule, docs/design/training.md "Selection on validation")
"$VHEVAL" train apm --arch bart --objective reinforce --init "$OUT/apm-bart-il" \
  --reward exec --baseline beam-mean --samples 4 --il-weight 1 --seed 0 --no-progress --out "$OUT/apm-bart-reinforce"
# trials 1 and 2 of both APMs (REINFORCE trial N starts from imitation trial N)
mkdir -p "$OUT/apm-bart-il-trials" "$OUT/apm-bart-reinforce-trials"
ln -s ../apm-bart-il "$OUT/apm-bart-il-trials/seed-0"
ln -s ../apm-bart-reinforce "$OUT/apm-bart-reinforce-trials/seed-0"
"$VHEVAL" train apm --arch bart --objective il --seeds 1,2 --no-progress \
  --out "$OUT/apm-bart-il-trials"
"$VHEVAL" train apm --arch bart --objective reinforce --init "$OUT/apm-bart-il-trials" \
  --reward exec --baseline beam-mean --samples 4 --il-weight 1 --seeds 1,2 --no-progress \
  --out "$OUT/apm-bart-reinforce-trials"
# SUM captioner (tiny BLIP, observations rendered like `vheval run`: 384x288 + geometry)
"$VHEVAL" train sum --arch blip --seed 0 --no-progress --out "$OUT/sum-blip"
# zero-shot references: the untrained tiny models (same tokenizer, same seeded init as
# `--init tiny`), saved without training; cards say regime zero-shot, objective none
PY="${PY:-.venv/bin/python}"
"$PY" -m vheval.models.train.zeroshot apm --arch bart --seed 0 --out "$OUT/apm-bart-zeroshot"
"$PY" -m vheval.models.train.zeroshot sum --arch blip --seed 0 --out "$OUT/sum-blip-zeroshot"

# resume state is not needed for inference
rm -rf "$OUT"/*/checkpoint-last "$OUT"/*-trials/seed-*/checkpoint-last
du -sh "$OUT"

# --- latent pair (issue 14): the seed method's coupling, SUM trained through a frozen APM ---
# APM: tiny bert2bert by imitation on oracle summaries (the paper's BERT APM); SUM: the bundled
# captioning-CE BLIP fine-tuned through that frozen APM by the APM's cross-entropy on gold
# programs, reading the SUM's decoder hidden states through a learned linear projection
# (saved in the SUM folder). docs/design/training.md, "Latent coupling".
rm -rf "$OUT/apm-bert-il" "$OUT/sum-blip-latent-il"
"$VHEVAL" train apm --arch bert --objective il --seed 0 --no-progress --out "$OUT/apm-bert-il"
"$VHEVAL" train sum --arch blip --objective il --apm "bert=$OUT/apm-bert-il" --coupling latent \
  --projection linear --init "$OUT/sum-blip" --seed 0 --no-progress --out "$OUT/sum-blip-latent-il"
rm -rf "$OUT/apm-bert-il/checkpoint-last" "$OUT/sum-blip-latent-il/checkpoint-last"
du -sh "$OUT/apm-bert-il" "$OUT/sum-blip-latent-il"
