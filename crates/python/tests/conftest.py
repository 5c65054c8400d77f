"""Shared fixtures: the small maps in tests/data and the `swarmsteer` binary."""

import os
import pathlib
import shutil

import pytest

DATA = pathlib.Path(__file__).parent / "data"
REPO = pathlib.Path(__file__).resolve().parents[3]

# The 320×320 map of the obstacles example, its target and radius.
OBSTACLES = DATA / "obstacles.png"
OBSTACLES_TARGET = (290.0, 160.0)
# The 100×100 vessel tree of the gathering examples.
VESSEL = DATA / "vessel-100.png"
VESSEL_TARGET = (36.0, 91.0)


@pytest.fixture(scope="session")
def cli():
    """The `swarmsteer` binary: $SWARMSTEER_BIN, else the workspace's build."""
    given = os.environ.get("SWARMSTEER_BIN")
    if given:
        if not os.access(given, os.X_OK):
            pytest.fail(f"SWARMSTEER_BIN={given} is not an executable")
        return given
    for profile in ("release", "debug"):
        p = REPO / "target" / profile / "swarmsteer"
        if p.is_file():
            return str(p)
    found = shutil.which("swarmsteer")
    if found:
        return found
    pytest.skip("no swarmsteer binary: build it (cargo build --release) or set SWARMSTEER_BIN")
