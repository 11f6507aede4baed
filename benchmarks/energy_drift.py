"""Energy of the passive, undamped arms-and-wheel under semi-implicit Euler: drift, not just noise.

python benchmarks/energy_drift.py [--dt S] [--duration S] [--scheme imex]

Controller off, grip and column damping zero, the wheel turned 0.05 rad at rest (the set-up of
tests/test_dynamics.py::test_passive_energy_conserved_and_converges). Symplectic Euler conserves
a modified energy exactly only for separable Hamiltonians; with a configuration-dependent M(q)
the scheme is not symplectic in these coordinates and E drifts at first order in dt.
"""

from __future__ import annotations

import argparse

import numpy as np
from _common import header

from humads_pin.blocks.planner import PostureTable
from humads_pin.blocks.plant import ArmWheelPlant, ColumnParams, GripParams, load_model


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--scheme", default="imex")
    args = ap.parse_args()
    header(f"passive energy, dt = {args.dt:g} s, {args.duration:g} s, {args.scheme} grips")
    model = load_model()
    table = PostureTable(ArmWheelPlant(model))
    plant = ArmWheelPlant(
        model,
        grip=GripParams(5000.0, 0.0),
        column=ColumnParams(7.5, 0.0),
        dt_s=args.dt,
        grip_scheme=args.scheme,
    )
    plant.set_state(np.r_[table.q_nominal, 0.05])
    e0 = plant.energy_j()["total"]
    zero = np.zeros(plant.n_arm)
    n = round(args.duration / args.dt)
    every = max(1, round(0.01 / args.dt))
    t, e, ke = [], [], []
    for i in range(1, n + 1):
        plant.compute()
        plant.advance(zero)
        if i % every == 0:
            en = plant.energy_j()
            t.append(i * args.dt)
            e.append(en["total"] - e0)
            ke.append(en["kinetic"])
    t_a, e_a = np.array(t), np.array(e)
    slope = np.polyfit(t_a, e_a, 1)[0]
    last = e_a[t_a > 0.9 * args.duration].mean()
    print(f"E0 = {e0:.4f} J, largest kinetic energy {max(ke):.3f} J")
    for frac in (0.1, 0.25, 0.5, 1.0):
        sel = e_a[t_a <= frac * args.duration]
        print(f"  to t = {frac * args.duration:5.1f} s: worst |E - E0| = {np.abs(sel).max():.4f} J")
    print(
        f"mean E - E0 over the last 10 %: {last:+.4f} J = {100 * last / abs(e0):+.2f} % of |E0| "
        f"= {100 * last / max(ke):+.2f} % of the largest kinetic energy; "
        f"linear trend {slope * 1e3:+.3f} mJ/s"
    )


if __name__ == "__main__":
    main()
