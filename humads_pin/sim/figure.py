"""The key figure of one run (``RunResult.plot()``): the result draws itself from its signals.

It lives beside the result, not in the plots layer (which draws studies of many runs), so that a
result object can plot itself without importing a layer above it; matplotlib is imported on
first use only.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from humads_pin.scenario.conditions import CONDITIONS

if TYPE_CHECKING:
    from humads_pin.sim.result import RunResult


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def run_figure(run: RunResult) -> Any:
    """The key figure of one run (RunResult.plot): lateral position against the reference,
    steering angles, column torques, right-hand force; every line labelled."""
    plt = _plt()
    s = run.signals
    t = s["time"]
    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    settle = run.scenario.timing.settle_s
    axes[0].plot(t, s["y_ref"], color="k", lw=2.5, alpha=0.35, label="reference y_ref")
    axes[0].plot(t, s["y"], color="tab:blue", lw=1.2, label="vehicle y")
    axes[0].set_ylabel("lateral position [m]")
    axes[1].plot(t, np.degrees(s["steering_angle"]), color="tab:blue", lw=1.2,
                 label="wheel angle")  # fmt: skip
    if run.hands_on:
        axes[1].plot(t, np.degrees(s["steering_ref_driver"]), color="tab:purple", lw=1.0,
                     ls="--", label="driver's planned angle")  # fmt: skip
    if np.isfinite(s["steering_ref_ads"]).any():
        axes[1].plot(t, np.degrees(s["steering_ref_ads"]), color="tab:red", lw=1.0, ls=":",
                     label="ADS reference")  # fmt: skip
    axes[1].set_ylabel("steering angle [deg]")
    axes[2].plot(t, s["ads_torque"], color="tab:red", lw=1.1, label="ADS torque T_ADS")
    axes[2].plot(t, s["driver_torque"], color="tab:purple", lw=1.1, label="hands' torque T_hm")
    axes[2].plot(t, s["sensor_torque"], color="tab:green", lw=0.9, alpha=0.8,
                 label="column sensor")  # fmt: skip
    lim = run.scenario.ads.torque_limit_nm
    for sign in (1, -1):
        axes[2].axhline(sign * lim, color="k", ls=":", lw=0.8,
                        label=f"ADS limit +/-{lim:g} N m" if sign > 0 else None)  # fmt: skip
    axes[2].set_ylabel("column torque [N m]")
    axes[3].plot(t, np.linalg.norm(s["right_hand_force_world"], axis=1), color="tab:brown",
                 lw=1.1, label="right-hand force |F|")  # fmt: skip
    axes[3].set_ylabel("force [N]")
    axes[3].set_xlabel("time [s]")
    for ax in axes:
        ax.axvspan(0, settle, color="0.92", zorder=0, label="settling (not analysed)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    err = run.metrics.get("peak_lateral_error_m")
    label = CONDITIONS[run.condition].label if run.condition in CONDITIONS else run.condition
    title = f"{label}, {run.mode}"
    if isinstance(err, float):
        title += f": peak lateral error {err:.3f} m"
    axes[0].set_title(title)
    fig.tight_layout()
    return fig
