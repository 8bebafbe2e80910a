"""Writes one sample of every message that Python nodes send, for the Rust decoders.

Usage: python write_samples.py OUT_DIR
Each message goes to OUT_DIR/<Name>.fsa in the recorder's lossless layout (b"FSA1",
metadata length, metadata JSON with typed values as dora carries them, then an
Arrow IPC stream of one batch with one column `payload`), so that
`tests/python_messages.rs` decodes exactly what `foresight_msgs` encodes.
"""

import json
import os
import struct
import sys

import numpy as np
import pyarrow as pa

import foresight_msgs as msg


def typed(value):
    """A metadata value as dora's Parameter (and so our Meta) types it."""
    if isinstance(value, bool):
        return {"Bool": value}
    if isinstance(value, int):
        return {"Int": value}
    if isinstance(value, float):
        return {"Float": value}
    if isinstance(value, str):
        return {"Str": value}
    if isinstance(value, list) and all(isinstance(v, str) for v in value):
        return {"ListStr": value}
    if isinstance(value, list) and all(isinstance(v, int) and not isinstance(v, bool) for v in value):
        return {"ListInt": value}
    if isinstance(value, list):
        return {"ListFloat": [float(v) for v in value]}
    raise TypeError(f"metadata value {value!r} has no dora type")


def write(out_dir, name, array, meta):
    meta_json = json.dumps({k: typed(v) for k, v in sorted(meta.items())}).encode()
    sink = pa.BufferOutputStream()
    batch = pa.record_batch([array], names=["payload"])
    with pa.ipc.new_stream(sink, batch.schema) as writer:
        writer.write_batch(batch)
    with open(os.path.join(out_dir, f"{name}.fsa"), "wb") as f:
        f.write(b"FSA1" + struct.pack("<I", len(meta_json)) + meta_json + sink.getvalue().to_pybytes())


def main():
    out = sys.argv[1]
    hdr = msg.header(123_456_789, 3, 17)
    rgb = np.arange(4 * 6 * 3, dtype=np.uint8).reshape(4, 6, 3)
    depth = np.linspace(0.5, 2.0, 24, dtype=np.float32).reshape(4, 6)
    pose = np.eye(4)
    pose[:3, 3] = [0.1, -0.2, 1.5]
    write(out, "CameraFrame", *msg.camera_frame(hdr, "corner", rgb, depth, (5.0, 5.0, 3.0, 2.0), pose))
    write(out, "CameraFrameNoDepth", *msg.camera_frame(hdr, "gripperPOV", rgb, None, (5.0, 5.0, 3.0, 2.0), pose))
    write(out, "Proprio", *msg.proprio(hdr, [0.1, 0.6, 0.2], 0.75))
    names = ["obj", "goal"]
    poses = [[0.0, 0.6, 0.02, 1.0, 0.0, 0.0, 0.0], [0.1, 0.8, 0.2, 0.0, 0.0, 0.0, 1.0]]
    write(out, "ObjectPoses", *msg.object_poses(hdr, names, poses))
    write(out, "ActionChunk", *msg.action_chunk(hdr, [[0.5, -0.5, 0.25, 1.0], [0.0, 0.0, 0.0, -1.0]], 3))
    write(out, "EpisodeStart", *msg.episode_event(hdr, "start", "pick-place-v3", "pick it", None,
                                                 2_000_003, [0.0, 0.6, 0.02], [0.1, 0.8, 0.2]))
    write(out, "EpisodeEnd", *msg.episode_event(hdr, "end", "pick-place-v3", "pick it", True))


if __name__ == "__main__":
    main()
