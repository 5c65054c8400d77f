"""A sweep on a local Dask cluster gives the same table as the runs done here."""

import pathlib
import sys

import pytest

import swarmsteer as ss
from conftest import DATA, REPO

distributed = pytest.importorskip("dask.distributed")
sys.path.insert(0, str(REPO / "examples" / "python"))
import sweep  # noqa: E402  (examples/python/sweep.py)


def test_a_dask_sweep_is_the_same_as_local_runs():
    scenario = DATA / "small.toml"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            table = sweep.sweep(client, ["critical", "mean-shift"], [0.0, 0.4], [0, 1],
                                scenario=scenario)
    assert len(table) == 8
    for row in table.itertuples():
        here = ss.run(scenario, policy=row.policy, noise=row.noise, seed=row.seed)
        assert here["reached_fraction"] == row.reached_fraction
        assert here["steps_to_90"] == (None if row.steps_to_90 != row.steps_to_90
                                       else row.steps_to_90)
    # Noise-free runs do not depend on the seed; noisy ones do.
    calm = table[(table.noise == 0.0) & (table.policy == "critical")]
    assert calm.reached_fraction.nunique() == 1
    assert pathlib.Path(sweep.__file__).name == "sweep.py"
