"""``swarmsteer/Gather-v0``: bring a swarm into the target with one common direction."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

import swarmsteer as ss


class GatherEnv(gym.Env):
    """Steer ``n_robots`` robots into a target with one common direction per step.

    Arguments:
        map: a map file path or a bool array (H, W), True = free.
        target: (x, y) in pixels, or ``"random"`` for a target drawn per episode
            uniformly over the free pixels.
        target_radius: pixels; a robot within it has arrived.
        n_robots: robots per episode, spawned uniformly over the free pixels
            connected to the target (or over ``spawn``, a bool array (H, W)),
            seeded by ``reset(seed=...)``.
        motion: ``"grid"`` (default: one cell per step, blocked moves stay put) or
            ``"slide"`` (continuous, sliding along walls).
        directions: actions are ``Discrete(directions)``, action k the angle
            2πk/N (x right, y down, 0 = +x), as ``--directions N``; ``None`` gives a
            continuous ``Box`` angle in radians (under grid motion it is snapped
            to the nearest of the 8 king moves).
        max_steps: the episode is truncated after this many steps.
        obs: ``"image"``: uint8 (H, W, 2), channel 0 free space (255 free, 0
            obstacle), channel 1 the robot count per pixel clipped at 255; or
            ``"positions"``: float32 (n_robots, 2) as x, y.
        noise: Brownian σ per axis per step, pixels (slide motion only).
        arrival: ``"absorb"`` (arrived robots stay) or ``"continue"`` (they keep
            moving).
        time_penalty: subtracted from the reward every step.
        render_mode: ``None`` or ``"rgb_array"``: ``render()`` returns the frame
            ``swarm.gif`` would show (uint8 (H', W', 3)).

    Reward: with S the sum and M the maximum of the robots' remaining intrinsic
    distances to the target (0 for an absorbed robot), normalised by their values
    S₀, M₀ at reset (at least 1 pixel),
    ``reward = (S_prev − S) / S₀ + (M_prev − M) / M₀ − time_penalty``:
    a whole episode that gathers every robot earns about 2 minus the penalties.

    ``terminated`` when every robot has arrived (absorb) or every robot is inside
    the target at once (continue); ``truncated`` at ``max_steps``.
    ``info``: ``in_target`` (fraction of robots inside the target), ``max_remaining``
    (M, pixels), ``sum_remaining`` (S), ``steps``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        map: Any,
        target: Any = "random",
        target_radius: float = 10.0,
        n_robots: int = 256,
        motion: str = "grid",
        directions: int | None = 8,
        max_steps: int = 2000,
        obs: str = "image",
        noise: float = 0.0,
        render_mode: str | None = None,
        arrival: str = "absorb",
        spawn: Any = None,
        time_penalty: float = 0.001,
    ):
        if obs not in ("image", "positions"):
            raise ValueError(f"obs must be 'image' or 'positions', found {obs!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', found {render_mode!r}")
        if int(n_robots) < 1:
            raise ValueError(f"n_robots must be at least 1, found {n_robots}")
        if int(max_steps) < 1:
            raise ValueError(f"max_steps must be at least 1, found {max_steps}")
        if directions is not None and int(directions) < 2:
            raise ValueError(f"directions must be at least 2 (or None), found {directions}")
        free = map if not isinstance(map, (str, bytes)) and not hasattr(map, "__fspath__") else None
        if free is None:
            free = ss.load_map(map)
        free = np.asarray(free)
        self._free = free
        self._random_target = isinstance(target, str)
        if self._random_target and target != "random":
            raise ValueError(f"target must be (x, y) or 'random', found {target!r}")
        if self._random_target:
            ys, xs = np.nonzero(free)
            if len(xs) == 0:
                raise ValueError("the map has no free pixel")
            first = (float(xs[0]), float(ys[0]))
        else:
            first = (float(target[0]), float(target[1]))
        # The distance is all the environment needs of the field: the harmonic one is
        # the cheaper solve.
        self._field = ss.Field(free, target=first, target_radius=target_radius, pde="harmonic")
        self._spawn = None if spawn is None else np.asarray(spawn, dtype=bool)
        if self._spawn is not None and self._spawn.shape != free.shape:
            raise ValueError(
                f"spawn must be a bool array of the map's shape {free.shape}, "
                f"found {self._spawn.shape}"
            )
        self.n_robots = int(n_robots)
        self.motion = motion
        self.directions = None if directions is None else int(directions)
        self.max_steps = int(max_steps)
        self.obs_kind = obs
        self.noise = float(noise)
        self.arrival = arrival
        self.time_penalty = float(time_penalty)
        self.render_mode = render_mode
        self._args = dict(
            map=free, target=target, target_radius=target_radius, n_robots=n_robots,
            motion=motion, directions=directions, max_steps=max_steps, obs=obs, noise=noise,
            render_mode=render_mode, arrival=arrival, spawn=spawn, time_penalty=time_penalty,
        )
        # Every step, measure and observation is native: one call per step.
        self._core = ss.GatherBatch(
            1, self.n_robots, motion=motion, arrival=arrival, directions=self.directions,
            noise=self.noise, time_penalty=self.time_penalty, max_steps=self.max_steps,
            obs=obs,
        )
        h, w = free.shape
        if self.directions is None:
            self.action_space = spaces.Box(-math.pi, math.pi, shape=(1,), dtype=np.float32)
        else:
            self.action_space = spaces.Discrete(self.directions)
        self.observation_space = observation_space(obs, h, w, self.n_robots)
        self._started = False
        self._info_cache: dict = {}

    def __reduce__(self):
        # Pickled as its arguments: an unpickled environment is new (reset it).
        return (_make_env, (self._args,))

    @property
    def field(self) -> ss.Field:
        """The field of the current target."""
        return self._field

    @property
    def allowed(self) -> np.ndarray:
        """The unit direction of every action, float64 (K, 2) (empty: any angle)."""
        return self._core.allowed

    @property
    def positions(self) -> np.ndarray:
        """The robot positions of the current episode, float64 (n_robots, 2)."""
        if not self._started:
            raise RuntimeError("call reset() first")
        return self._core.positions(0)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        rng = self.np_random
        if self._random_target:
            ys, xs = np.nonzero(self._free)
            i = int(rng.integers(len(xs)))
            self._field = self._field.retarget((float(xs[i]), float(ys[i])))
        obs = self._core.reset(0, self._field, int(rng.integers(2**63)), self._spawn)
        self._started = True
        in_target, max_rem, sum_rem, steps, _ = self._core.progress(0)
        return obs, _info(in_target, max_rem, sum_rem, steps)

    def step(self, action):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        if self.directions is None:
            a = float(np.asarray(action, dtype=np.float64).reshape(-1)[0])
        else:
            a = int(action)
        obs, reward, terminated, truncated, in_target, max_rem, sum_rem, steps = (
            self._core.step_one(a)
        )
        return obs, reward, terminated, truncated, _info(in_target, max_rem, sum_rem, steps)

    def render(self):
        """The current frame of ``swarm.gif`` (uint8 (H', W', 3)) with
        ``render_mode="rgb_array"``: the field's picture, robots coloured by state
        (white moving, green arrived, red stuck), the last direction as an arrow, the
        step and the arrived count. None otherwise."""
        if self.render_mode != "rgb_array" or not self._started:
            return None
        return self._core.render(0)


def _info(in_target: float, max_remaining: float, sum_remaining: float, steps: int) -> dict:
    return {
        "in_target": in_target,
        "max_remaining": max_remaining,
        "sum_remaining": sum_remaining,
        "steps": steps,
    }


def _make_env(args: dict) -> GatherEnv:
    return GatherEnv(**args)


def observation_space(obs: str, h: int, w: int, n_robots: int) -> spaces.Box:
    """The observation space of one environment."""
    if obs == "image":
        return spaces.Box(0, 255, shape=(h, w, 2), dtype=np.uint8)
    low = np.full((n_robots, 2), -0.5, dtype=np.float32)
    high = np.tile(np.array([w - 0.5, h - 0.5], dtype=np.float32), (n_robots, 1))
    return spaces.Box(low, high, dtype=np.float32)
