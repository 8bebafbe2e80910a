# Live, closed loop: the trained policy drives the simulator through the actuator.
#
#   sim-metaworld ─frames─▶ depth-annotator ─frames─▶ policy ─action─▶ actuator ─command─▶ sim-metaworld
#        └─proprio, episode ───────────────────────────▶ policy
#        └─frames, proprio, episode, object_poses ─▶ recorder    policy ─action, action_chunk─▶ recorder
#
# Run from the repository root, in the venv: dora run dataflows/live-policy.yml
# Writes out/live-policy.mcap; `foresight inspect out/live-policy.mcap` prints each
# episode's outcome. The sim waits for each action (lock-step), so the loop runs at
# the policy's pace; the actuator holds when no action comes within its deadline.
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
      EPISODES: "1"
      SEED: "5"
      MAX_STEPS: "150"

  - id: depth-annotator
    path: ../target/release/depth-annotator
    args: --mode sensor
    inputs:
      frames: {source: sim/frames, queue_size: 64, queue_policy: backpressure}
    outputs: [frames]

  - id: policy
    path: ../target/release/policy
    args: --checkpoint ../recordings/policy-small --models ../models --cameras corner,gripperPOV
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
    args: --out ../out/live-policy.mcap
    inputs:
      frames: {source: depth-annotator/frames, queue_size: 1024, queue_policy: backpressure}
      proprio: {source: sim/proprio, queue_size: 1024, queue_policy: backpressure}
      object_poses: {source: sim/object_poses, queue_size: 1024, queue_policy: backpressure}
      episode: {source: sim/episode, queue_size: 1024, queue_policy: backpressure}
      action: {source: policy/action, queue_size: 1024, queue_policy: backpressure}
      policy_chunk: {source: policy/action_chunk, queue_size: 1024, queue_policy: backpressure}
