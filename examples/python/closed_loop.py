"""A closed loop: the controller steers a simulated swarm on the vessel tree.

    python examples/python/closed_loop.py [--policy NAME] [--robots N] [--steps T]

In a rig, `sim.positions` would be the tracker's observation and `(ux, uy)` the
field sent to the coils.
"""

import argparse
import pathlib

import numpy as np

import swarmsteer as ss

DATA = pathlib.Path(__file__).resolve().parents[2] / "crates" / "python" / "tests" / "data"
MAP, TARGET = DATA / "vessel-100.png", (36.0, 91.0)

p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
p.add_argument("--policy", default=None, choices=ss.POLICIES)
p.add_argument("--robots", type=int, default=100)
p.add_argument("--steps", type=int, default=600)
p.add_argument("--seed", type=int, default=0)
a = p.parse_args()

field = ss.Field(MAP, target=TARGET, target_radius=10)
ys, xs = np.nonzero(np.isfinite(field.distance))
pick = np.random.default_rng(a.seed).integers(len(xs), size=a.robots)
start = np.stack([xs[pick], ys[pick]], axis=1).astype(float)

ctl = ss.Controller(MAP, TARGET, target_radius=10, policy=a.policy, seed=a.seed)
sim = ss.Simulation(field, start, seed=a.seed)
for t in range(a.steps):
    ux, uy = ctl.step(sim.positions)
    sim.step((ux, uy))
    if t % 100 == 0 or sim.done:
        print(f"step {t:4d}: {sim.arrived.sum():3d}/{a.robots} home, "
              f"farthest {np.nanmax(sim.remaining):.0f} px")
    if sim.done:
        break
print(f"{sim.arrived.sum()} of {a.robots} robots home after {sim.steps} steps")
