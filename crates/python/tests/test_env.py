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


def test_the_vector_env_steps_every_episode_as_gather_v0_would():
    n, steps = 3, 40
    venv = gym.make_vec("swarmsteer/Gather-v0", num_envs=n,
                        vectorization_mode="vector_entry_point", map=VESSEL,
                        target=VESSEL_TARGET, target_radius=10, n_robots=64, max_steps=300)
    assert isinstance(venv.unwrapped, swarmsteer.envs.GatherVectorEnv)
    assert venv.observation_space.shape == (n, 100, 100, 2)
    obs, info = venv.reset(seed=7)
    actions = np.random.default_rng(0).integers(8, size=(steps, n))
    got = [obs]
    rewards = []
    for a in actions:
        obs, r, term, trunc, info = venv.step(a)
        got.append(obs)
        rewards.append(r)
    got, rewards = np.stack(got), np.stack(rewards)
    for i in range(n):
        env = make()
        o, _ = env.reset(seed=7 + i)
        assert np.array_equal(o, got[0, i])
        for t, a in enumerate(actions[:, i]):
            o, r, *_ = env.step(int(a))
            assert np.array_equal(o, got[t + 1, i]), (i, t)
            assert r == rewards[t, i]


def test_the_vector_env_resets_an_ended_episode_on_the_next_step():
    venv = swarmsteer.envs.GatherVectorEnv(2, map=VESSEL, target=VESSEL_TARGET,
                                           target_radius=10, n_robots=16, max_steps=5,
                                           obs="positions")
    venv.reset(seed=0)
    for _ in range(4):
        _, _, term, trunc, info = venv.step(np.zeros(2, dtype=int))
        assert not trunc.any()
    _, _, term, trunc, info = venv.step(np.zeros(2, dtype=int))
    assert (trunc | term).all() and (info["steps"] == 5).all()
    obs, r, term, trunc, info = venv.step(np.zeros(2, dtype=int))
    assert (r == 0).all() and not term.any() and not trunc.any()
    assert (info["steps"] == 0).all(), "a fresh episode"
    assert obs.shape == (2, 16, 2) and obs.dtype == np.float32


def test_environments_pickle_as_new_ones():
    import pickle

    env = make(obs="positions").unwrapped
    clone = pickle.loads(pickle.dumps(env))
    a, _ = env.reset(seed=4)
    b, _ = clone.reset(seed=4)
    assert np.array_equal(a, b)
    assert np.array_equal(env.step(3)[0], clone.step(3)[0])
    venv = swarmsteer.envs.GatherVectorEnv(2, map=VESSEL, target="random", n_robots=8)
    again = pickle.loads(pickle.dumps(venv))
    assert np.array_equal(venv.reset(seed=1)[0], again.reset(seed=1)[0])


def test_vector_env_bad_arguments():
    with pytest.raises(ValueError, match="num_envs"):
        swarmsteer.envs.GatherVectorEnv(0, map=VESSEL, target=VESSEL_TARGET)
    venv = swarmsteer.envs.GatherVectorEnv(2, map=VESSEL, target=VESSEL_TARGET, n_robots=4)
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(np.zeros(2, dtype=int))
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="0..7"):
        venv.step(np.array([0, 9]))
    with pytest.raises(ValueError, match="one entry per episode"):
        venv.step(np.zeros(3, dtype=int))


def test_render_gives_the_swarm_gif_frame():
    env = make(render_mode="rgb_array", n_robots=32)
    env.reset(seed=2)
    first = env.render()
    assert first.dtype == np.uint8 and first.ndim == 3 and first.shape[2] == 3
    for _ in range(80):
        env.step(3)
    later = env.render()
    assert later.shape == first.shape and (later != first).any()
    green = np.all(later == np.array([40, 235, 90], dtype=np.uint8), axis=2)
    assert green.any(), "arrived robots are drawn green"
    env.step(7)
    other = env.render()
    inset = (slice(0, 60), slice(0, 60))
    assert (other[inset] != later[inset]).any(), "the direction arrow turned"
    plain = make().unwrapped
    plain.reset(seed=0)
    assert plain.render() is None
