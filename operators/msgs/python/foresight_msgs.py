"""The Python side of `foresight-msgs`: the same Arrow layouts and metadata keys.

The one place where Python nodes (sim-metaworld, expert) encode messages; they add
this folder to `sys.path`. Keep in step with operators/msgs (SCHEMA_VERSION, key
names, layouts): `tests/python_messages.rs` decodes every message this module
encodes with the Rust decoders, which reject anything else naming the field.
"""

import numpy as np
import pyarrow as pa

SCHEMA_VERSION = 1


def header(stamp_ns, episode, step):
    return {
        "schema_version": SCHEMA_VERSION,
        "stamp_ns": int(stamp_ns),
        "episode": int(episode),
        "step": int(step),
    }


def _one_row_list(values):
    return pa.ListArray.from_arrays(pa.array([0, len(values)], pa.int32()), values)


def camera_frame(hdr, camera, rgb, depth_m, intrinsics, world_from_camera):
    """rgb: HxWx3 uint8; depth_m: HxW float32 or None; intrinsics: (fx, fy, cx, cy)."""
    height, width = rgb.shape[:2]
    rgb_list = _one_row_list(pa.array(rgb.reshape(-1), pa.uint8()))
    if depth_m is None:
        depth_list = pa.array([None], pa.list_(pa.field("item", pa.float32(), False)))
    else:
        depth_list = _one_row_list(pa.array(depth_m.reshape(-1), pa.float32()))
    array = pa.StructArray.from_arrays([rgb_list, depth_list], names=["rgb", "depth_m"])
    fx, fy, cx, cy = (float(v) for v in intrinsics)
    meta = dict(hdr)
    meta.update(
        camera=camera,
        width=int(width),
        height=int(height),
        encoding="rgb8",
        depth_encoding="32FC1",
        fx_px=fx,
        fy_px=fy,
        cx_px=cx,
        cy_px=cy,
        world_from_camera=[float(v) for v in np.asarray(world_from_camera).reshape(-1)],
    )
    return array, meta


def proprio(hdr, ee_pose, gripper):
    values = np.append(np.asarray(ee_pose, np.float32), np.float32(gripper))
    meta = dict(hdr)
    meta["arm_dims"] = len(ee_pose)
    return pa.array(values, pa.float32()), meta


def object_poses(hdr, names, poses):
    meta = dict(hdr)
    meta["names"] = list(names)
    return pa.array(np.asarray(poses, np.float32).reshape(-1), pa.float32()), meta


def action_chunk(hdr, actions, arm_dims):
    actions = np.asarray(actions, np.float32).reshape(-1, arm_dims + 1)
    meta = dict(hdr)
    meta.update(arm_dims=int(arm_dims), steps=int(actions.shape[0]))
    return pa.array(actions.reshape(-1), pa.float32()), meta


def decode_action_chunk(value, metadata):
    """Returns (actions steps x width, metadata); raises ValueError naming the bad field."""
    steps = int(metadata.get("steps", -1))
    arm_dims = int(metadata.get("arm_dims", -1))
    if steps < 1 or arm_dims < 0:
        raise ValueError(f"ActionChunk: bad `steps`/`arm_dims` metadata: {steps}, {arm_dims}")
    values = value.to_numpy(zero_copy_only=False).astype(np.float32)
    if values.size != steps * (arm_dims + 1):
        raise ValueError(
            f"ActionChunk: payload has {values.size} values, expected {steps * (arm_dims + 1)}"
        )
    if not np.all(np.isfinite(values)):
        raise ValueError("ActionChunk: payload holds NaN or infinite values")
    return values.reshape(steps, arm_dims + 1), metadata


def episode_event(hdr, kind, task, instruction, success, seed=None, object_init_m=None, goal_m=None):
    """An EpisodeEvent; `seed` with the initial object and goal positions when simulated."""
    array = pa.StructArray.from_arrays(
        [
            pa.array([kind], pa.utf8()),
            pa.array([task], pa.utf8()),
            pa.array([instruction], pa.utf8()),
            pa.array([success], pa.bool_()),
        ],
        fields=[
            pa.field("kind", pa.utf8(), False),
            pa.field("task", pa.utf8(), False),
            pa.field("instruction", pa.utf8(), False),
            pa.field("success", pa.bool_(), True),
        ],
    )
    meta = dict(hdr)
    if seed is not None:
        meta.update(
            seed=int(seed),
            object_init_m=[float(v) for v in object_init_m],
            goal_m=[float(v) for v in goal_m],
        )
    return array, meta
