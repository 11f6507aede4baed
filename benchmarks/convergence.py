"""Convergence study: every metric of the 9-run study at the default step vs one tenth of it.

    python benchmarks/convergence.py [--factor 10]

Both the physics step and the outer-loop step are divided by the factor (outer_every kept).
Prints the relative difference of each metric; the default must stay within 1 %.
"""

from __future__ import annotations

import argparse
import dataclasses

from _common import header

from humads_pin.experiments.study import plan_runs, run_study
from humads_pin.scenario.scenario import load_scenario

KEYS = (
    "peak_lateral_error_m",
    "peak_driver_torque_nm",
    "peak_ads_torque_nm",
    "peak_right_hand_force_n",
    "right_shoulder_control_stress_nm",
    "right_shoulder_control_load_nms",
    "right_elbow_control_stress_nm",
    "right_elbow_control_load_nms",
    "right_shoulder_actuation_effort_nms",
)
SHORT = (
    "lat err",
    "T_hm",
    "T_ADS",
    "F_hand",
    "sh stress",
    "sh load",
    "el stress",
    "el load",
    "sh effort",
)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--factor", type=int, default=10)
    args = ap.parse_args()
    base = load_scenario()
    sim = base.simulation
    fine = dataclasses.replace(
        base, simulation=dataclasses.replace(sim, dt_s=sim.dt_s / args.factor)
    )
    header(
        f"convergence: dt = {sim.dt_s * 1e3:g} ms (outer {sim.dt_s * sim.outer_every * 1e3:g}"
        f" ms) vs dt/{args.factor}"
    )
    pairs = plan_runs(
        ["mc", "no_conflict", "conflict1", "conflict2", "ads_only"], ["tense", "relaxed"]
    )
    coarse_runs = run_study(base, pairs, progress=False)
    fine_runs = run_study(fine, pairs, progress=False)
    print("relative difference default vs fine [%]; n/a where the metric is undefined or zero")
    print(f"{'run':22s} " + " ".join(f"{s:>9s}" for s in SHORT))
    worst = 0.0
    for c, f in zip(coarse_runs, fine_runs, strict=True):
        cells = []
        for k in KEYS:
            a, b = c.metrics[k], f.metrics[k]
            if b != b or b == 0:  # NaN or zero
                cells.append(f"{'n/a':>9s}")
                continue
            rel = 100.0 * (a - b) / b
            worst = max(worst, abs(rel))
            cells.append(f"{rel:+9.3f}")
        print(f"{c.condition + ' ' + c.mode:22s} " + " ".join(cells))
    print(f"worst |difference|: {worst:.3f} %")


if __name__ == "__main__":
    main()
