# Closed-loop evaluation on Meta-World: the trained policy drives the simulator
# through the actuator, in lock-step (the sim waits for each action).
#
#   sim-metaworld ─frames─▶ depth-annotator ─frames─▶ policy ─action─▶ actuator ─command─▶ sim-metaworld
#        └─proprio, episode ───────────────────────────▶ policy
#        └─frames, proprio, episode, object_poses ─▶ recorder, viewer   policy ─action, action_chunk─▶ recorder
#
# Run from the repository root, in the venv:  dora run dataflows/eval.yml
# To evaluate another task, change TASK (one line; any Meta-World v3 task name).
# Episodes are placed from the evaluation seed stream (SEED_STREAM: eval), last at
# most MAX_STEPS (200, DP3's protocol) and end at the first success. The sim
# appends each episode's outcome to out/eval/results.jsonl; the recorder and the
# viewer keep the first 2 episodes (out/eval/session.mcap, out/eval/session.rrd).
# `foresight eval` runs this graph once per task and writes eval.json.
exit_when_nodes_finish: true
nodes:
  - id: sim
    build: cargo build --release --workspace --bins
    path: ../nodes/sim-metaworld/node.py
    inputs:
      action: actuator/command
    outputs: [frames, proprio, object_poses, state, episode]
    env:
      TASK: pick-place-v3
      EPISODES: "2"
      SEED: "0"
      SEED_STREAM: eval
      MAX_STEPS: "200"
      STEPS_AFTER_SUCCESS: "0"
      RESULTS: ../out/eval/results.jsonl

  - id: depth-annotator
    path: ../target/release/depth-annotator
    args: --mode sensor
    inputs:
      frames: {source: sim/frames, queue_size: 64, queue_policy: backpressure}
    outputs: [frames]

  - id: policy
    path: ../target/release/policy
    args: --checkpoint ../recordings/policy-small --models ../models --cameras corner,gripperPOV --report ../out/eval/policy.json
    env:
      # The small model runs fastest on one thread (candle's per-op threading costs more than it gains).
      RAYON_NUM_THREADS: "1"
    inputs:
      frames: {source: depth-annotator/frames, queue_size: 64, queue_policy: backpressure}
      proprio: {source: sim/proprio, queue_size: 64, queue_policy: backpressure}
      episode: {source: sim/episode, queue_size: 64, queue_policy: backpressure}
    outputs: [action, action_chunk]

  - id: actuator
    path: ../target/release/actuator
    args: --mode sim --deadline-ms 2000
    inputs:
      action: policy/action
      tick: dora/timer/millis/100
    outputs: [command]

  - id: recorder
    path: ../target/release/recorder
    args: --out ../out/eval/session.mcap --episodes 2
    inputs:
      frames: {source: depth-annotator/frames, queue_size: 1024, queue_policy: backpressure}
      proprio: {source: sim/proprio, queue_size: 1024, queue_policy: backpressure}
      object_poses: {source: sim/object_poses, queue_size: 1024, queue_policy: backpressure}
      episode: {source: sim/episode, queue_size: 1024, queue_policy: backpressure}
      action: {source: policy/action, queue_size: 1024, queue_policy: backpressure}
      policy_chunk: {source: policy/action_chunk, queue_size: 1024, queue_policy: backpressure}

  - id: viewer
    path: ../target/release/viewer
    args: --out ../out/eval/session.rrd --episodes 2
    inputs:
      frames: {source: depth-annotator/frames, queue_size: 1024, queue_policy: backpressure}
      action: {source: policy/action, queue_size: 1024, queue_policy: backpressure}
      proprio: {source: sim/proprio, queue_size: 1024, queue_policy: backpressure}
      episode: {source: sim/episode, queue_size: 1024, queue_policy: backpressure}
