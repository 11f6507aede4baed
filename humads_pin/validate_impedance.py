"""``python -m humads_pin.validate_impedance``: the arm impedance validation (paper section III)."""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np

from humads_pin.cli_util import dump_json, run
from humads_pin.controller import DRIVER_MODES
from humads_pin.dynamics import DEFAULT_DT_S, ArmWheelPlant, check_dt
from humads_pin.impedance import ModeResult, load_validation_spec, run_mode, validation_plant
from humads_pin.planner import PostureTable
from humads_pin.results import Signal, prepare_output_dir, save_figure, write_hdf5

MODE_CHOICES = (*DRIVER_MODES, "both")


def validate(modes: list[str], dt_s: float = DEFAULT_DT_S, spec_path: Path | None = None,
             prepared: tuple[ArmWheelPlant, PostureTable] | None = None) -> list[ModeResult]:
    """Run the validation for each mode, sharing one plant and posture table."""
    spec = load_validation_spec(spec_path)
    plant, table = prepared or validation_plant(dt_s)
    return [run_mode(m, spec, dt_s, plant, table) for m in modes]


def plot(results: list[ModeResult]):
    """Fig. 5 analogue: simulated vs Pick & Cole wheel angle, pulse and random torque."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(results), 2, figsize=(11, 3.4 * len(results)), squeeze=False)
    for row, r in zip(axes, results, strict=True):
        p, q = r.pulse, r.random
        row[0].plot(p.t_s, np.degrees(r.reference_pulse_rad), color="0.55", lw=2.5,
                    label="Pick & Cole model (ESTIMATE params)")
        row[0].plot(p.t_s, np.degrees(p.angle_rad), color="tab:red", lw=1.4, label="humads-pin")
        ax2 = row[0].twinx()
        ax2.plot(p.t_s, p.torque_nm, color="tab:blue", lw=0.8, alpha=0.5)
        ax2.set_ylabel("torque [N m]", color="tab:blue")
        row[0].set_title(f"{r.mode}: {p.torque_nm.max():g} N m pulse "
                         f"(NRMSE {r.nrmse_pulse:.2f})")
        win = (q.t_s >= 10.0) & (q.t_s <= 16.0)
        row[1].plot(q.t_s[win], np.degrees(r.reference_random_rad[win]), color="0.55", lw=2.5,
                    label="Pick & Cole model")
        row[1].plot(q.t_s[win], np.degrees(q.angle_rad[win]), color="tab:red", lw=1.2,
                    label="humads-pin")
        f = r.fitted
        row[1].set_title(f"{r.mode}: random torque, NRMSE {r.nrmse_random:.2f}; fit J="
                         f"{f.inertia_kgm2:.3f} B={f.damping_nms_per_rad:.2f} "
                         f"K={f.stiffness_nm_per_rad:.1f}", fontsize=9)
        for ax in row:
            ax.set_xlabel("time [s]")
            ax.set_ylabel("steering wheel angle [deg]")
            ax.grid(alpha=0.3)
        row[0].legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return fig


def write_outputs(results: list[ModeResult], out: Path) -> list[Path]:
    tree = {}
    for r in results:
        tree[r.mode] = {
            "summary": r.summary(),
            "gains": r.gains,
            "pulse": _signals(r.pulse, r.reference_pulse_rad),
            "random": _signals(r.random, r.reference_random_rad),
        }
    params = {"modes": [r.mode for r in results],
              "references": {r.mode: r.reference for r in results},
              "gains": {r.mode: r.gains for r in results},
              "dt_s": float(results[0].pulse.t_s[1])}
    h5 = write_hdf5(out / "impedance_validation.h5", tree, params)
    fig = plot(results)
    png = save_figure(fig, out / "impedance_validation.png")
    return [h5, png]


def _signals(h, ref):
    return {
        "time": Signal(h.t_s, "s"),
        "disturbance_torque": Signal(h.torque_nm, "N m", "external torque on the wheel"),
        "steering_angle": Signal(h.angle_rad, "rad"),
        "steering_rate": Signal(h.rate_radps, "rad/s"),
        "reference_angle": Signal(ref, "rad", "Pick & Cole eq. 8 model, same torque"),
        "right_hand_force_world": Signal(h.hand_force_right_world_n, "N",
                                         "force of the rim on the right hand, world frame"),
        "joint_torque": Signal(h.joint_torque_nm, "N m", "arm joint torques, model order"),
    }


def table(results: list[ModeResult]) -> str:
    lines = [f"{'mode':8s} {'':9s} {'J_hm':>8s} {'B_hm':>8s} {'K_hm':>8s} {'f_n':>6s} "
             f"{'zeta':>5s} {'fit VAF':>8s} {'NRMSE':>6s}",
             f"{'':8s} {'':9s} {'[kg m2]':>8s} {'[Nms/r]':>8s} {'[Nm/r]':>8s} {'[Hz]':>6s}"]
    for r in results:
        f, ref = r.fitted, r.reference
        lines.append(f"{r.mode:8s} {'simulated':9s} {f.inertia_kgm2:8.3f} "
                     f"{f.damping_nms_per_rad:8.3f} {f.stiffness_nm_per_rad:8.2f} "
                     f"{f.natural_frequency_hz:6.2f} {f.damping_ratio:5.2f} {r.fit_vaf:8.4f} "
                     f"{r.nrmse_random:6.2f}")
        lines.append(f"{'':8s} {'P&C est.':9s} {ref.inertia_kgm2:8.3f} "
                     f"{ref.damping_nms_per_rad:8.3f} {ref.stiffness_nm_per_rad:8.2f} "
                     f"{ref.natural_frequency_hz:6.2f} {ref.damping_ratio:5.2f}")
        lines.append(f"{'':8s} K/B = {f.stiffness_nm_per_rad / f.damping_nms_per_rad:.3f} 1/s "
                     f"(K_P/K_D = {r.gains.kp_per_s2 / r.gains.kd_per_s:.3f}); "
                     f"{r.sim_time_s:.0f} s simulated in {r.wall_time_s:.2f} s")
    return "\n".join(lines)


@click.command(name="validate-impedance")
@click.option("--mode", type=click.Choice(MODE_CHOICES), default="both", show_default=True,
              help="Driver mode(s) to validate (paper Table I gains).")
@click.option("--dt", "dt_s", type=float, default=DEFAULT_DT_S, show_default=True,
              help="Physics step [s].")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None,
              help="Folder for impedance_validation.h5 (time series, parameters) and .png.")
@click.option("--json", "as_json", is_flag=True, help="Print a machine-readable summary.")
@click.option("--spec", "spec_path", type=click.Path(path_type=Path), default=None,
              help="Reference/disturbance TOML (default: scenarios/impedance_validation.toml).")
def main(mode: str, dt_s: float, out_dir: Path | None, as_json: bool,
         spec_path: Path | None) -> None:
    """Fit eq. 8 (J_hm, B_hm, K_hm) to the simulated arms and compare with Pick & Cole."""
    check_dt(dt_s)
    load_validation_spec(spec_path)
    prepared = validation_plant(dt_s)  # every input is checked before the output folder is touched
    out = prepare_output_dir(out_dir) if out_dir is not None else None
    modes = list(DRIVER_MODES) if mode == "both" else [mode]
    modes.sort(key=lambda m: m != "relaxed")
    results = validate(modes, dt_s, spec_path, prepared)
    written = write_outputs(results, out) if out is not None else []
    if as_json:
        click.echo(dump_json({"modes": {r.mode: r.summary() for r in results},
                              "files": [str(p) for p in written]}))
    else:
        click.echo(table(results))
        for p in written:
            click.echo(f"wrote {p}")


if __name__ == "__main__":
    run(main)
