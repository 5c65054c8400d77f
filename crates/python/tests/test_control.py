"""The closed loop and the simulation: deterministic under seeds, robots stay free."""

import math

import numpy as np
import pytest

import swarmsteer as ss
from conftest import VESSEL, VESSEL_TARGET


@pytest.fixture(scope="module")
def field():
    return ss.Field(VESSEL, target=VESSEL_TARGET, target_radius=10)


def spread(field, n, seed):
    ys, xs = np.nonzero(np.isfinite(field.distance))
    pick = np.random.default_rng(seed).choice(len(xs), size=n, replace=False)
    return np.stack([xs[pick], ys[pick]], axis=1).astype(float)


def closed_loop(field, start, steps, **kw):
    ctl = ss.Controller(VESSEL, VESSEL_TARGET, target_radius=10, **kw)
    sim = ss.Simulation(field, start, motion=kw.get("motion", "slide"),
                        directions=kw.get("directions"))
    answers = []
    for _ in range(steps):
        u = ctl.step(sim.positions)
        answers.append(u)
        sim.step(u)
    return answers, sim


def test_a_closed_loop_brings_robots_home(field):
    start = spread(field, 40, 1)
    answers, sim = closed_loop(field, start, 300)  # the default policy
    before = field.distance_at(start).mean()
    assert sim.remaining.mean() < 0.6 * before
    assert sim.arrived.any()
    assert all(math.isclose(math.hypot(*u), 1.0) or u == (0.0, 0.0) for u in answers)
    free = field.free
    p = np.rint(sim.positions).astype(int)
    assert free[p[:, 1], p[:, 0]].all(), "a robot entered a wall"


def test_the_same_observations_give_the_same_answers(field):
    start = spread(field, 30, 2)
    a, sim_a = closed_loop(field, start, 40, seed=5)
    b, sim_b = closed_loop(field, start, 40, seed=5)
    assert a == b
    assert np.array_equal(sim_a.positions, sim_b.positions)


def test_answer_reports_like_the_control_command(field):
    ctl = ss.Controller(VESSEL, VESSEL_TARGET, policy="average", directions=8)
    ans = ctl.answer(spread(field, 10, 3))
    assert set(ans) == {"step", "angle_rad", "ux", "uy", "source", "ignored", "arrived", "replanned"}
    assert ans["source"] == "policy" and ans["step"] == 0
    k = ans["angle_rad"] / (2 * math.pi / 8)
    assert abs(k - round(k)) < 1e-9, "not one of the 8 actuator angles"
    wall = np.argwhere(~field.free)[0][::-1].astype(float)
    assert ctl.answer(np.vstack([spread(field, 5, 4), [wall]]))["ignored"] == 1


def test_set_target_moves_the_target(field):
    ctl = ss.Controller(VESSEL, VESSEL_TARGET, policy="farthest")
    pts = spread(field, 10, 5)
    ctl.step(pts)
    assert ctl.solves == 1
    ys, xs = np.nonzero(np.isfinite(field.distance))
    new = (float(xs[len(xs) // 2]), float(ys[len(ys) // 2]))
    ctl.set_target(new)
    assert ctl.target == new
    for _ in range(3):
        ctl.step(pts)
    assert ctl.solves == 2


def test_noise_follows_the_seed(field):
    start = spread(field, 50, 6)

    def run(seed):
        sim = ss.Simulation(field, start, noise=0.5, seed=seed)
        for _ in range(30):
            sim.step((1.0, 0.0))
        return sim.positions

    assert np.array_equal(run(7), run(7))
    assert not np.array_equal(run(7), run(8))


def test_grid_motion_moves_cell_by_cell(field):
    start = spread(field, 50, 7) + 0.3
    sim = ss.Simulation(field, start, motion="grid")
    p0 = sim.positions
    assert np.array_equal(p0, np.rint(start)), "robots start on their nearest cell"
    sim.step((1.0, 1.0))
    step = sim.positions - p0
    moved = np.any(step != 0, axis=1)
    assert moved.any()
    assert np.array_equal(step[moved], np.ones((moved.sum(), 2))), "one diagonal king move"
    assert sim.allowed.shape == (8, 2) and sim.steps == 1


def test_absorb_and_continue(field):
    tx, ty = VESSEL_TARGET
    inside = np.array([[tx, ty]])
    absorbed = ss.Simulation(field, inside)
    assert absorbed.arrived.all() and absorbed.done and absorbed.remaining[0] == 0.0
    free_moving = ss.Simulation(field, inside, arrival="continue")
    assert not free_moving.arrived.any() and free_moving.in_target.all() and free_moving.done


def test_robot_models(field):
    start = spread(field, 200, 8)
    sticky = ss.Simulation(field, start, robots={"stick_anywhere": 1.0, "stick_wall": 1.0})
    sticky.step((0.0, 1.0))
    assert sticky.stuck.sum() > 150 and (sticky.stuck | sticky.arrived).all()
    before = sticky.positions
    sticky.step((1.0, 0.0))
    assert np.array_equal(sticky.positions, before), "stuck robots stay put"
    rig = ss.Simulation(field, start, robots="paper-rig", seed=1)
    ideal = ss.Simulation(field, start, robots="ideal", seed=1)
    rig.step((0.0, 1.0))
    ideal.step((0.0, 1.0))
    assert not np.array_equal(rig.positions, ideal.positions), "the preset's noise and speeds"
    assert len(rig) == 200
