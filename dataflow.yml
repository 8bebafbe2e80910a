# The default graph: the bundled session replays through depth annotation,
# tracking and the trained policy into a new, annotated session.
#
#   camera (replay) ─frames─▶ depth-annotator ─frames─▶ tracker ─tracks─▶ recorder, viewer
#                                             └─frames─▶ policy ─action, action_chunk─▶ recorder
#        └── proprio, object_poses, episode, action ────────────────────────────────▶ recorder
#        └── proprio, episode, action (as recorded_action) ─▶ policy
#   recorder ─ack─▶ camera   (flow control: the replay never outruns the recorder)
#
# Run from the repository root:  dora run dataflow.yml
# Writes out/annotated.mcap (with the policy's actions as `policy_action` and
# `policy_chunk`), out/session.rrd and out/policy.json (the offline action error,
# also printed by the policy at the end). Settings are each node's flags
# (`target/release/<node> --help`).
nodes:
  - id: camera
    # One build line for the whole workspace: one cargo invocation, one feature set.
    build: cargo build --release --workspace --bins
    path: target/release/camera
    args: --source replay --session recordings/pick-place-v3.mcap --pace ack
    inputs:
      ack: {source: recorder/ack, queue_size: 64, queue_policy: backpressure}
    outputs: [frames, proprio, object_poses, episode, action, state]

  - id: depth-annotator
    path: target/release/depth-annotator
    args: --mode sensor --min-m 0.01 --max-m 10
    inputs:
      frames: {source: camera/frames, queue_size: 64, queue_policy: backpressure}
    outputs: [frames]

  - id: tracker
    path: target/release/tracker
    args: --mode lk --camera corner --steps 6 --grid-step-px 8
    inputs:
      frames: {source: depth-annotator/frames, queue_size: 64, queue_policy: backpressure}
    outputs: [tracks]

  - id: policy
    path: target/release/policy
    args: --checkpoint recordings/policy-small --models models --cameras corner,gripperPOV --report out/policy.json
    env:
      # The small model runs fastest on one thread (candle's per-op threading costs more than it gains).
      RAYON_NUM_THREADS: "1"
    inputs:
      frames: {source: depth-annotator/frames, queue_size: 64, queue_policy: backpressure}
      proprio: {source: camera/proprio, queue_size: 64, queue_policy: backpressure}
      episode: {source: camera/episode, queue_size: 64, queue_policy: backpressure}
      recorded_action: {source: camera/action, queue_size: 64, queue_policy: backpressure}
    outputs: [action, action_chunk]

  - id: recorder
    path: target/release/recorder
    args: --out out/annotated.mcap --ack-input frames
    inputs:
      frames: {source: depth-annotator/frames, queue_size: 256, queue_policy: backpressure}
      tracks: {source: tracker/tracks, queue_size: 256, queue_policy: backpressure}
      proprio: {source: camera/proprio, queue_size: 256, queue_policy: backpressure}
      object_poses: {source: camera/object_poses, queue_size: 256, queue_policy: backpressure}
      episode: {source: camera/episode, queue_size: 256, queue_policy: backpressure}
      action: {source: camera/action, queue_size: 256, queue_policy: backpressure}
      state: {source: camera/state, queue_size: 256, queue_policy: backpressure}
      policy_action: {source: policy/action, queue_size: 256, queue_policy: backpressure}
      policy_chunk: {source: policy/action_chunk, queue_size: 256, queue_policy: backpressure}
    outputs: [ack]

  - id: viewer
    path: target/release/viewer
    args: --out out/session.rrd
    inputs:
      frames: {source: depth-annotator/frames, queue_size: 256, queue_policy: backpressure}
      tracks: {source: tracker/tracks, queue_size: 256, queue_policy: backpressure}
      action: {source: camera/action, queue_size: 256, queue_policy: backpressure}
      proprio: {source: camera/proprio, queue_size: 256, queue_policy: backpressure}
      episode: {source: camera/episode, queue_size: 256, queue_policy: backpressure}
