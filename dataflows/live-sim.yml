# Live: the default graph's depth annotator, tracker, recorder and viewer on the
# running simulator, driven by the scripted expert through the actuator. The policy
# node takes the expert's place when the model lands.
#
#   sim-metaworld ─state─▶ expert ─action─▶ actuator ─command─▶ sim-metaworld
#        └─frames─▶ depth-annotator ─frames─▶ tracker ─tracks─▶ recorder, viewer
#
# Run from the repository root, in the venv: dora run dataflows/live-sim.yml
# Writes out/live.mcap and out/live.rrd.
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
      SEED: "1"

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

  - id: depth-annotator
    path: ../target/release/depth-annotator
    args: --mode sensor
    inputs:
      frames: {source: sim/frames, queue_size: 64, queue_policy: backpressure}
    outputs: [frames]

  - id: tracker
    path: ../target/release/tracker
    args: --mode lk --camera corner
    inputs:
      frames: {source: depth-annotator/frames, queue_size: 64, queue_policy: backpressure}
    outputs: [tracks]

  - id: recorder
    path: ../target/release/recorder
    args: --out ../out/live.mcap
    inputs:
      frames: {source: depth-annotator/frames, queue_size: 1024, queue_policy: backpressure}
      tracks: {source: tracker/tracks, queue_size: 1024, queue_policy: backpressure}
      proprio: {source: sim/proprio, queue_size: 1024, queue_policy: backpressure}
      object_poses: {source: sim/object_poses, queue_size: 1024, queue_policy: backpressure}
      episode: {source: sim/episode, queue_size: 1024, queue_policy: backpressure}
      action: {source: actuator/command, queue_size: 1024, queue_policy: backpressure}
    outputs: [ack]

  - id: viewer
    path: ../target/release/viewer
    args: --out ../out/live.rrd
    inputs:
      frames: {source: depth-annotator/frames, queue_size: 256, queue_policy: backpressure}
      tracks: {source: tracker/tracks, queue_size: 256, queue_policy: backpressure}
      action: {source: actuator/command, queue_size: 256, queue_policy: backpressure}
      proprio: {source: sim/proprio, queue_size: 256, queue_policy: backpressure}
      episode: {source: sim/episode, queue_size: 256, queue_policy: backpressure}
