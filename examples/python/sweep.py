"""A parameter study on a Dask cluster: policies × noise × seeds through `ss.run`.

    python examples/python/sweep.py [--workers 2] [--seeds 3] [--scheduler ADDRESS]

Each run is one `ss.run` call (a scenario path and overrides in, the `report.json`
dict out): picklable, thread-safe and seed-deterministic, so Dask can send it to
any worker and the table is the same on one laptop or a cluster. Without
`--scheduler` a `LocalCluster` is started here; with the address of a running
scheduler (`dask scheduler` + `dask worker ADDRESS` on each machine, every one
with `pip install ./crates/python` and the scenario files at the same path) the
same code runs there.

With Ray instead of Dask the loop is the same:

    import ray
    ray.init()
    remote_run = ray.remote(ss.run)
    reports = ray.get([remote_run.remote(str(SCENARIO), policy=p, noise=n, seed=s)
                       for p, n, s in grid])
"""

import argparse
import itertools
import pathlib

import pandas as pd
from dask.distributed import Client, LocalCluster

import swarmsteer as ss

DATA = pathlib.Path(__file__).resolve().parents[2] / "crates" / "python" / "tests" / "data"
SCENARIO = DATA / "small.toml"
COLUMNS = ["policy", "noise", "seed", "reached_fraction", "steps_to_90", "steps_to_100",
           "ratio_to_lower_bound"]


def sweep(client, policies, noises, seeds, scenario=SCENARIO):
    """Map `ss.run` over the grid on `client` and collect the reports as a table."""
    grid = list(itertools.product(policies, noises, seeds))
    futures = [client.submit(ss.run, str(scenario), policy=p, noise=n, seed=s, pure=False)
               for p, n, s in grid]
    reports = client.gather(futures)
    return pd.DataFrame(reports)[COLUMNS].sort_values(["policy", "noise", "seed"],
                                                      ignore_index=True)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--scheduler", help="address of a running Dask scheduler")
    a = p.parse_args()
    if a.scheduler:
        client = Client(a.scheduler)
    else:
        cluster = LocalCluster(n_workers=a.workers, threads_per_worker=1,
                               dashboard_address=None)
        client = Client(cluster)
    with client:
        table = sweep(client, ["critical", "mean-shift"], [0.0, 0.5], range(a.seeds))
    print(table.to_string(index=False))
    print()
    print(table.groupby(["policy", "noise"])[["reached_fraction", "steps_to_100"]].mean())


if __name__ == "__main__":
    main()
