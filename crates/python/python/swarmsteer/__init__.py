"""swarmsteer: steer a micro-robot swarm with one global actuating field.

The Python face of the swarmsteer Rust crates (no second implementation):

* :func:`load_map` — a map file as a bool array (H, W), True = free;
* :class:`Field` — the governing field of a map for one target: ``phi``,
  ``distance``, ``direction`` (the arrays of ``swarmsteer field``), ``stats``,
  ``sample``, ``distance_at``, ``retarget``;
* :class:`Controller` — the closed loop of ``swarmsteer control``: observed
  positions in, one common direction out;
* :class:`Simulation` — a swarm moved step by step as ``swarmsteer run`` moves it;
* :func:`run` — ``swarmsteer run`` as a function: a scenario (path or dict) in,
  ``report.json`` (or the ``trials.json`` summary) out, as a dict;
* :func:`coils` — ``swarmsteer coils``: a plan in, the coil commands out;
* :mod:`swarmsteer.envs` — the Gymnasium environment ``swarmsteer/Gather-v0``.

Coordinates everywhere: x = column, y = row, pixel centres at integer
coordinates, origin at the top-left pixel; angles are ``atan2(uy, ux)`` with
y down. Bad input raises ValueError, unreadable files OSError.
"""

from ._swarmsteer import (
    POLICIES,
    PRESETS,
    Controller,
    Field,
    GatherBatch,
    Simulation,
    __version__,
    coils,
    load_map,
    run,
)

__all__ = [
    "POLICIES",
    "PRESETS",
    "Controller",
    "Field",
    "GatherBatch",
    "Simulation",
    "__version__",
    "coils",
    "load_map",
    "run",
]
