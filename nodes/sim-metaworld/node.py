"""sim-metaworld: one Meta-World task as a dora node, stepped in lock-step with its actions.

Outputs (per step): `frames` (one CameraFrame per camera), `proprio`, `object_poses`,
`state` (Meta-World's raw 39-d observation, for the scripted expert), and `episode`
(start/end events). Input: `action` (an ActionChunk; row 0 is applied).
Settings come from the node's `env:` in the YAML; see README.md.

Placement: episode i of a run is reset with seed `stream offset + SEED + i`
(`SEED_STREAM` = collect 0, validation 1_000_000, eval 2_000_000), drawing object and
goal positions continuously from the task's range; every start event carries that
seed and the initial object and goal positions. `RESULTS=path` appends one JSON line
per finished episode (seed, success, steps, first success, wall time).
"""

import json
import os
import sys
import time

import numpy as np
import pyarrow as pa

os.environ.setdefault("MUJOCO_GL", "egl")

# The Python side of foresight-msgs, shared with the expert node.
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "operators", "msgs", "python"))
import foresight_msgs as msg  # noqa: E402

INSTRUCTIONS = {
    "pick-place-v3": "pick up the puck and place it at the goal",
    "drawer-open-v3": "open the drawer",
    "door-open-v3": "open the door",
    "drawer-close-v3": "close the drawer",
    "door-close-v3": "close the door",
    "sweep-v3": "sweep the puck off the table",
    "stick-pull-v3": "pull the stick to the goal",
    "window-open-v3": "push the window open",
    "faucet-open-v3": "turn the faucet open",
    "basketball-v3": "put the ball into the hoop",
    "hammer-v3": "hammer the nail into the wall",
    "shelf-place-v3": "pick up the puck and place it on the shelf",
}

# Disjoint seed streams: demonstrations, checkpoint selection, and evaluation never
# share a placement (a run would need a million episodes to reach the next stream).
SEED_STREAMS = {"collect": 0, "validation": 1_000_000, "eval": 2_000_000}


def setting(name, default, cast=str):
    raw = os.environ.get(name)
    if raw is None or raw == "":
        return default
    try:
        return cast(raw)
    except ValueError:
        sys.exit(f"sim-metaworld: setting {name}={raw!r} is not a valid {cast.__name__}")


def placement(env):
    """The initial object and goal positions (world frame, metres) after a reset."""
    def xyz(name):
        value = getattr(env, name, None)
        if value is None:
            return [float("nan")] * 3
        return [float(v) for v in np.asarray(value, np.float64).reshape(-1)[:3]]

    return xyz("obj_init_pos"), xyz("_target_pos")


class Sim:
    def __init__(self):
        import metaworld
        import mujoco

        from rgbd import RgbdCamera, make_fast

        self.task = setting("TASK", "pick-place-v3")
        self.episodes = setting("EPISODES", 3, int)
        # Stop after this many successful episodes (0: run all EPISODES); with it,
        # EPISODES is the most attempts (`foresight collect` tops up failures so).
        self.successes_wanted = setting("SUCCESSES", 0, int)
        self.seed = setting("SEED", 0, int)
        self.width = setting("WIDTH", 128, int)
        self.height = setting("HEIGHT", 128, int)
        self.max_steps = setting("MAX_STEPS", 500, int)
        # Steps kept after the first success (0 ends the episode at once; -1 never early).
        self.after_success = setting("STEPS_AFTER_SUCCESS", 10, int)
        cameras = setting("CAMERAS", "corner,gripperPOV").split(",")
        stream = setting("SEED_STREAM", "collect")
        if stream not in SEED_STREAMS:
            sys.exit(f"sim-metaworld: SEED_STREAM={stream!r} is not one of {sorted(SEED_STREAMS)}")
        self.seed_base = SEED_STREAMS[stream] + self.seed
        self.results = setting("RESULTS", "")
        try:
            self.benchmark = metaworld.MT1(self.task, seed=self.seed)
        except Exception as e:  # metaworld raises a bare AssertionError/KeyError
            sys.exit(f"sim-metaworld: TASK={self.task!r} is not a Meta-World v3 task ({e!r})")
        self.env = self.benchmark.train_classes[self.task]()
        self.env.max_path_length = max(self.max_steps, 1)
        self.instruction = INSTRUCTIONS.get(self.task, self.task.rsplit("-", 1)[0].replace("-", " "))
        make_fast(self.env.model)
        self.renderer = mujoco.Renderer(self.env.model, self.height, self.width)
        self.cameras = [RgbdCamera(self.renderer, self.env.model, c.strip()) for c in cameras]
        self.dt_ns = int(round(self.env.dt * 1e9))
        self.body_names = [n for n in ("obj", "objA", "handle", "drawer_link", "door_link", "stick") if self._body(n) >= 0]
        self.episode = -1
        self.step = 0
        self.obs = None
        self.first_success = None
        self.episode_seed = None
        self.placement = None
        self.started = time.monotonic()

    def _body(self, name):
        import mujoco

        return mujoco.mj_name2id(self.env.model, mujoco.mjtObj.mjOBJ_BODY, name)

    def header(self):
        return msg.header(self.step * self.dt_ns, self.episode, self.step)

    def reset(self):
        self.episode += 1
        self.step = 0
        self.first_success = None
        self.started = time.monotonic()
        # MT1's tasks are 50 fixed placements and `reset(seed=...)` ignores its seed:
        # unfreeze the random vector and seed the env, so that every seed gives its
        # own continuous placement and the same seed the same one.
        self.env.set_task(self.benchmark.train_tasks[0])
        self.env._freeze_rand_vec = False
        self.env.seeded_rand_vec = True
        self.episode_seed = self.seed_base + self.episode
        self.env.seed(self.episode_seed)
        self.obs, _ = self.env.reset()
        self.placement = placement(self.env)

    def observe(self, node):
        hdr = self.header()
        data = self.env.data
        for cam in self.cameras:
            rgb, depth, pose = cam.render(data)
            array, meta = msg.camera_frame(hdr, cam.name, rgb, depth, cam.intrinsics, pose)
            node.send_output("frames", array, meta)
        hand = self.obs[:3]
        node.send_output("proprio", *msg.proprio(hdr, hand, float(self.obs[3])))
        poses = []
        for name in self.body_names:
            i = self._body(name)
            poses.append(np.concatenate([data.xpos[i], data.xquat[i]]))
        node.send_output("object_poses", *msg.object_poses(hdr, self.body_names, poses))
        state_meta = dict(hdr)
        state_meta["task"] = self.task
        node.send_output("state", pa.array(self.obs.astype(np.float32)), state_meta)

    def event(self, node, kind, success=None):
        node.send_output(
            "episode",
            *msg.episode_event(
                self.header(), kind, self.task, self.instruction, success,
                self.episode_seed, *self.placement,
            ),
        )

    def record_result(self, success):
        if not self.results:
            return
        row = {
            "task": self.task,
            "episode": self.episode,
            "seed": self.episode_seed,
            "success": bool(success),
            "steps": self.step,
            "first_success_step": self.first_success,
            "wall_s": round(time.monotonic() - self.started, 3),
            "object_init_m": self.placement[0],
            "goal_m": self.placement[1],
        }
        with open(self.results, "a", encoding="utf-8") as f:
            f.write(json.dumps(row) + "\n")


    def apply(self, action):
        """Steps once; returns None while the episode runs, else its success flag."""
        action = np.clip(np.asarray(action, np.float64)[:4], -1.0, 1.0)
        self.obs, _, _, truncated, info = self.env.step(action)
        self.step += 1
        if info.get("success", 0.0) > 0.5 and self.first_success is None:
            self.first_success = self.step
        if self.first_success is not None and self.after_success >= 0:
            if self.step - self.first_success >= self.after_success:
                return True
        if truncated or self.step >= self.max_steps:
            return self.first_success is not None
        return None


def main():
    from dora import Node

    node = Node()
    sim = Sim()
    started = time.monotonic()
    successes = 0
    sim.reset()
    sim.event(node, "start")
    sim.observe(node)
    for event in node:
        if event["type"] == "STOP":
            break
        if event["type"] != "INPUT" or event["id"] != "action":
            continue
        try:
            actions, meta = msg.decode_action_chunk(event["value"], event["metadata"])
        except ValueError as e:
            print(f"sim-metaworld: ignoring action: {e}", file=sys.stderr)
            continue
        if int(meta.get("episode", sim.episode)) != sim.episode:
            continue  # an answer to the previous episode's last observation
        outcome = sim.apply(actions[0])
        if outcome is None:
            sim.observe(node)
            continue
        successes += int(outcome)
        sim.event(node, "end", bool(outcome))
        sim.record_result(outcome)
        print(
            f"sim-metaworld: episode {sim.episode} of {sim.task}: "
            f"{'success' if outcome else 'failure'} after {sim.step} steps",
            flush=True,
        )
        if sim.episode + 1 >= sim.episodes:
            break
        if sim.successes_wanted > 0 and successes >= sim.successes_wanted:
            break
        sim.reset()
        sim.event(node, "start")
        sim.observe(node)
    elapsed = time.monotonic() - started
    print(
        f"sim-metaworld: {successes}/{sim.episode + 1} successful episodes of {sim.task}, "
        f"{elapsed:.1f} s",
        flush=True,
    )
    return sim


def shutdown(sim):
    # Free the GL context while the interpreter is intact: EGL teardown during
    # interpreter exit raises noisy errors.
    try:
        sim.renderer.close()
    except Exception as e:  # noqa: BLE001 - only cleanup
        print(f"sim-metaworld: renderer close: {e!r}", file=sys.stderr)


if __name__ == "__main__":
    shutdown(main())
