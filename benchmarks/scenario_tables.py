"""Regenerate docs/validation.md section 4's tables and docs/figures/yielding_vs_eq9.png.

Run from the repository root: ``python benchmarks/scenario_tables.py`` (about a minute on one
core). Prints the Markdown tables; writes the figure.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from humads_pin.analysis.score import score_run
from humads_pin.experiments.study import run
from humads_pin.scenario.scenario import load_scenario
from humads_pin.sim.models import Models

KEYS = (
    "peak_lateral_error_m",
    "peak_right_hand_force_n",
    "peak_sensor_torque_nm",
    "peak_driver_torque_nm",
    "right_shoulder_control_load_nms",
    "right_elbow_control_load_nms",
    "peak_ads_torque_nm",
)


def dlc_table() -> list[str]:
    sc = load_scenario("iso3888_1")
    models = Models(sc)
    lines = [
        "| speed [km/h] | condition | mode | cones touched | min cone margin [m] | "
        "min corridor margin [m] | gate 1 / 3 / 5 margin [m] | passed |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for kmh in (40, 60, 80):
        s = dataclasses.replace(sc, road=dataclasses.replace(sc.road, speed_mps=kmh / 3.6))
        for c in ("mc", "no_conflict", "conflict1"):
            for mode in ("tense", "relaxed"):
                score = score_run(run(c, mode, s, models=models))
                cr = score["criteria"]
                gates = " / ".join(f"{cr[f'gate{k}_margin_m']['value']:.2f}" for k in (1, 2, 3))
                lines.append(
                    f"| {kmh} | {c} | {mode} | {int(cr['cones_touched']['value'])} | "
                    f"{cr['min_cone_margin_m']['value']:.2f} | "
                    f"{cr['min_corridor_margin_m']['value']:.2f} | {gates} | "
                    f"{'yes' if score['passed'] else 'no'} |"
                )
    return lines


def assist_rows() -> list[dict]:
    rows = []
    for name, conds in (("overtake", ("no_conflict", "conflict1")), ("iso3888_1", ("conflict1",))):
        base = load_scenario(name)
        models = Models(base)
        for c in conds:
            for mode in ("tense", "relaxed"):
                for assist in ("paper", "yielding"):
                    s = dataclasses.replace(
                        base, ads=dataclasses.replace(base.ads, controller=assist)
                    )
                    r = run(c, mode, s, models=models)
                    row = {"case": (name, c, mode), "assist": assist}
                    row.update({k: r.metrics[k] for k in KEYS})
                    if name == "iso3888_1":
                        row["cones"] = score_run(r)["criteria"]["cones_touched"]["value"]
                    rows.append(row)
    return rows


def figure(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    cases = [r["case"] for r in rows if r["assist"] == "paper"]
    by = {(r["case"], r["assist"]): r for r in rows}
    metrics = (
        ("peak_lateral_error_m", "peak lateral error [m]"),
        ("peak_right_hand_force_n", "peak right-hand force [N]"),
        ("peak_sensor_torque_nm", "peak column (sensor) torque [N m]"),
        ("right_shoulder_control_load_nms", "right-shoulder control load [N m s]"),
    )
    fig, axes = plt.subplots(1, 4, figsize=(15, 4.2))
    x, w = np.arange(len(cases)), 0.38
    labels = [
        f"{'DLC' if s == 'iso3888_1' else 'OT'} {'NC' if c == 'no_conflict' else 'C-I'}\n{m}"
        for s, c, m in cases
    ]
    for ax, (k, lab) in zip(axes, metrics, strict=True):
        ax.bar(x - w / 2, [by[c, "paper"][k] for c in cases], w, label="eq. 9 (paper ADS)",
               color="tab:red")  # fmt: skip
        ax.bar(x + w / 2, [by[c, "yielding"][k] for c in cases], w, label="yielding assist",
               color="tab:blue")  # fmt: skip
        ax.set_xticks(x)
        ax.set_xticklabels(labels, fontsize=6.5)
        ax.set_ylabel(lab, fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(
        "Yielding assist vs eq. 9, paper driver parameters. OT: overtaking; DLC: ISO 3888-1 at "
        "80 km/h; NC: No Conflict; C-I: Conflict-I"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    print("\n".join(dlc_table()))
    rows = assist_rows()
    print()
    print(
        "| case | assist | peak lat. err. [m] | peak R-hand force [N] | peak column torque "
        "[N m] | peak T_hm [N m] | R-shoulder load [N m s] | R-elbow load [N m s] | "
        "peak T_ADS [N m] | cones |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        cones = int(r["cones"]) if "cones" in r else "-"
        print(
            f"| {' '.join(r['case'])} | {'eq. 9' if r['assist'] == 'paper' else 'yielding'} | "
            f"{r['peak_lateral_error_m']:.3f} | {r['peak_right_hand_force_n']:.1f} | "
            f"{r['peak_sensor_torque_nm']:.2f} | {r['peak_driver_torque_nm']:.2f} | "
            f"{r['right_shoulder_control_load_nms']:.1f} | "
            f"{r['right_elbow_control_load_nms']:.1f} | {r['peak_ads_torque_nm']:.2f} | {cones} |"
        )
    figure(rows, Path("docs/figures/yielding_vs_eq9.png"))


if __name__ == "__main__":
    main()
