#!/usr/bin/env python3
"""servodyn's bench chain beside MuJoCo, timed in one run, with the ratios.

The chain (src/bench.rs): N uniform bars (1 m, 1 kg, 0.05 m wide) hinged at their ends, the
first to the ground at the origin, gravity 9.81 m/s² along −y, no friction, at rest, straight,
45° from the downward vertical; Δt = 1e-3 s, 1000 steps. Here it is rebuilt in MuJoCo as a
hinge chain about z (capsule geoms, contacts off, energy computed at every step as
servodyn does) and run with `implicitfast` and `RK4` through MuJoCo's C
rollout loop; servodyn is timed by `servodyn bench` (each size in its own process). Every time
is the best of --repeat runs; the ratios divide servodyn's time per step by the peer's, taken
in the same run (these shared machines vary by ±30 % from run to run).

Set-up: pip install mujoco. Usage (from the repository root, after cargo build --release):
    python3 benches/peers.py [--N 3 10 30 100] [--repeat 3] [--servodyn target/release/servodyn]
"""
import argparse
import subprocess
import time

import numpy as np
import mujoco
from mujoco import rollout


def chain_xml(n, dt, integrator):
    """The bench chain as MJCF: link k hangs from the end of link k − 1, its centre of mass
    half-way along its local x axis, rotary inertia M (L² + w²) / 12 about z."""
    mass, length, width = 1.0, 1.0, 0.05
    izz = mass * (length**2 + width**2) / 12.0
    ixx = mass * (2 * width**2) / 12.0
    lines = [
        '<mujoco model="bench_chain">',
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
        f'  <option timestep="{dt!r}" integrator="{integrator}" gravity="0 -9.81 0">',
        # Energy on: servodyn computes T and V at every step too (its energy balance).
        '    <flag contact="disable" energy="enable"/>',
        "  </option>",
        "  <worldbody>",
    ]
    indent = "    "
    for k in range(n):
        pos = "0 0 0" if k == 0 else f"{length!r} 0 0"
        lines.append(f'{indent}<body name="b{k + 1}" pos="{pos}">')
        lines.append(f'{indent}  <joint name="j{k + 1}" type="hinge" axis="0 0 1"/>')
        lines.append(
            f'{indent}  <inertial pos="{length / 2!r} 0 0" mass="{mass!r}" '
            f'diaginertia="{ixx!r} {izz!r} {izz!r}"/>'
        )
        lines.append(
            f'{indent}  <geom type="capsule" fromto="0 0 0 {length!r} 0 0" size="{width / 2!r}" '
            'contype="0" conaffinity="0"/>'
        )
        indent += "  "
    for _ in range(n):
        indent = indent[:-2]
        lines.append(f"{indent}</body>")
    lines += ["  </worldbody>", "</mujoco>"]
    return "\n".join(lines)


def mujoco_us(n, integrator, steps, repeat):
    """MuJoCo's best time per step [µs] over `steps` steps from the bench chain's start."""
    model = mujoco.MjModel.from_xml_string(chain_xml(n, 1e-3, integrator))
    data = mujoco.MjData(model)
    # Straight, the first link 45° below the horizontal = 45° from the downward vertical.
    data.qpos[:] = np.r_[-np.pi / 4, np.zeros(n - 1)]
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    out = np.zeros((1, steps, state.size))
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        rollout.rollout(model, data, state[None, :], nstep=steps, state=out)
        best = min(best, time.perf_counter() - t0)
    return 1e6 * best / steps


def servodyn_us(binary, sizes, repeat):
    """servodyn's time per step [µs] by N: the best over `repeat` runs of `servodyn bench`
    (which itself keeps the best of several runs of each size)."""
    best = {}
    for _ in range(repeat):
        text = subprocess.run(
            [binary, "bench", "--sizes", ",".join(map(str, sizes))],
            check=True,
            capture_output=True,
            text=True,
        ).stdout
        for line in text.splitlines():
            if line.startswith("chain N = "):
                fields = line.split()
                n, us = int(fields[3]), float(fields[6])
                best[n] = min(best.get(n, np.inf), us)
    return best


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, nargs="+", default=[3, 10, 30, 100])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--servodyn", default="target/release/servodyn")
    a = ap.parse_args()
    ours = servodyn_us(a.servodyn, a.N, a.repeat)
    print(f"mujoco {mujoco.__version__}; µs per step, best of {a.repeat}; ratio = servodyn / peer")
    print(f"{'N':>5} {'servodyn':>10} {'implicitfast':>13} {'RK4':>9} {'ratio impl.':>12} {'ratio RK4':>10}")
    for n in a.N:
        implicit = mujoco_us(n, "implicitfast", 1000, a.repeat)
        rk4 = mujoco_us(n, "RK4", 1000, a.repeat)
        s = ours[n]
        print(f"{n:>5} {s:>10.2f} {implicit:>13.2f} {rk4:>9.2f} {s / implicit:>12.2f} {s / rk4:>10.2f}", flush=True)


if __name__ == "__main__":
    main()
