#!/usr/bin/env bash
# The whole recipe from an empty dataset to weights the detector loads, timed step by step:
# clutter, sparse and flat training scenes, held-out scenes, training from scratch, then the
# offline check through the detector. The defaults took 107 min on 2 CPU cores (README,
# "Training your own weights"); every step resumes where it stopped when run again.
#
#   scripts/make_weights.sh                     # -> data/recipe, data/runs/recipe
#   DATA=data/d2 RUN=data/runs/r2 scripts/make_weights.sh
#   python scripts/ship_weights.py --run data/runs/recipe --data data/recipe --note "..."
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck disable=SC1091
source scripts/env.sh

DATA="${DATA:-data/recipe}"
RUN="${RUN:-data/runs/recipe}"
WORKERS="${WORKERS:-2}"
CLUTTER="${CLUTTER:-80}"        # scenes of 1-8 objects, seeds 0..
SPARSE="${SPARSE:-40}"          # scenes of 1-2 objects (meshes x3), seeds 10000..
FLAT="${FLAT:-40}"              # scenes of 1-3 objects with plates and lying cylinders, seeds 20000..
VAL="${VAL:-6}"                 # held-out scenes, seeds 100000..
EPOCHS="${EPOCHS:-6}"           # epochs (the default 160 scenes: 1280 views, 640 batches of 2) ...
DECAY="${DECAY:-4}"             # ... at lr 1e-3 before this epoch, 1e-4 from it
ITERS="${ITERS:-2800}"          # stop after this many iterations
TRAIN_ARGS="${TRAIN_ARGS:-}"    # more train.py flags, e.g. "--angle-target soft --score-every-angle"
mkdir -p "$RUN"
TIMES="$RUN/recipe_times.txt"
start_all=$(date +%s)

step() {   # step NAME COMMAND...: run, then record its wall time
  local name=$1; shift
  local t0; t0=$(date +%s)
  echo "== $name: $*"
  "$@"
  echo "$name $(( $(date +%s) - t0 )) s" | tee -a "$TIMES"
}

step clutter python scripts/make_dataset.py --out "$DATA" --scenes "$CLUTTER" --workers "$WORKERS"
step sparse python scripts/make_dataset.py --out "$DATA" --scenes "$SPARSE" --start-seed 10000 \
  --min-objects 1 --max-objects 2 --family-weight mesh=3 --workers "$WORKERS"
if [ "$FLAT" -gt 0 ]; then
  step flat python scripts/make_dataset.py --out "$DATA" --scenes "$FLAT" --start-seed 20000 \
    --min-objects 1 --max-objects 3 --family-list families --family-list flat_families \
    --family-weight plate=2 --family-weight lying_cylinder=2 --workers "$WORKERS"
fi
step val python scripts/make_dataset.py --out "$DATA" --scenes "$VAL" --split val --workers "$WORKERS"
# shellcheck disable=SC2086  # TRAIN_ARGS is split into flags on purpose
step train python scripts/train.py --data "$DATA" --out "$RUN" --epochs "$EPOCHS" --lr-decay-epochs "$DECAY" \
  --max-iters "$ITERS" $TRAIN_ARGS --threads 2 --workers 1 --save-every 25 --val-views 8 --resume   # a fresh run has no checkpoint yet: starts from scratch
echo "total $(( $(date +%s) - start_all )) s" | tee -a "$TIMES"
step check python scripts/eval_model.py --checkpoint "$RUN/graspnet_panda.tar" --data "$DATA" \
  --detector --threads 2 --json "$RUN/eval_val.json"
echo "weights: $RUN/graspnet_panda.tar; times: $TIMES"
