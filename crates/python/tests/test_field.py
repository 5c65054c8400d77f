"""Maps and fields: the arrays are those of `swarmsteer field`, bit for bit."""

import json
import subprocess
import threading

import numpy as np
import pytest

import swarmsteer as ss
from conftest import OBSTACLES, OBSTACLES_TARGET, VESSEL, VESSEL_TARGET


def cli_field(cli, tmp_path, map_path, target, radius, *extra):
    out = tmp_path / "out"
    args = [cli, "field", str(map_path), "--target", f"{target[0]},{target[1]}",
            "--target-radius", str(radius), "--out", str(out), "--json", *extra]
    done = subprocess.run(args, capture_output=True, text=True, check=True)
    report = json.loads(done.stdout)
    arrays = {k: np.load(out / f"{k}.npy") for k in ("phi", "distance", "direction")}
    return report, arrays


def same_bits(a, b):
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.parametrize(
    "kwargs, flags",
    [
        ({}, []),
        ({"pde": "harmonic", "geodesic_guard": 45.0}, ["--pde", "harmonic", "--geodesic-guard", "45"]),
        ({"boundary": "constant", "solver": "direct"}, ["--boundary", "constant", "--solver", "direct"]),
    ],
)
def test_arrays_are_the_cli_npy_files_bit_for_bit(cli, tmp_path, kwargs, flags):
    report, arrays = cli_field(cli, tmp_path, OBSTACLES, OBSTACLES_TARGET, 10, *flags)
    f = ss.Field(str(OBSTACLES), target=OBSTACLES_TARGET, target_radius=10, **kwargs)
    assert same_bits(f.phi, arrays["phi"])
    assert same_bits(f.distance, arrays["distance"])
    assert same_bits(f.direction, arrays["direction"])
    stats = f.stats
    for key in ("nodes", "free_nodes", "unknowns", "fixed_nodes", "target_nodes",
                "unreachable_nodes", "residual", "iterations", "solver", "levels",
                "tolerance", "converged", "pde", "boundary", "target", "target_radius",
                "max_distance_px", "width", "height", "geodesic_guard_deg"):
        assert stats[key] == report[key], key
    assert set(report["timings"]) >= set(stats["timings"])


def test_a_map_array_gives_the_same_field_as_its_file():
    free = ss.load_map(OBSTACLES)
    a = ss.Field(free, target=OBSTACLES_TARGET, target_radius=10)
    b = ss.Field(OBSTACLES, target=OBSTACLES_TARGET, target_radius=10)
    assert same_bits(a.phi, b.phi) and same_bits(a.direction, b.direction)
    assert np.array_equal(a.free, free)


def test_load_map_thresholds_and_inverts(tmp_path):
    free = ss.load_map(OBSTACLES)
    assert free.dtype == np.bool_ and free.shape == (320, 320)
    assert 0 < free.sum() < free.size
    assert np.array_equal(ss.load_map(OBSTACLES, invert=True), ~free)
    csv = tmp_path / "room.csv"
    csv.write_text("1,1,0\n0,1,1\n")
    assert ss.load_map(csv).tolist() == [[True, True, False], [False, True, True]]
    # Every pixel is above luma 0 or not: threshold 255 leaves nothing free.
    assert not ss.load_map(OBSTACLES, threshold=255).any()


def test_directions_are_unit_vectors_and_nan_in_walls():
    f = ss.Field(OBSTACLES, target=OBSTACLES_TARGET, target_radius=10)
    d = f.direction
    free = f.free
    reach = np.isfinite(f.distance)
    norm = np.hypot(d[..., 0], d[..., 1])
    target = reach & (norm == 0)
    assert target.sum() == f.stats["target_nodes"]
    assert np.allclose(norm[reach & ~target], 1.0)
    assert np.isnan(d[~free]).all() and np.isnan(f.phi[~free]).all()


def test_sample_and_distance_at():
    f = ss.Field(OBSTACLES, target=OBSTACLES_TARGET, target_radius=10)
    free = f.free
    ys, xs = np.nonzero(free)
    pts = np.stack([xs[::97], ys[::97]], axis=1).astype(float)
    # At pixel centres the samples are the pixels' own values.
    assert np.array_equal(f.sample(pts), f.direction[ys[::97], xs[::97]], equal_nan=True)
    assert np.array_equal(f.distance_at(pts), f.distance[ys[::97], xs[::97]], equal_nan=True)
    # Geodesic distance is never shorter than the straight line to the target.
    euclid = np.hypot(pts[:, 0] - OBSTACLES_TARGET[0], pts[:, 1] - OBSTACLES_TARGET[1])
    d = f.distance_at(pts)
    # (δ is 0 on the whole target disk, radius 10.)
    assert (d >= euclid - 10 - 1e-9).all()
    # Between pixels: unit vectors; in a wall or off the map: NaN.
    between = f.sample(pts + 0.3)
    ok = np.isfinite(between[:, 0])
    assert ok.mean() > 0.9
    n = np.hypot(between[ok, 0], between[ok, 1])
    assert np.allclose(n[n > 0], 1.0)
    wy, wx = np.nonzero(~free)
    off = np.array([[wx[0], wy[0]], [-5.0, 3.0], [np.nan, 1.0]])
    assert np.isnan(f.sample(off)).all() and np.isnan(f.distance_at(off)).all()
    assert f.distance_at([OBSTACLES_TARGET])[0] == 0.0
    assert f.sample(np.zeros((0, 2))).shape == (0, 2)


def test_retarget_is_a_fresh_solve_on_the_prepared_map():
    f = ss.Field(VESSEL, target=VESSEL_TARGET, target_radius=10)
    phi_before = f.phi
    g = f.retarget((50.0, 50.0) if f.free[50, 50] else (36.0, 91.0), target_radius=4)
    fresh = ss.Field(VESSEL, target=g.target, target_radius=4)
    assert same_bits(g.phi, fresh.phi) and same_bits(g.direction, fresh.direction)
    assert g.stats["timings"]["prepare_s"] == f.stats["timings"]["prepare_s"]
    assert same_bits(f.phi, phi_before) and f.target == VESSEL_TARGET
    assert f.retarget(VESSEL_TARGET).target_radius == 10


def test_a_warm_retarget_is_close_to_a_full_solve():
    f = ss.Field(VESSEL, target=VESSEL_TARGET, target_radius=10)
    new = (50.0, 50.0) if f.free[50, 50] else (36.0, 91.0)
    warm = f.retarget(new, target_radius=4, warm=True)
    full = f.retarget(new, target_radius=4)
    assert warm.target == full.target
    a, b = warm.direction, full.direction
    ok = np.isfinite(a).all(axis=-1) & np.isfinite(b).all(axis=-1)
    ok &= (np.linalg.norm(a, axis=-1) > 0.5) & (np.linalg.norm(b, axis=-1) > 0.5)
    cos = np.clip((a[ok] * b[ok]).sum(axis=-1), -1.0, 1.0)
    assert np.arccos(cos).mean() < 1e-2
    assert warm.stats["iterations"] <= full.stats["iterations"]
    assert same_bits(f.retarget(new, target_radius=4).phi, full.phi), "warm=False is exact"


def test_the_gil_is_released_during_a_solve():
    free = np.ones((512, 512), dtype=bool)
    started, finished = threading.Event(), threading.Event()
    out = {}

    def solve():
        started.set()
        out["field"] = ss.Field(free, target=(10, 10), pde="biharmonic")
        finished.set()

    t = threading.Thread(target=solve)
    t.start()
    started.wait()
    ticks = 0
    while not finished.is_set():
        ticks += 1
    t.join()
    # Holding the GIL, the solve would have kept this loop from running at all.
    assert ticks > 1000, ticks
    assert out["field"].stats["converged"]


def test_threads_solve_the_same_field():
    results = [None] * 4

    def solve(i):
        results[i] = ss.Field(VESSEL, target=VESSEL_TARGET, target_radius=10).phi

    threads = [threading.Thread(target=solve, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(same_bits(r, results[0]) for r in results)
