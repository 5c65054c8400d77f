"""Bad input raises ValueError (files: OSError) with the library's message."""

import numpy as np
import pytest

import swarmsteer as ss
from conftest import VESSEL, VESSEL_TARGET


@pytest.fixture(scope="module")
def field():
    return ss.Field(VESSEL, target=VESSEL_TARGET, target_radius=10)


def wall_pixel(f):
    ys, xs = np.nonzero(~f.free)
    return float(xs[0]), float(ys[0])


def test_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.png"):
        ss.load_map(tmp_path / "missing.png")
    with pytest.raises(IsADirectoryError, match="is a folder"):
        ss.load_map(tmp_path)
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"not an image at all")
    with pytest.raises(ValueError, match="junk.png"):
        ss.Field(junk, target=(1, 1))
    bad = tmp_path / "bad.csv"
    bad.write_text("1,1\n1,2\n")
    with pytest.raises(ValueError, match="line 2, column 3"):
        ss.load_map(bad)
    with pytest.raises(OSError):
        ss.Controller(tmp_path / "missing.png", target=(1, 1))


def test_field_arguments(field):
    with pytest.raises(ValueError, match="outside"):
        ss.Field(VESSEL, target=(500, 5))
    with pytest.raises(ValueError, match="obstacle"):
        ss.Field(VESSEL, target=wall_pixel(field))
    with pytest.raises(ValueError, match="target_radius"):
        ss.Field(VESSEL, target=VESSEL_TARGET, target_radius=-1)
    with pytest.raises(ValueError, match="unknown pde 'laplace'"):
        ss.Field(VESSEL, target=VESSEL_TARGET, pde="laplace")
    with pytest.raises(ValueError, match="boundary"):
        ss.Field(VESSEL, target=VESSEL_TARGET, boundary="zero")
    with pytest.raises(ValueError, match="geodesic_guard"):
        ss.Field(VESSEL, target=VESSEL_TARGET, geodesic_guard=120)
    with pytest.raises(ValueError, match="tolerance"):
        ss.Field(VESSEL, target=VESSEL_TARGET, tolerance=2.0)
    with pytest.raises(ValueError, match="target"):
        ss.Field(VESSEL, target=(np.nan, 3))
    with pytest.raises(ValueError, match="dtype bool"):
        ss.Field(np.ones((5, 5), dtype=np.uint8), target=(1, 1))
    with pytest.raises(ValueError, match="two dimensions"):
        ss.Field(np.ones((5, 5, 2), dtype=bool), target=(1, 1))
    with pytest.raises(ValueError, match="no free"):
        ss.Field(np.zeros((5, 5), dtype=bool), target=(1, 1))
    with pytest.raises(TypeError):
        ss.Field(42, target=(1, 1))
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        field.sample(np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        field.distance_at([1.0, 2.0])
    with pytest.raises(ValueError, match="obstacle"):
        field.retarget(wall_pixel(field))


def test_controller_arguments():
    with pytest.raises(ValueError, match="unknown policy|policy"):
        ss.Controller(VESSEL, VESSEL_TARGET, policy="teleport")
    with pytest.raises(ValueError, match="budget"):
        ss.Controller(VESSEL, VESSEL_TARGET, budget_ms=0)
    with pytest.raises(ValueError, match="directions"):
        ss.Controller(VESSEL, VESSEL_TARGET, directions=1)
    with pytest.raises(ValueError, match="motion"):
        ss.Controller(VESSEL, VESSEL_TARGET, motion="fly")
    with pytest.raises(ValueError, match="arrival"):
        ss.Controller(VESSEL, VESSEL_TARGET, arrival="bounce")
    ctl = ss.Controller(VESSEL, VESSEL_TARGET, policy="farthest")
    with pytest.raises(ValueError, match="finite"):
        ctl.step([[np.inf, 3.0]])
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        ctl.step([[1.0, 2.0, 3.0]])
    with pytest.raises(ValueError, match="outside"):
        ctl.set_target((1000.0, 1.0))


def test_simulation_arguments(field):
    ys, xs = np.nonzero(np.isfinite(field.distance))
    ok = np.array([[xs[0], ys[0]]], dtype=float)
    with pytest.raises(ValueError, match="robot 1"):
        ss.Simulation(field, np.vstack([ok, [wall_pixel(field)]]))
    with pytest.raises(ValueError, match="no robots|robot"):
        ss.Simulation(field, np.zeros((0, 2)))
    with pytest.raises(ValueError, match="speed"):
        ss.Simulation(field, ok, speed=0.0)
    with pytest.raises(ValueError, match="speed"):
        ss.Simulation(field, ok, motion="grid", speed=2.0)
    with pytest.raises(ValueError, match="noise"):
        ss.Simulation(field, ok, motion="grid", noise=0.5)
    with pytest.raises(ValueError, match="directions"):
        ss.Simulation(field, ok, motion="grid", directions=6)
    with pytest.raises(ValueError, match="paper-rig"):
        ss.Simulation(field, ok, robots="lab-rig")
    with pytest.raises(ValueError, match="robots"):
        ss.Simulation(field, ok, robots={"spead_cv": 0.1})
    with pytest.raises(ValueError, match="stick_wall"):
        ss.Simulation(field, ok, robots={"stick_wall": 2.0})
    sim = ss.Simulation(field, ok)
    with pytest.raises(ValueError, match="pair"):
        sim.step((1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="finite"):
        sim.step((np.nan, 0.0))

