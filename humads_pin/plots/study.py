"""Figures of the overtaking study, after the paper's Figs. 7-13."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from humads_pin.analysis.metrics import NOT_PAPER_SCENARIO, PAPER_TABLE3, uses_paper_scenario
from humads_pin.core.figures import pyplot
from humads_pin.scenario.conditions import CONDITIONS
from humads_pin.sim.result import RunResult

COLOURS = {
    "mc": "tab:gray",
    "no_conflict": "tab:green",
    "conflict1": "tab:red",
    "conflict2": "tab:orange",
    "ads_only": "tab:blue",
}
MODES = ("tense", "relaxed")


def _driver_modes(runs: Sequence[RunResult]) -> list[str]:
    """The driver modes of the hands-on runs: the paper's first, then a scenario's own."""
    seen = [r.mode for r in runs if r.hands_on]
    return [m for m in MODES if m in seen] + sorted({m for m in seen if m not in MODES})


def _by_mode(runs: Sequence[RunResult], mode: str) -> list[RunResult]:
    return [r for r in runs if r.mode == mode]


def _window(ax, run: RunResult) -> None:
    ax.axvspan(
        0,
        run.scenario.timing.settle_s,
        color="0.92",
        zorder=0,
        label="settling (not in the metrics)",
    )
    ax.grid(alpha=0.3)
    ax.set_xlabel("time [s]")


#: Text of the panel drawn when a study has no run a figure could show.
NO_RUN = "no run of this kind in this study"


def empty_figure(title: str, needs: str):
    """A one-panel figure saying there is nothing to show and which runs would fill it.

    Every figure is always written (a study of any single condition and mode included), so a
    report folder always has the same files; an empty one says so instead of being skipped.
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.2, 3.8))
    ax.set_axis_off()
    ax.set_title(title)
    ax.text(
        0.5,
        0.5,
        f"{NO_RUN}:\n{needs}",
        ha="center",
        va="center",
        fontsize=11,
        transform=ax.transAxes,
        wrap=True,
    )
    fig.tight_layout()
    return fig


def _time_series(
    runs: Sequence[RunResult],
    title: str,
    ylabel: str,
    value,
    hline=None,
    hline_label: str = "",
    needs: str = "a run with the driver on the wheel",
):
    plt = pyplot()
    modes = _driver_modes(runs)
    if not modes:
        return empty_figure(title, needs)
    fig, axes = plt.subplots(
        1, len(modes), figsize=(6.2 * len(modes), 3.8), squeeze=False, sharey=True
    )
    for ax, mode in zip(axes[0], modes, strict=True):
        for r in _by_mode(runs, mode):
            ax.plot(
                r.signals["time"],
                value(r),
                color=COLOURS[r.condition],
                lw=1.2,
                label=CONDITIONS[r.condition].label,
            )
        if hline is not None:
            for i, h in enumerate(hline):
                ax.axhline(h, color="k", ls=":", lw=0.8, label=hline_label if i == 0 else None)
        _window(ax, _by_mode(runs, mode)[0])
        ax.set_title(f"{title} ({mode})")
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def fig7_vehicle(runs: Sequence[RunResult]):
    """Velocity and lateral position against the reference: manual tense/relaxed and ADS only."""
    plt = pyplot()
    sel = [r for r in runs if r.condition in ("mc", "ads_only")]
    fig, axes = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    ref = sel[0] if sel else runs[0]
    s = ref.signals
    axes[0].plot(s["time"], s["speed_ref"] * 3.6, color="k", lw=2.5, alpha=0.4, label="reference")
    axes[1].plot(s["time"], s["y_ref"], color="k", lw=2.5, alpha=0.4, label="reference")
    # Runs can coincide (the speed follows the same controller): the ADS-only line is drawn
    # wide and dash-dotted underneath, the drivers' lines narrower on top, so none hides another.
    styles = {
        "ads_only": {"color": COLOURS["ads_only"], "ls": "-.", "lw": 2.2, "zorder": 2},
        "tense": {"color": "tab:purple", "ls": "-", "lw": 1.2, "zorder": 3},
        "relaxed": {"color": "tab:cyan", "ls": "--", "lw": 1.2, "zorder": 4},
    }
    for r in sel:
        lab = "ADS only" if r.condition == "ads_only" else f"driver {r.mode} (manual)"
        key = "ads_only" if r.condition == "ads_only" else r.mode
        kw = styles.get(key, {"ls": ":", "lw": 1.4, "zorder": 5})  # a scenario's own mode
        axes[0].plot(r.signals["time"], r.signals["speed"] * 3.6, label=lab, **kw)
        axes[1].plot(r.signals["time"], r.signals["y"], label=lab, **kw)
    axes[0].set_ylabel("velocity [km/h]")
    axes[1].set_ylabel("lateral position [m]")
    for ax in axes:
        _window(ax, ref)
        ax.legend(fontsize=8)
    title = "Vehicle velocity and lateral position vs reference (cf. paper Fig. 7)"
    if not sel:
        title += f"\n{NO_RUN}: manual control (mc) or ADS only; reference shown"
    axes[0].set_title(title)
    fig.tight_layout()
    return fig


def fig8_lateral_errors(runs):
    """Lateral position error against time per condition (cf. paper Fig. 8)."""
    return _time_series(
        runs,
        "Lateral position error",
        "y - y_ref [m]",
        lambda r: r.signals["y"] - r.signals["y_ref"],
    )


def fig9_ads_torque(runs):
    """ADS actuator torque against time, with its limit (cf. paper Fig. 9)."""
    ads = [r for r in runs if CONDITIONS[r.condition].ads_active and r.hands_on]
    lim = runs[0].scenario.ads.torque_limit_nm
    return _time_series(
        ads,
        "ADS actuator torque",
        "T_ADS [N m]",
        lambda r: r.signals["ads_torque"],
        hline=(lim, -lim),
        hline_label=f"ADS torque limit +/-{lim:g} N m",
        needs="a shared-control run (no_conflict, conflict1, conflict2)",
    )


def fig10_column_torque(runs):
    """The hands' torque on the column against time (cf. paper Fig. 10)."""
    return _time_series(
        [r for r in runs if r.hands_on],
        "Driver torque at the column sensor",
        "T_hm [N m]",
        lambda r: r.signals["driver_torque"],
    )


def fig11_hand_force(runs):
    """Right-hand reaction force magnitude against time (cf. paper Fig. 11)."""
    return _time_series(
        [r for r in runs if r.hands_on],
        "Right-hand reaction force",
        "|F| [N]",
        lambda r: np.linalg.norm(r.signals["right_hand_force_world"], axis=1),
    )


def fig12_shoulder_torque(runs):
    """Right shoulder flexion torque with its gravity baseline (cf. paper Fig. 12)."""

    def tau(r):
        j = list(r.joint_names).index("r_shoulder_flexion")
        return r.signals["joint_torque"][:, j]

    drv = [r for r in runs if r.hands_on]
    fig = _time_series(drv, "Right shoulder flexion/extension torque", "tau [N m]", tau)
    if drv:
        j = list(drv[0].joint_names).index("r_shoulder_flexion")
        for ax in fig.axes:
            ax.axhline(
                drv[0].nominal_joint_torque_nm[j],
                color="k",
                ls="--",
                lw=0.8,
                label="gravity baseline (holding posture)",
            )
            ax.legend(fontsize=8)
    return fig


def fig13_workload(runs):
    """Bar charts of the three workload indicators, right shoulder and right elbow.

    The paper's Table III values are marked only when the study uses the paper's scenario
    (metrics.uses_paper_scenario); otherwise the figure says why they are absent.
    """
    plt = pyplot()
    keys = [
        ("actuation_effort_nms", "actuation effort [N m s]"),
        ("control_stress_nm", "control stress [N m]"),
        ("control_load_nms", "control load quantity [N m s]"),
    ]
    drv = [r for r in runs if r.hands_on]
    title = "Control workload indicators (cf. paper Fig. 13)"
    if not drv:
        return empty_figure(title, "a run with the driver on the wheel")
    show_paper = uses_paper_scenario(runs)
    fig, axes = plt.subplots(2, 3, figsize=(14, 7))
    labels = [f"{CONDITIONS[r.condition].label}\n{r.mode}" for r in drv]
    for row, joint in zip(axes, ("right_shoulder", "right_elbow"), strict=True):
        for ax, (k, lab) in zip(row, keys, strict=True):
            vals = [r.metrics[f"{joint}_{k}"] for r in drv]
            ax.bar(
                range(len(drv)),
                vals,
                color=[COLOURS[r.condition] for r in drv],
                hatch=None,
                edgecolor="k",
                lw=0.5,
                label="humads-pin",
            )
            # The paper's Table III beside ours; off-scale values (the elbow's 1335) are clipped.
            paper = PAPER_TABLE3.get(f"{joint}_{k}", {}) if show_paper else {}
            top = 1.6 * max(vals) if max(vals) > 0 else 1.0
            xs = [i for i, r in enumerate(drv) if (r.condition, r.mode) in paper]
            ps = [paper[(drv[i].condition, drv[i].mode)] for i in xs]
            if xs:
                ax.plot(xs, [min(v, top) for v in ps], "kD", ms=5, label="paper (Table III)")
            for i, v in zip(xs, ps, strict=True):
                if v > top:
                    ax.annotate(f"{v:g}", (i, top), ha="center", va="bottom", fontsize=7)
            ax.set_ylim(0, 1.15 * max([*vals, *(min(v, top) for v in ps), 1e-9]))
            if joint == "right_shoulder" and k == keys[0][0]:
                ax.legend(fontsize=7)
            ax.set_xticks(range(len(drv)), labels, fontsize=7, rotation=45, ha="right")
            ax.set_title(f"{joint.replace('_', ' ')}: {lab}", fontsize=9)
            ax.grid(axis="y", alpha=0.3)
    fig.suptitle(title, fontsize=10)
    if not show_paper:
        fig.text(0.5, 0.005, NOT_PAPER_SCENARIO, ha="center", va="bottom", fontsize=8)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    return fig


FIGURES = {
    "fig07_vehicle.png": fig7_vehicle,
    "fig08_lateral_errors.png": fig8_lateral_errors,
    "fig09_ads_torque.png": fig9_ads_torque,
    "fig10_column_torque.png": fig10_column_torque,
    "fig11_right_hand_force.png": fig11_hand_force,
    "fig12_shoulder_torque.png": fig12_shoulder_torque,
    "fig13_workload.png": fig13_workload,
}
