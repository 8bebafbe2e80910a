#!/usr/bin/env bash
# The dev-task experiment (issue 7): collect expert demos of the eight dev tasks,
# train one multi-task `small` 3D-foresight policy on all of them, and evaluate it
# in closed loop on 20 episodes per task from the evaluation seed stream.
# Resumable: run it again and each finished piece is skipped (collect and eval
# skip finished tasks; train resumes from its last checkpoint).
# Run from the repository root after scripts/setup.sh:  bash results/eval/dev-tasks.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
F=./target/release/foresight
TASKS=drawer-open-v3,door-open-v3,window-open-v3,faucet-open-v3,basketball-v3,hammer-v3,pick-place-v3,shelf-place-v3
DEMOS=${DEMOS:-20}
STEPS=${STEPS:-3000}
SHIFT_PX=${SHIFT_PX:-0}
DATA=data/dev-demos${DEMOS}
RUN=out/dev-train-demos${DEMOS}-steps${STEPS}
EVAL=out/dev-eval-demos${DEMOS}-steps${STEPS}
export RAYON_NUM_THREADS=${RAYON_NUM_THREADS:-2}

$F collect --tasks "$TASKS" --episodes "$DEMOS" --seed 0 --out "$DATA"
RESUME=""
if [ -f "$RUN/train_state.json" ]; then RESUME=--resume; fi
if ! grep -q "\"step\": $STEPS," "$RUN/train_state.json" 2>/dev/null; then
    $F train --config small --data "$DATA"/*.mcap --out "$RUN" --steps "$STEPS" \
        --shift-px "$SHIFT_PX" --save-every 500 --eval-every 0 --seed 0 $RESUME
fi
$F eval --checkpoint "$RUN" --tasks "$TASKS" --episodes 20 --seed 0 --out "$EVAL"
cp "$EVAL/eval.json" results/eval/dev-tasks.json
