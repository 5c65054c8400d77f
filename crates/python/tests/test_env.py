"""`swarmsteer/Gather-v0`: the Gymnasium contract, seeds, reward and termination."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import swarmsteer as ss
import swarmsteer.envs  # noqa: F401  (registers the environment)
from conftest import DATA, VESSEL, VESSEL_TARGET

MAZE = DATA / "maze-100-c2.png"


def make(**kw):
    args = dict(map=VESSEL, target=VESSEL_TARGET, target_radius=10, n_robots=64, max_steps=300)
    args.update(kw)
    return gym.make("swarmsteer/Gather-v0", **args)


@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"obs": "positions"},
        {"motion": "slide", "directions": None, "noise": 0.2, "obs": "positions"},
        {"map": MAZE, "target": "random", "directions": 4, "render_mode": "rgb_array"},
    ],
)
def test_passes_the_env_checker(kw):
    check_env(make(**kw).unwrapped, skip_render_check=False)


def test_spaces_and_observations():
    env = make()
    assert env.action_space == gym.spaces.Discrete(8)
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.uint8 and obs.shape == (100, 100, 2)
    free = ss.load_map(VESSEL)
    assert np.array_equal(obs[..., 0] == 255, free)
    assert int(obs[..., 1].sum()) == 64
    assert set(info) >= {"in_target", "max_remaining"}
    pos_env = make(obs="positions")
    pos, _ = pos_env.reset(seed=0)
    assert pos.dtype == np.float32 and pos.shape == (64, 2)
    assert np.array_equal(pos, np.rint(pos)), "grid motion: robots on cells"


def test_action_k_is_the_angle_2_pi_k_over_n():
    env = make(obs="positions", directions=8)
    p0, _ = env.reset(seed=1)
    for k in range(8):
        env.reset(seed=1)
        p1, *_ = env.step(k)
        moved = np.any(p1 != p0, axis=1)
        d = (p1 - p0)[moved]
        expect = np.rint([math.cos(2 * math.pi * k / 8), math.sin(2 * math.pi * k / 8)])
        assert moved.any() and np.array_equal(d, np.tile(expect, (len(d), 1))), k


def test_same_seed_same_episode():
    def episode(seed):
        env = make(obs="positions", motion="slide", directions=None, noise=0.3)
        obs, _ = env.reset(seed=seed)
        out, rewards = [obs], []
        for t in range(50):
            obs, r, *_ = env.step(np.array([0.1 * t], dtype=np.float32))
            out.append(obs)
            rewards.append(r)
        return np.stack(out), rewards

    a, ra = episode(3)
    b, rb = episode(3)
    c, _ = episode(4)
    assert np.array_equal(a, b) and ra == rb
    assert not np.array_equal(a, c)


def test_reward_and_termination():
    free = ss.load_map(VESSEL)
    tx, ty = VESSEL_TARGET
    # A column of robots straight above the target, inside its channel.
    spawn = np.zeros_like(free)
    spawn[int(ty) - 12:int(ty) - 9, int(tx)] = True
    spawn &= free
    assert spawn.any()
    env = make(spawn=spawn, n_robots=8, obs="positions", max_steps=50)
    env.reset(seed=0)
    down = 2  # angle π/2: +y, towards the target below
    total, steps = 0.0, 0
    while True:
        _, r, terminated, truncated, info = env.step(down)
        total += r
        steps += 1
        if terminated or truncated:
            break
    assert terminated and not truncated, info
    assert info["max_remaining"] == 0.0
    assert info["in_target"] == 1.0
    # Every remaining distance went to zero: the two normalised terms add up to 2.
    assert total == pytest.approx(2.0 - 0.001 * steps)
    env.reset(seed=0)
    _, r_up, *_ = env.step(6)  # away from the target
    assert r_up < 0


def test_truncated_at_max_steps():
    env = make(max_steps=5)
    env.reset(seed=0)
    flags = [env.step(0)[2:4] for _ in range(5)]
    assert flags[-1] == (False, True) and all(f == (False, False) for f in flags[:-1])


def test_bad_arguments():
    with pytest.raises(ValueError, match="obs"):
        make(obs="pixels")
    with pytest.raises(ValueError, match="directions"):
        make(directions=6)  # grid motion: 4 or 8
    with pytest.raises(ValueError, match="obstacle"):
        make(target=(0, 0))
