"""Benchmarks of the Python package (numbers for the README; not a test).

    python examples/python/benchmark.py [--quick]

1. `Controller.step` with 1000 robots in a closed loop on the 320×320 obstacles
   map: median and 95th percentile per call (default policy, no time budget).
2. `swarmsteer/Gather-v0`, 256 robots on the 100×100 vessel tree, grid motion,
   random actions, `obs="image"`, episodes of 500 steps: environment steps per second, against a
   vectorised NumPy implementation of the same grid physics, reward and
   observation, measured in the same run; and the vector form
   (`GatherVectorEnv`, 64 environments stepped in one call) per environment-step.
"""

import argparse
import pathlib
import time

import gymnasium as gym
import numpy as np

import swarmsteer as ss
import swarmsteer.envs  # noqa: F401

DATA = pathlib.Path(__file__).resolve().parents[2] / "crates" / "python" / "tests" / "data"

p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
p.add_argument("--quick", action="store_true", help="fewer repetitions")
a = p.parse_args()
reps = 50 if a.quick else 300
# Episodes are cut at this many steps, in all three, so each measures the same mix
# of early (many robots moving) and late steps.
EPISODE = 500
env_steps = 2000 if a.quick else 20000


def controller_bench():
    target = (290.0, 160.0)
    field = ss.Field(DATA / "obstacles.png", target=target, target_radius=10)
    ys, xs = np.nonzero(np.isfinite(field.distance))
    pick = np.random.default_rng(0).integers(len(xs), size=1000)
    sim = ss.Simulation(field, np.stack([xs[pick], ys[pick]], axis=1).astype(float))
    ctl = ss.Controller(DATA / "obstacles.png", target, target_radius=10)
    times = []
    for _ in range(reps):
        pos = sim.positions
        t0 = time.perf_counter()
        u = ctl.step(pos)
        times.append(time.perf_counter() - t0)
        sim.step(u)
    t = np.array(times) * 1e3
    print(f"Controller.step, 1000 robots: median {np.median(t):.3f} ms, "
          f"95th percentile {np.percentile(t, 95):.3f} ms ({reps} calls)")


class NumpyGather:
    """The reference: grid motion, absorb arrival, reward and image in NumPy."""

    def __init__(self, free, distance, target, radius, n, directions=8, max_steps=500):
        self.free, self.dist = free, distance
        self.h, self.w = free.shape
        yy, xx = np.mgrid[0:self.h, 0:self.w]
        self.in_target = free & ((xx - target[0]) ** 2 + (yy - target[1]) ** 2 <= radius ** 2)
        ang = 2 * np.pi * np.arange(directions) / directions
        self.moves = np.rint(np.stack([np.cos(ang), np.sin(ang)], axis=1)).astype(np.int64)
        self.cells = np.argwhere(np.isfinite(distance))[:, ::-1]
        self.n, self.max_steps = n, max_steps
        self.rng = np.random.default_rng(0)

    def reset(self):
        self.pos = self.cells[self.rng.integers(len(self.cells), size=self.n)].copy()
        self.done = self.in_target[self.pos[:, 1], self.pos[:, 0]]
        rem = np.where(self.done, 0.0, self.dist[self.pos[:, 1], self.pos[:, 0]])
        self.s, self.m = rem.sum(), rem.max()
        self.s0, self.m0 = max(self.s, 1.0), max(self.m, 1.0)
        self.steps = 0
        return self.image()

    def image(self):
        img = np.zeros((self.h, self.w, 2), dtype=np.uint8)
        img[..., 0] = self.free * np.uint8(255)
        counts = np.bincount(self.pos[:, 1] * self.w + self.pos[:, 0], minlength=self.h * self.w)
        img[..., 1] = np.minimum(counts, 255).reshape(self.h, self.w)
        return img

    def step(self, k):
        q = self.pos + self.moves[k]
        ok = (q[:, 0] >= 0) & (q[:, 0] < self.w) & (q[:, 1] >= 0) & (q[:, 1] < self.h)
        qc = np.where(ok[:, None], q, self.pos)
        ok &= self.free[qc[:, 1], qc[:, 0]] & ~self.done
        self.pos = np.where(ok[:, None], qc, self.pos)
        self.done |= self.in_target[self.pos[:, 1], self.pos[:, 0]]
        rem = np.where(self.done, 0.0, self.dist[self.pos[:, 1], self.pos[:, 0]])
        s, m = rem.sum(), rem.max()
        r = (self.s - s) / self.s0 + (self.m - m) / self.m0 - 0.001
        self.s, self.m = s, m
        self.steps += 1
        done = bool(self.done.all())
        return self.image(), r, done, not done and self.steps >= self.max_steps, {
            "in_target": float(self.in_target[self.pos[:, 1], self.pos[:, 0]].mean()),
            "max_remaining": m,
        }


def rate(reset, step, n_actions, steps):
    rng = np.random.default_rng(1)
    actions = rng.integers(n_actions, size=steps)
    reset()
    t0 = time.perf_counter()
    for k in actions:
        *_, terminated, truncated, _ = step(int(k))
        if terminated or truncated:
            reset()
    return steps / (time.perf_counter() - t0)


def env_bench():
    target = (36, 91)
    env = gym.make("swarmsteer/Gather-v0", map=DATA / "vessel-100.png", target=target,
                   target_radius=10, n_robots=256, max_steps=EPISODE,
                   obs="image").unwrapped
    env.reset(seed=0)
    ours = rate(lambda: env.reset(), env.step, 8, env_steps)
    ref = NumpyGather(env.field.free, env.field.distance, target, 10, 256)
    theirs = rate(ref.reset, ref.step, 8, env_steps)
    print(f"Gather-v0, 256 robots, 100×100, obs=image: {ours:,.0f} steps/s; "
          f"NumPy reference: {theirs:,.0f} steps/s ({ours / theirs:.1f}×)")
    n = 64
    venv = swarmsteer.envs.GatherVectorEnv(n, map=DATA / "vessel-100.png", target=target,
                                           target_radius=10, n_robots=256,
                                           max_steps=EPISODE, obs="image")
    venv.reset(seed=0)
    rng = np.random.default_rng(1)
    batches = max(env_steps // n, 10)
    actions = rng.integers(8, size=(batches, n))
    t0 = time.perf_counter()
    for a in actions:
        venv.step(a)
    vec = batches * n / (time.perf_counter() - t0)
    print(f"GatherVectorEnv, {n} environments: {vec:,.0f} environment-steps/s "
          f"({vec / theirs:.1f}× the NumPy reference, {vec / ours:.1f}× Gather-v0)")


controller_bench()
env_bench()
