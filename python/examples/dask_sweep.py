"""A sweep of the three-bar linkage's passive-joint friction and servo point over a grid,
distributed with Dask: each task loads the scenario, runs it and returns its peak torques;
the client gathers a pandas table. A LocalCluster by default; the same code runs on a cluster
given its scheduler address:

    python examples/dask_sweep.py                      # LocalCluster on this machine
    python examples/dask_sweep.py tcp://scheduler:8786 # an existing cluster
"""

import itertools
import pathlib
import sys

import pandas as pd

import servodyn

SCENARIO = str(pathlib.Path(__file__).resolve().parents[2] / "trajectories" / "three_bar.toml")


def peaks(d3, point_y):
    """One grid point: the peak |τ| of each actuator (NaN where the run stops early)."""
    s = servodyn.Scenario.load(SCENARIO, set={"joints.joint3.friction.d": d3, "servos.com3.point": [0.0, point_y]})
    try:
        run = s.run()
        failed = ""
    except servodyn.RunError as e:
        run, failed = e.partial, str(e).splitlines()[0]
    row = {"d3": d3, "point_y": point_y, "failed": failed}
    for name, a in run.summary["actuators"].items():
        row[f"{name}_peak"] = a["peak"] if not failed else float("nan")
    return row


def grid(dampings, points):
    return list(itertools.product(dampings, points))


def sweep(client, dampings, points):
    """The grid's rows computed on the Dask `client`, as a DataFrame in grid order."""
    futures = [client.submit(peaks, d, p, pure=False) for d, p in grid(dampings, points)]
    return pd.DataFrame(client.gather(futures))


def serial(dampings, points):
    return pd.DataFrame([peaks(d, p) for d, p in grid(dampings, points)])


def main(address=None, dampings=(0.0, 1000.0, 3000.0), points=(-0.5, 0.0, 0.5)):
    from dask.distributed import Client, LocalCluster

    if address is None:
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, Client(cluster) as client:
            return sweep(client, dampings, points)
    with Client(address) as client:
        return sweep(client, dampings, points)


if __name__ == "__main__":
    table = main(sys.argv[1] if len(sys.argv) > 1 else None)
    print(table.to_string(index=False))
