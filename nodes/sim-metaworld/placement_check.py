"""Checks the seeded placement without dora: prints JSON for the Rust test.

Usage: python placement_check.py TASK SEED_STREAM SEED EPISODES
Builds the sim as the node does, resets EPISODES times, and prints one JSON
object with each episode's seed and initial object and goal positions.
"""

import json
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")


def main():
    task, stream, seed, episodes = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
    os.environ.update(TASK=task, SEED_STREAM=stream, SEED=seed, EPISODES=str(episodes), CAMERAS="corner")
    os.environ.update(WIDTH="32", HEIGHT="32")
    from node import Sim

    sim = Sim()
    rows = []
    for _ in range(episodes):
        sim.reset()
        rows.append({"seed": sim.episode_seed, "object_init_m": sim.placement[0], "goal_m": sim.placement[1]})
    sim.renderer.close()
    print(json.dumps(rows))


if __name__ == "__main__":
    main()
