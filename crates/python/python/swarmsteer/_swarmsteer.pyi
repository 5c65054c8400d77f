"""Type stubs of the native module (see the docstrings for the details)."""

import os
from typing import Any, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

MapLike = Union[str, os.PathLike, npt.NDArray[np.bool_]]
Points = npt.ArrayLike

POLICIES: list[str]
PRESETS: list[str]
__version__: str

def load_map(
    path: Union[str, os.PathLike], threshold: int = 128, invert: bool = False
) -> npt.NDArray[np.bool_]: ...

class Field:
    def __init__(
        self,
        map: MapLike,
        target: Tuple[float, float],
        target_radius: float = 0.0,
        pde: str = "biharmonic",
        boundary: str = "distance",
        solver: str = "multigrid",
        geodesic_guard: Optional[float] = None,
        tolerance: Optional[float] = None,
        threshold: int = 128,
        invert: bool = False,
    ) -> None: ...
    @property
    def phi(self) -> npt.NDArray[np.float64]: ...
    @property
    def distance(self) -> npt.NDArray[np.float64]: ...
    @property
    def direction(self) -> npt.NDArray[np.float64]: ...
    @property
    def stats(self) -> dict[str, Any]: ...
    @property
    def target(self) -> Tuple[float, float]: ...
    @property
    def target_radius(self) -> float: ...
    @property
    def free(self) -> npt.NDArray[np.bool_]: ...
    @property
    def shape(self) -> Tuple[int, int]: ...
    def sample(self, points: Points) -> npt.NDArray[np.float64]: ...
    def distance_at(self, points: Points) -> npt.NDArray[np.float64]: ...
    def retarget(
        self,
        target: Tuple[float, float],
        target_radius: Optional[float] = None,
        warm: bool = False,
    ) -> "Field": ...

class Controller:
    def __init__(
        self,
        map: MapLike,
        target: Tuple[float, float],
        target_radius: float = 10.0,
        policy: Optional[str] = None,
        directions: Optional[int] = None,
        motion: str = "slide",
        arrival: str = "absorb",
        seed: int = 0,
        speed: float = 1.0,
        budget_ms: Optional[float] = None,
        pde: str = "biharmonic",
        boundary: str = "distance",
        solver: str = "multigrid",
        geodesic_guard: Optional[float] = None,
        threshold: int = 128,
        invert: bool = False,
    ) -> None: ...
    def step(self, positions: Points) -> Tuple[float, float]: ...
    def answer(self, positions: Points) -> dict[str, Any]: ...
    def set_target(self, target: Tuple[float, float]) -> None: ...
    @property
    def target(self) -> Tuple[float, float]: ...
    @property
    def solves(self) -> int: ...

class Simulation:
    def __init__(
        self,
        field: Field,
        positions: Points,
        speed: float = 1.0,
        noise: Optional[float] = None,
        seed: int = 0,
        motion: str = "slide",
        arrival: str = "absorb",
        directions: Optional[int] = None,
        robots: Union[None, str, dict[str, Any]] = None,
    ) -> None: ...
    def step(self, direction: Sequence[float]) -> int: ...
    def image(self) -> npt.NDArray[np.uint8]: ...
    @property
    def positions(self) -> npt.NDArray[np.float64]: ...
    @property
    def arrived(self) -> npt.NDArray[np.bool_]: ...
    @property
    def stuck(self) -> npt.NDArray[np.bool_]: ...
    @property
    def unreachable(self) -> npt.NDArray[np.bool_]: ...
    @property
    def in_target(self) -> npt.NDArray[np.bool_]: ...
    @property
    def remaining(self) -> npt.NDArray[np.float64]: ...
    @property
    def steps(self) -> int: ...
    @property
    def done(self) -> bool: ...
    @property
    def allowed(self) -> npt.NDArray[np.float64]: ...
    @property
    def field(self) -> Field: ...
    def __len__(self) -> int: ...

def run(
    scenario: Union[str, os.PathLike, dict[str, Any]],
    policy: Optional[str] = None,
    noise: Optional[float] = None,
    seed: Optional[int] = None,
    trials: Optional[int] = None,
    preset: Optional[str] = None,
) -> dict[str, Any]: ...
def coils(
    plan: Union[str, os.PathLike, npt.ArrayLike],
    config: Union[None, str, os.PathLike, dict[str, Any]] = None,
) -> npt.NDArray[np.float64]: ...

StepResult = Tuple[
    npt.NDArray[Any],
    npt.NDArray[np.float64],
    npt.NDArray[np.bool_],
    npt.NDArray[np.bool_],
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.uint64],
]

class GatherBatch:
    def __init__(
        self,
        n_envs: int,
        n_robots: int,
        motion: str = "grid",
        arrival: str = "absorb",
        directions: Optional[int] = 8,
        noise: float = 0.0,
        time_penalty: float = 0.001,
        max_steps: int = 2000,
        obs: str = "image",
    ) -> None: ...
    @property
    def n_envs(self) -> int: ...
    @property
    def allowed(self) -> npt.NDArray[np.float64]: ...
    def reset(
        self, i: int, field: Field, seed: int, spawn: Optional[npt.NDArray[np.bool_]] = None
    ) -> npt.NDArray[Any]: ...
    def observation(self, i: int) -> npt.NDArray[Any]: ...
    def progress(self, i: int) -> Tuple[float, float, float, int, bool]: ...
    def positions(self, i: int) -> npt.NDArray[np.float64]: ...
    def render(self, i: int) -> npt.NDArray[np.uint8]: ...
    def step_one(
        self, action: float
    ) -> Tuple[npt.NDArray[Any], float, bool, bool, float, float, float, int]: ...
    def step(
        self, actions: npt.ArrayLike, skip: Optional[Sequence[bool]] = None
    ) -> StepResult: ...
