"""The vector form of ``swarmsteer/Gather-v0``: many episodes stepped in one call."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

import swarmsteer as ss

from .gather import observation_space


class GatherVectorEnv(VectorEnv):
    """``num_envs`` Gather episodes, stepped together natively on all cores.

    The arguments are those of :class:`~swarmsteer.envs.GatherEnv` plus
    ``num_envs``; every episode runs on the same map (with ``target="random"``, each
    draws its own target per episode). One :meth:`step` call moves, measures and
    observes every episode in Rust, in parallel, with results independent of the
    thread count. Sub-environment ``i`` reset with ``seed`` behaves as a
    :class:`GatherEnv` seeded with ``seed + i``.

    Episodes that end are reset on the next step (Gymnasium's ``NEXT_STEP``
    autoreset): that step returns the new episode's first observation, reward 0,
    and neither terminated nor truncated. ``infos`` holds arrays ``in_target``,
    ``max_remaining``, ``sum_remaining`` and ``steps``.

    Make it with ``gym.make_vec("swarmsteer/Gather-v0", num_envs=N,
    vectorization_mode="vector_entry_point", map=..., target=...)`` or directly.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int,
        map: Any,
        target: Any = "random",
        target_radius: float = 10.0,
        n_robots: int = 256,
        motion: str = "grid",
        directions: int | None = 8,
        max_steps: int = 2000,
        obs: str = "image",
        noise: float = 0.0,
        arrival: str = "absorb",
        spawn: Any = None,
        time_penalty: float = 0.001,
        render_mode: str | None = None,
    ):
        if int(num_envs) < 1:
            raise ValueError(f"num_envs must be at least 1, found {num_envs}")
        if render_mode is not None:
            raise ValueError("the vector environment does not render; use GatherEnv")
        if obs not in ("image", "positions"):
            raise ValueError(f"obs must be 'image' or 'positions', found {obs!r}")
        if directions is not None and int(directions) < 2:
            raise ValueError(f"directions must be at least 2 (or None), found {directions}")
        self.num_envs = int(num_envs)
        is_path = isinstance(map, (str, bytes)) or hasattr(map, "__fspath__")
        free = np.asarray(ss.load_map(map) if is_path else map)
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
        self._base_field = ss.Field(free, target=first, target_radius=target_radius,
                                    pde="harmonic")
        self._fields = [self._base_field] * self.num_envs
        self._spawn = None if spawn is None else np.asarray(spawn, dtype=bool)
        self.directions = None if directions is None else int(directions)
        self._args = dict(
            num_envs=num_envs, map=free, target=target, target_radius=target_radius,
            n_robots=n_robots, motion=motion, directions=directions, max_steps=max_steps,
            obs=obs, noise=noise, arrival=arrival, spawn=spawn, time_penalty=time_penalty,
        )
        self._core = ss.GatherBatch(
            self.num_envs, int(n_robots), motion=motion, arrival=arrival,
            directions=self.directions, noise=float(noise), time_penalty=float(time_penalty),
            max_steps=int(max_steps), obs=obs,
        )
        h, w = free.shape
        if self.directions is None:
            self.single_action_space = spaces.Box(-math.pi, math.pi, shape=(1,),
                                                  dtype=np.float32)
        else:
            self.single_action_space = spaces.Discrete(self.directions)
        self.single_observation_space = observation_space(obs, h, w, int(n_robots))
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._rngs = [seeding.np_random(None)[0] for _ in range(self.num_envs)]
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)
        self._started = False

    def __reduce__(self):
        # Pickled as its arguments: an unpickled environment is new (reset it).
        return (_make_vector_env, (self._args,))

    @property
    def allowed(self) -> np.ndarray:
        """The unit direction of every action, float64 (K, 2) (empty: any angle)."""
        return self._core.allowed

    def _reset_one(self, i: int):
        rng = self._rngs[i]
        if self._random_target:
            ys, xs = np.nonzero(self._free)
            k = int(rng.integers(len(xs)))
            self._fields[i] = self._base_field.retarget((float(xs[k]), float(ys[k])))
        return self._core.reset(i, self._fields[i], int(rng.integers(2**63)), self._spawn)

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        if seed is not None:
            seeds = [seed + i for i in range(self.num_envs)] if isinstance(seed, int) else seed
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed must be an int or {self.num_envs} ints")
            self._rngs = [seeding.np_random(s)[0] for s in seeds]
        for i in range(self.num_envs):
            self._reset_one(i)
        self._needs_reset[:] = False
        self._started = True
        obs = np.stack([self._core.observation(i) for i in range(self.num_envs)])
        return obs, self._infos([self._core.progress(i) for i in range(self.num_envs)])

    def step(self, actions):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        actions = np.asarray(actions, dtype=np.float64)
        if actions.shape[:1] != (self.num_envs,):
            raise ValueError(
                f"actions must have one entry per episode ({self.num_envs}), "
                f"found shape {actions.shape}"
            )
        actions = actions.reshape(self.num_envs, -1)[:, 0]
        skip = self._needs_reset.copy()
        for i in np.flatnonzero(skip):
            self._reset_one(int(i))
        obs, reward, terminated, truncated, in_target, max_rem, sum_rem, steps = (
            self._core.step(actions, skip.tolist())
        )
        self._needs_reset = terminated | truncated
        infos = {
            "in_target": in_target,
            "max_remaining": max_rem,
            "sum_remaining": sum_rem,
            "steps": steps,
        }
        return obs, reward, terminated, truncated, infos

    @staticmethod
    def _infos(progress) -> dict:
        cols = list(zip(*progress))
        return {
            "in_target": np.array(cols[0], dtype=np.float64),
            "max_remaining": np.array(cols[1], dtype=np.float64),
            "sum_remaining": np.array(cols[2], dtype=np.float64),
            "steps": np.array(cols[3], dtype=np.uint64),
        }


def _make_vector_env(args: dict) -> GatherVectorEnv:
    return GatherVectorEnv(**args)
