#!/usr/bin/env bash
# How the evaluation in dev-tasks.json was run: dev-tasks.sh (DEMOS=20 STEPS=3000) collected
# and trained; when training ended its serial eval was stopped and these two evals ran side by
# side on the two cores (tasks are independent and seeded, so the split changes no outcome),
# then one call over all eight tasks (each already complete, so only re-read) wrote eval.json.
cd "$(dirname "$0")/../.."
source .venv/bin/activate
RUN=out/dev-train-demos20-steps3000
EVAL=out/dev-eval-demos20-steps3000
while [ ! -f $RUN/checkpoints/step-3000/model.safetensors ]; do sleep 5; done
sleep 5
pkill -f "results/eval/dev-tasks.sh"; sleep 1; pkill -f "foresight eval"; sleep 3
pkill -f "dora run" ; sleep 2
F=./target/release/foresight
$F eval --checkpoint $RUN --tasks drawer-open-v3,door-open-v3,window-open-v3,faucet-open-v3 --episodes 20 --seed 0 --out $EVAL > out/evalA.log 2>&1 &
A=$!
$F eval --checkpoint $RUN --tasks shelf-place-v3,pick-place-v3,hammer-v3,basketball-v3 --episodes 20 --seed 0 --out $EVAL > out/evalB.log 2>&1 &
B=$!
wait $A $B
$F eval --checkpoint $RUN --tasks drawer-open-v3,door-open-v3,window-open-v3,faucet-open-v3,basketball-v3,hammer-v3,pick-place-v3,shelf-place-v3 --episodes 20 --seed 0 --out $EVAL > out/evalAll.log 2>&1
cp $EVAL/eval.json results/eval/dev-tasks.json
cp $EVAL/eval.png results/eval/dev-tasks.png
echo done > out/par_eval.done
