"""`run` and `coils`: the numbers of `swarmsteer run` and `swarmsteer coils`."""

import concurrent.futures
import json
import pickle
import subprocess

import numpy as np
import pytest

import swarmsteer as ss
from conftest import DATA

SMALL = DATA / "small.toml"
# Wall-clock numbers differ from run to run; everything else must not.
CLOCK = {"wall_time_s", "per_step_ms", "worst_step_ms", "robot_steps_per_s"}


def strip(report):
    if isinstance(report, dict):
        return {k: strip(v) for k, v in report.items() if k not in CLOCK}
    if isinstance(report, list):
        return [strip(v) for v in report]
    return report


def cli_json(cli, *args):
    done = subprocess.run([cli, *map(str, args), "--json"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_run_gives_the_cli_report(cli):
    ours = ss.run(SMALL)
    theirs = cli_json(cli, "run", SMALL)
    assert strip(ours) == strip(theirs)
    assert ours["reached"] > 0 and ours["policy"] == "critical"
    assert ours["coils"]["steps"] == ours["steps"]


def test_overrides_are_the_cli_flags(cli):
    ours = ss.run(SMALL, policy="mean-shift", noise=0.3, seed=2)
    theirs = cli_json(cli, "run", SMALL, "--policy", "mean-shift", "--noise", "0.3",
                      "--seed", "2")
    assert strip(ours) == strip(theirs)
    assert (ours["policy"], ours["noise"], ours["seed"]) == ("mean-shift", 0.3, 2)
    preset = ss.run(SMALL, preset="paper-rig", seed=1)
    assert preset["robots"]["stick_wall"] > 0
    assert strip(preset) == strip(cli_json(cli, "run", SMALL, "--preset", "paper-rig",
                                           "--seed", "1"))


def test_trials_are_the_cli_trials(cli):
    ours = ss.run(SMALL, trials=3, noise=0.5)
    theirs = cli_json(cli, "run", SMALL, "--trials", "3", "--noise", "0.5")
    assert strip(ours) == strip(theirs)
    assert [t["seed"] for t in ours["per_trial"]] == [t["seed"] for t in theirs["per_trial"]]
    assert len({t["seed"] for t in ours["per_trial"]}) == 3


def test_a_dict_scenario_is_the_same_as_its_file():
    scenario = {
        "map": str(DATA / "obstacles.png"),
        "target": [290, 160],
        "target_radius": 10,
        "max_steps": 400,
        "spawn": {"regions": [[5, 5, 70, 315]], "count": 30, "seed": 3},
    }
    a = ss.run(scenario, policy="mean-shift")
    b = ss.run(dict(scenario), policy="mean-shift")
    assert strip(a) == strip(b) and a["agents"] == 30
    moved = ss.run({**scenario, "target": [200, 160]}, policy="mean-shift")
    assert strip(moved) != strip(a)


def test_run_is_deterministic_from_many_threads():
    with concurrent.futures.ThreadPoolExecutor(3) as pool:
        reports = list(pool.map(lambda s: strip(ss.run(SMALL, seed=s, noise=0.2)), [1, 2, 1]))
    assert reports[0] == reports[2] and reports[0] != reports[1]
    # The function itself travels to other processes (Dask, Ray, multiprocessing).
    assert pickle.loads(pickle.dumps(ss.run)) is ss.run


@pytest.mark.parametrize(
    "call, error, words",
    [
        (lambda: ss.run(DATA / "missing.toml"), FileNotFoundError, "missing.toml"),
        (lambda: ss.run({"map": "m.png", "target": [1, 2]}), ValueError, "spawn"),
        (lambda: ss.run(SMALL, policy="teleport"), ValueError, "teleport"),
        (lambda: ss.run(SMALL, noise=-1.0), ValueError, "noise"),
        (lambda: ss.run(SMALL, trials=0), ValueError, "trials"),
        (lambda: ss.run(SMALL, preset="nope"), ValueError, "nope"),
        (lambda: ss.run(42), TypeError, "scenario"),
        (lambda: ss.coils(np.array([[0.6, 0.6]])), ValueError, "step 0"),
        (lambda: ss.coils(np.zeros((0, 2))), ValueError, "no steps"),
        (lambda: ss.coils(np.ones((3, 3))), ValueError, "(N, 2)"),
        (lambda: ss.coils([[1.0, 0.0]], config={"amplitude_mt": "x"}), ValueError,
         "amplitude_mt"),
        (lambda: ss.coils([[1.0, 0.0]], config={"amplitude_mt": 20.0}), ValueError,
         "max_mt"),
        (lambda: ss.coils(DATA / "none.csv"), FileNotFoundError, "none.csv"),
    ],
)
def test_bad_input_raises_with_the_cli_message(call, error, words):
    with pytest.raises(error, match=None) as e:
        call()
    assert words in str(e.value), str(e.value)


def plan_csv(path, plan):
    rows = ["step,angle_rad,ux,uy"]
    for k, (ux, uy) in enumerate(plan):
        angle = float(np.arctan2(uy, ux)) if (ux, uy) != (0.0, 0.0) else 0.0
        rows.append(f"{k},{angle!r},{float(ux)!r},{float(uy)!r}")
    path.write_text("\n".join(rows) + "\n")


def test_coils_are_the_cli_coil_file(cli, tmp_path):
    t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    plan = np.stack([np.cos(t), np.sin(t)], axis=1)
    plan[7] = 0.0
    plan_csv(tmp_path / "plan.csv", plan)
    for config in (None, DATA / "rig.toml"):
        out = tmp_path / "coils.csv"
        extra = [] if config is None else ["--config", str(config)]
        subprocess.run([cli, "coils", str(tmp_path / "plan.csv"), "--out", str(out),
                        "--force", *extra], check=True, capture_output=True)
        theirs = np.loadtxt(out, delimiter=",", skiprows=1)
        ours = ss.coils(plan, config=config)
        assert ours.shape == theirs.shape == (40, 7)
        assert np.allclose(ours, theirs, atol=5e-7)
        assert np.array_equal(ss.coils(tmp_path / "plan.csv", config=config), ours)
    assert np.all(ss.coils(plan)[7, 1:] == 0.0), "a zero step is no field"
    as_dict = ss.coils(plan, config={"amplitude_mt": 2.0, "max_mt": 5.0,
                                     "resolution_mt": 0.05, "mapping": {"flip_y": True},
                                     "calibration": {"mt_per_a": [0.8, 0.8, 0.6]}})
    assert np.array_equal(as_dict, ss.coils(plan, config=DATA / "rig.toml"))
