"""The paper's comparison (Uhlar & Betsch, Figs. 7-8): the three-bar linkage's actuator
torques without friction (d = 0) and with d = 3000 N m s/rad, as a notebook would do it:
load, run both settings, plot with matplotlib.

    python examples/paper_comparison.py [out.png]
"""

import pathlib
import sys

import servodyn

ROOT = pathlib.Path(__file__).resolve().parents[2]


def runs():
    base = servodyn.Scenario.load(str(ROOT / "trajectories" / "three_bar.toml"))
    joints = ["joint1", "joint2", "joint3"]
    return {
        f"d = {d:g}": base.with_set({f"joints.{j}.friction.d": d for j in joints}).run()
        for d in (0.0, 3000.0)
    }


def main(out="three_bar_torques_python.png"):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    results = runs()
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for label, run in results.items():
        t = run.torques[:, 0]
        for ax, j in zip(axes, (1, 2)):
            ax.plot(t, run.torques[:, j], label=label)
            ax.set_ylabel(f"{run.torque_columns[j]} [N m]")
    axes[0].legend()
    axes[1].set_xlabel("t [s]")
    fig.suptitle("Three-bar linkage: actuator torques (paper Figs. 7 and 8)")
    fig.savefig(out, dpi=100)
    for label, run in results.items():
        print(label, {k: round(v["peak"], 1) for k, v in run.summary["actuators"].items()})


if __name__ == "__main__":
    main(*sys.argv[1:])
