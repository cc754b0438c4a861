"""servodyn from Python: energy-consistent multibody dynamics with joint friction and
servo-constraint inverse dynamics.

    import servodyn
    s = servodyn.Scenario.load("trajectories/three_bar.toml", set={"joints.joint3.friction.d": 0.0})
    run = s.run()
    run.torques          # numpy array: t at the steps' mid-points, one column per actuator
    run.to_pandas()      # {"states": DataFrame, "energy": ..., "torques": ...} (needs pandas)
    servodyn.animate("out/three_bar", "three_bar.gif")   # a GIF of a run directory

The arrays are the tables of the command line's CSV files (`servodyn run`), column names in
`state_columns`, `energy_columns` and `torque_columns`. Runs release the GIL: threads run
scenarios in parallel.
"""

from ._servodyn import Run, RunError, Scenario, ScenarioError, animate

__all__ = ["Run", "RunError", "Scenario", "ScenarioError", "animate", "compare", "to_pandas"]


def to_pandas(run):
    """The run's tables as pandas DataFrames: {"states", "energy", "torques"} (torques only
    with actuators). pandas is an optional dependency."""
    import pandas as pd

    tables = {
        "states": pd.DataFrame(run.states, columns=run.state_columns),
        "energy": pd.DataFrame(run.energy, columns=run.energy_columns),
    }
    if run.torques is not None:
        tables["torques"] = pd.DataFrame(run.torques, columns=run.torque_columns)
    return tables


Run.to_pandas = to_pandas


def compare(scenario, settings, torque_limits=None):
    """Runs `scenario` once per setting, each a dict of overrides ({"key.path": value}), as
    `servodyn compare --sweep` does: {label: Run}, the label the setting's overrides. A run
    that stops early is kept with its partial result (its `failure` says why)."""
    runs = {}
    for setting in settings:
        label = ", ".join(f"{k}={v}" for k, v in setting.items()) or "base"
        try:
            runs[label] = scenario.with_set(setting).run(torque_limits=torque_limits)
        except RunError as e:
            runs[label] = e.partial
    return runs
