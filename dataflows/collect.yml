# Collect expert demonstrations from Meta-World into one MCAP session.
#
#   sim-metaworld ─state─▶ expert ─action─▶ actuator ─command─▶ sim-metaworld
#        └── frames, proprio, object_poses, episode ──────────▶ recorder
#
# Run from the repository root, inside the venv (source .venv/bin/activate):
#   dora run dataflows/collect.yml
# Settings: TASK, EPISODES, SEED, WIDTH, HEIGHT of the sim (and TASK of the expert);
# the recorder's --out. The bundled session was made with exactly this file.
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
      EPISODES: "3"
      SEED: "0"
      WIDTH: "128"
      HEIGHT: "128"
      STEPS_AFTER_SUCCESS: "5"

  - id: expert
    path: ../nodes/expert/node.py
    inputs:
      state: sim/state
    outputs: [action]
    env:
      TASK: pick-place-v3

  - id: actuator
    path: ../target/release/actuator
    args: --mode sim --deadline-ms 2000
    inputs:
      action: expert/action
      tick: dora/timer/millis/100
    outputs: [command]

  - id: recorder
    path: ../target/release/recorder
    args: --out ../recordings/pick-place-v3.mcap --ack-input frames
    inputs:
      frames: {source: sim/frames, queue_size: 1024, queue_policy: backpressure}
      proprio: {source: sim/proprio, queue_size: 1024, queue_policy: backpressure}
      object_poses: {source: sim/object_poses, queue_size: 1024, queue_policy: backpressure}
      episode: {source: sim/episode, queue_size: 1024, queue_policy: backpressure}
      state: {source: sim/state, queue_size: 1024, queue_policy: backpressure}
      action: {source: actuator/command, queue_size: 1024, queue_policy: backpressure}
    outputs: [ack]
