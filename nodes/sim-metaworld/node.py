"""sim-metaworld: one Meta-World task as a dora node, stepped in lock-step with its actions.

Outputs (per step): `frames` (one CameraFrame per camera), `proprio`, `object_poses`,
`state` (Meta-World's raw 39-d observation, for the scripted expert), and `episode`
(start/end events). Input: `action` (an ActionChunk; row 0 is applied).
Settings come from the node's `env:` in the YAML; see README.md.
"""

import os
import sys
import time

import numpy as np
import pyarrow as pa

os.environ.setdefault("MUJOCO_GL", "egl")

import messages as msg  # noqa: E402

INSTRUCTIONS = {
    "pick-place-v3": "pick up the puck and place it at the goal",
    "drawer-open-v3": "open the drawer",
    "door-open-v3": "open the door",
    "drawer-close-v3": "close the drawer",
    "door-close-v3": "close the door",
    "sweep-v3": "sweep the puck off the table",
    "stick-pull-v3": "pull the stick to the goal",
}


def setting(name, default, cast=str):
    raw = os.environ.get(name)
    if raw is None or raw == "":
        return default
    try:
        return cast(raw)
    except ValueError:
        sys.exit(f"sim-metaworld: setting {name}={raw!r} is not a valid {cast.__name__}")


class Sim:
    def __init__(self):
        import metaworld
        import mujoco

        from rgbd import RgbdCamera, make_fast

        self.task = setting("TASK", "pick-place-v3")
        self.episodes = setting("EPISODES", 3, int)
        self.seed = setting("SEED", 0, int)
        self.width = setting("WIDTH", 128, int)
        self.height = setting("HEIGHT", 128, int)
        self.max_steps = setting("MAX_STEPS", 500, int)
        # Steps kept after the first success (0 ends the episode at once; -1 never early).
        self.after_success = setting("STEPS_AFTER_SUCCESS", 10, int)
        cameras = setting("CAMERAS", "corner,gripperPOV").split(",")
        try:
            self.benchmark = metaworld.MT1(self.task, seed=self.seed)
        except Exception as e:  # metaworld raises a bare AssertionError/KeyError
            sys.exit(f"sim-metaworld: TASK={self.task!r} is not a Meta-World v3 task ({e!r})")
        self.env = self.benchmark.train_classes[self.task]()
        self.env.max_path_length = max(self.max_steps, 1)
        self.rng = np.random.default_rng(self.seed)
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

    def _body(self, name):
        import mujoco

        return mujoco.mj_name2id(self.env.model, mujoco.mjtObj.mjOBJ_BODY, name)

    def header(self):
        return msg.header(self.step * self.dt_ns, self.episode, self.step)

    def reset(self):
        self.episode += 1
        self.step = 0
        self.first_success = None
        tasks = self.benchmark.train_tasks
        self.env.set_task(tasks[int(self.rng.integers(len(tasks)))])
        self.obs, _ = self.env.reset(seed=int(self.rng.integers(2**31)))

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
            "episode", *msg.episode_event(self.header(), kind, self.task, self.instruction, success)
        )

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
        print(
            f"sim-metaworld: episode {sim.episode} of {sim.task}: "
            f"{'success' if outcome else 'failure'} after {sim.step} steps",
            flush=True,
        )
        if sim.episode + 1 >= sim.episodes:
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
