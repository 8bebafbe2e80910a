"""expert: Meta-World's scripted policy for the configured task, as a dora node.

Input `state` (the raw 39-d observation from sim-metaworld, with the episode header);
output `action` (an ActionChunk of one step: dx dy dz gripper, in [-1, 1]).
"""

import os
import sys

import numpy as np

# The Python side of foresight-msgs, shared with the sim node.
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "operators", "msgs", "python"))
import foresight_msgs as msg  # noqa: E402


def main():
    from dora import Node
    from metaworld.policies import ENV_POLICY_MAP

    task = os.environ.get("TASK", "pick-place-v3")
    if task not in ENV_POLICY_MAP:
        sys.exit(f"expert: no scripted policy for TASK={task!r}; choose one of {sorted(ENV_POLICY_MAP)}")
    policy = ENV_POLICY_MAP[task]()
    node = Node()
    for event in node:
        if event["type"] == "STOP":
            break
        if event["type"] != "INPUT" or event["id"] != "state":
            continue
        meta = event["metadata"]
        missing = [k for k in ("stamp_ns", "episode", "step") if k not in meta]
        try:
            obs = event["value"].to_numpy(zero_copy_only=False).astype(np.float64)
            if missing:
                raise ValueError(f"metadata lacks {missing}")
            if obs.shape != (39,) or not np.all(np.isfinite(obs)):
                raise ValueError(f"state has shape {obs.shape} (expected 39 finite values)")
            action = np.clip(policy.get_action(obs), -1.0, 1.0).astype(np.float32)
        except Exception as e:  # noqa: BLE001 - a bad message must not stop the node
            # Dropped: the actuator holds when no action comes within its deadline.
            print(f"expert: dropped a `state` message: {e}", file=sys.stderr, flush=True)
            continue
        hdr = msg.header(meta["stamp_ns"], meta["episode"], meta["step"])
        node.send_output("action", *msg.action_chunk(hdr, action, 3))


if __name__ == "__main__":
    main()
