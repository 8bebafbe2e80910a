# The policy with its aux heads on, for looking at what it foresees: the bundled
# session replays through the depth annotator into the policy run with
# `--foresight`, and the viewer draws the recorded frames beside the predicted
# ones (per camera `<camera>_now`: the input with the predicted current depth and
# the predicted tracks; `<camera>_future`: the predicted RGB-D `future_shift`
# steps ahead). The recorder keeps the predictions as topics `foresight_frames`
# and `foresight_tracks`.
#
#   camera (replay) ─frames─▶ depth-annotator ─frames─▶ policy --foresight ─foresight_frames, foresight_tracks─▶ viewer, recorder
#        └── proprio, episode ─▶ policy                 └─frames─▶ viewer, recorder
#   recorder ─ack─▶ camera
#
# Run from the repository root: dora run dataflows/foresight.yml
# Writes out/foresight.mcap and out/foresight.rrd (open with `rerun out/foresight.rrd`).
nodes:
  - id: camera
    # One build line for the whole workspace: one cargo invocation, one feature set.
    build: cargo build --release --workspace --bins
    path: ../target/release/camera
    args: --source replay --session ../recordings/pick-place-v3.mcap --pace ack
    inputs:
      ack: {source: recorder/ack, queue_size: 64, queue_policy: backpressure}
    outputs: [frames, proprio, object_poses, episode, action, state]

  - id: depth-annotator
    path: ../target/release/depth-annotator
    args: --mode sensor --min-m 0.01 --max-m 10
    inputs:
      frames: {source: camera/frames, queue_size: 64, queue_policy: backpressure}
    outputs: [frames]

  - id: policy
    path: ../target/release/policy
    args: --checkpoint ../recordings/policy-small --models ../models --cameras corner,gripperPOV --foresight --report ../out/policy-foresight.json
    env:
      RAYON_NUM_THREADS: "1"
    inputs:
      frames: {source: depth-annotator/frames, queue_size: 64, queue_policy: backpressure}
      proprio: {source: camera/proprio, queue_size: 64, queue_policy: backpressure}
      episode: {source: camera/episode, queue_size: 64, queue_policy: backpressure}
      recorded_action: {source: camera/action, queue_size: 64, queue_policy: backpressure}
    outputs: [action, action_chunk, foresight_frames, foresight_tracks]

  - id: recorder
    path: ../target/release/recorder
    args: --out ../out/foresight.mcap --ack-input frames
    inputs:
      frames: {source: depth-annotator/frames, queue_size: 256, queue_policy: backpressure}
      proprio: {source: camera/proprio, queue_size: 256, queue_policy: backpressure}
      episode: {source: camera/episode, queue_size: 256, queue_policy: backpressure}
      policy_action: {source: policy/action, queue_size: 256, queue_policy: backpressure}
      foresight_frames: {source: policy/foresight_frames, queue_size: 256, queue_policy: backpressure}
      foresight_tracks: {source: policy/foresight_tracks, queue_size: 256, queue_policy: backpressure}
    outputs: [ack]

  - id: viewer
    path: ../target/release/viewer
    args: --out ../out/foresight.rrd
    inputs:
      frames: {source: depth-annotator/frames, queue_size: 256, queue_policy: backpressure}
      foresight_frames: {source: policy/foresight_frames, queue_size: 256, queue_policy: backpressure}
      foresight_tracks: {source: policy/foresight_tracks, queue_size: 256, queue_policy: backpressure}
      action: {source: policy/action, queue_size: 256, queue_policy: backpressure}
      episode: {source: camera/episode, queue_size: 256, queue_policy: backpressure}
