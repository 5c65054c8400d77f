"""An evaluation loop on `swarmsteer/Gather-v0`: random actions against a greedy rule.

    python examples/python/gather_env.py [--episodes N]

The greedy rule takes the action whose direction is closest to the mean desired
direction of the robots (a policy a learner should beat); swap in your agent's
`act(obs)` to evaluate it the same way.
"""

import argparse
import pathlib

import gymnasium as gym
import numpy as np

import swarmsteer.envs  # noqa: F401  (registers swarmsteer/Gather-v0)

DATA = pathlib.Path(__file__).resolve().parents[2] / "crates" / "python" / "tests" / "data"

p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
p.add_argument("--episodes", type=int, default=3)
p.add_argument("--max-steps", type=int, default=400)
a = p.parse_args()

env = gym.make("swarmsteer/Gather-v0", map=DATA / "vessel-100.png", target=(36, 91),
               target_radius=10, n_robots=256, motion="grid", directions=8,
               max_steps=a.max_steps, obs="positions")
core = env.unwrapped


def greedy(obs):
    desired = core.field.sample(obs.astype(np.float64))
    mean = np.nanmean(desired, axis=0)
    return int(np.argmax(core.allowed @ mean))


def random_agent(obs):
    return env.action_space.sample()


for name, act in [("random", random_agent), ("greedy", greedy)]:
    for ep in range(a.episodes):
        obs, info = env.reset(seed=ep)
        env.action_space.seed(ep)
        total, done = 0.0, False
        while not done:
            obs, r, terminated, truncated, info = env.step(act(obs))
            total += r
            done = terminated or truncated
        print(f"{name:6s} episode {ep}: return {total:+.3f}, {info['steps']} steps, "
              f"{100 * info['in_target']:.0f} % in the target")
