"""Arm impedance validation (paper section III): the driver holds a free, almost massless wheel
with both arms, a torque disturbance turns it, and eq. 8,

    theta(s) / T_hm(s) = 1 / (J_hm s^2 + B_hm s + K_hm),

is fitted to the simulated torque-to-angle response and compared with Pick & Cole (2007).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import lfilter

from humads_pin.blocks.compiled import CompiledCore
from humads_pin.blocks.controller import DRIVER_MODES, DriverGains, MotionController, driver_mode
from humads_pin.blocks.planner import PostureTable
from humads_pin.blocks.plant import DEFAULT_DT_S, FREE_COLUMN, ArmWheelPlant, check_dt, load_model
from humads_pin.core.config import convert, quote, read_toml, unknown_key
from humads_pin.core.errors import InputError, check_positive
from humads_pin.core.figures import pyplot
from humads_pin.core.resources import data_dir
from humads_pin.store.hdf5 import Signal, save_figure, write_hdf5
from humads_pin.store.outdir import output_folder


@dataclass(frozen=True)
class ArmImpedance:
    """Second-order arm-steering impedance of eq. 8, as seen at the wheel."""

    inertia_kgm2: float
    damping_nms_per_rad: float
    stiffness_nm_per_rad: float

    def __post_init__(self) -> None:
        check_positive("inertia_kgm2", self.inertia_kgm2)
        check_positive("damping_nms_per_rad", self.damping_nms_per_rad, allow_zero=True)
        check_positive("stiffness_nm_per_rad", self.stiffness_nm_per_rad, allow_zero=True)

    @property
    def natural_frequency_hz(self) -> float:
        """Undamped natural frequency sqrt(K / J) / 2 pi [Hz]."""
        return math.sqrt(max(self.stiffness_nm_per_rad, 0.0) / self.inertia_kgm2) / (2 * math.pi)

    @property
    def damping_ratio(self) -> float:
        """Damping ratio B / (2 sqrt(K J)) [-]."""
        return self.damping_nms_per_rad / (
            2.0 * math.sqrt(max(self.stiffness_nm_per_rad, 1e-12) * self.inertia_kgm2)
        )

    def response(self, t_s: np.ndarray, torque_nm: np.ndarray) -> np.ndarray:
        """Wheel angle [rad] of this model driven by ``torque_nm`` from rest.

        The torque is held over each sample (zero-order hold), as in our fixed-step simulation;
        the exact ZOH discretisation comes from python-control, the filtering from SciPy.
        """
        import control  # ~1 s to import (with matplotlib): only this fit needs it

        dt = float(t_s[1] - t_s[0])
        sys = control.tf(
            [1.0], [self.inertia_kgm2, self.damping_nms_per_rad, self.stiffness_nm_per_rad]
        )
        num, den = control.tfdata(control.sample_system(sys, dt, method="zoh"))
        num, den = np.ravel(num[0][0]), np.ravel(den[0][0])
        # tfdata drops leading zeros: re-align so y[n] depends on u[n-1] (strictly proper).
        num = np.r_[np.zeros(den.size - num.size), num]
        return lfilter(num / den[0], den / den[0], torque_nm)


@dataclass(frozen=True)
class DisturbanceParams:
    """Wheel torque disturbances (ESTIMATE, see scenarios/impedance_validation.toml)."""

    pulse_torque_nm: float = 2.0
    pulse_duration_s: float = 0.2
    pulse_record_s: float = 4.0
    random_rms_nm: float = 1.0
    random_band_hz: tuple[float, float] = (0.1, 10.0)
    random_duration_s: float = 30.0
    random_seed: int = 20070601

    def __post_init__(self) -> None:
        if not math.isfinite(self.pulse_torque_nm):
            raise InputError(
                f"pulse_torque_nm={quote(self.pulse_torque_nm)} is invalid: allowed "
                "values are finite numbers"
            )
        for name in ("pulse_duration_s", "pulse_record_s", "random_rms_nm", "random_duration_s"):
            check_positive(name, getattr(self, name))
        if self.pulse_duration_s >= self.pulse_record_s:
            raise InputError(
                f"pulse_duration_s={self.pulse_duration_s!r} is invalid: allowed values are < "
                f"pulse_record_s={self.pulse_record_s!r}"
            )
        lo, hi = self.random_band_hz
        check_positive("random_band_hz[0]", lo, allow_zero=True)
        if not (math.isfinite(hi) and hi > lo):
            raise InputError(
                f"random_band_hz={list(self.random_band_hz)!r} is invalid: allowed: "
                "[low, high] with 0 <= low < high"
            )
        if math.floor(hi * self.random_duration_s) < max(1, math.ceil(lo * self.random_duration_s)):
            raise InputError(
                f"random_band_hz={list(self.random_band_hz)!r} is invalid with random_duration_s="
                f"{self.random_duration_s:g} s: no frequency k/T in the band; allowed: a band "
                "at least 1/random_duration_s wide"
            )
        if self.random_seed < 0:
            raise InputError(f"random_seed={self.random_seed!r} is invalid: allowed: integers >= 0")

    def check_for_dt(self, dt_s: float, where: str = "disturbance") -> None:
        """Refuse a disturbance the step cannot resolve or whose samples would not fit."""
        n = (self.pulse_record_s + self.random_duration_s) / dt_s
        if n > MAX_VALIDATION_STEPS:
            raise InputError(
                f"{where}: pulse_record_s + random_duration_s = "
                f"{self.pulse_record_s + self.random_duration_s:g} s is {n:.3g} steps of "
                f"dt={dt_s:g} s; allowed: at most {MAX_VALIDATION_STEPS:.0e} steps"
            )
        if self.pulse_duration_s < dt_s:
            raise InputError(
                f"{where}.pulse_duration_s={self.pulse_duration_s!r} is invalid: allowed values "
                f"are >= dt={dt_s:g} s"
            )
        nyquist = 0.5 / dt_s
        if self.random_band_hz[1] >= nyquist:
            raise InputError(
                f"{where}.random_band_hz[1]={self.random_band_hz[1]!r} is invalid: allowed "
                f"values are < the Nyquist frequency {nyquist:g} Hz of dt={dt_s:g} s"
            )


#: Most physics steps a validation run may take (pulse plus random record), ~1 min of work.
MAX_VALIDATION_STEPS = 2.0e6


@dataclass(frozen=True)
class ValidationSpec:
    """The impedance validation spec: a reference impedance per driver mode (Pick & Cole 2007,
    ESTIMATE values, docs/literature.md) and the disturbances."""

    references: dict[str, ArmImpedance]
    disturbance: DisturbanceParams = field(default_factory=DisturbanceParams)
    #: Where the file came from (not a parameter).
    source: str = field(default="<defaults>", compare=False)

    @classmethod
    def from_table(cls, data: dict, where: str) -> ValidationSpec:
        """Build from the TOML table ``[reference.MODE]`` + ``[disturbance]``, every value
        checked by core.config."""
        names = ["reference", "disturbance"]
        for key in data:
            if key not in names:
                raise unknown_key(where, key, names)
        refs_raw = data.get("reference", {})
        if not isinstance(refs_raw, dict) or not refs_raw:
            raise InputError(
                f"{where}: [reference] must be a table with one sub-table per driver mode "
                f"({', '.join(DRIVER_MODES)})"
            )
        refs = {}
        for mode, vals in refs_raw.items():
            if mode not in DRIVER_MODES:
                raise unknown_key(f"{where}.reference", mode, DRIVER_MODES, what="driver mode")
            refs[mode] = convert(vals, ArmImpedance, f"{where}.reference.{mode}")
        dist = convert(data.get("disturbance", {}), DisturbanceParams, f"{where}.disturbance")
        return cls(references=refs, disturbance=dist)


def load_validation_spec(path: str | Path | None = None) -> ValidationSpec:
    """Read and check the reference impedances and disturbances from a TOML file (core.config:
    unknown keys get a suggestion, every value is checked before any output is written)."""
    p = Path(path) if path is not None else data_dir("scenarios") / "impedance_validation.toml"
    raw, _ = read_toml(p, "validation spec")
    spec = ValidationSpec.from_table(raw, str(p))
    return dataclasses.replace(spec, source=str(p))


def pulse_torque(d: DisturbanceParams, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Time [s] and the rectangular torque pulse on the wheel [N m]."""
    t = np.arange(round(d.pulse_record_s / dt_s)) * dt_s
    return t, np.where(t < d.pulse_duration_s - 0.5 * dt_s, d.pulse_torque_nm, 0.0)


def random_torque(d: DisturbanceParams, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Band-limited random torque: a random-phase multisine on the band, scaled to the RMS.

    Equal amplitudes on every frequency k/T in the band excite the whole band evenly, which is
    what the fit needs; a 0.5 s cosine ramp at the start avoids a torque step.
    """
    n = round(d.random_duration_s / dt_s)
    t = np.arange(n) * dt_s
    f_lo, f_hi = d.random_band_hz
    freqs = (
        np.arange(
            max(1, math.ceil(f_lo * d.random_duration_s)),
            math.floor(f_hi * d.random_duration_s) + 1,
        )
        / d.random_duration_s
    )
    rng = np.random.default_rng(d.random_seed)
    phases = rng.uniform(0.0, 2 * math.pi, freqs.size)
    u = np.zeros(n)
    for f, ph in zip(freqs, phases, strict=True):
        u += np.cos(2 * math.pi * f * t + ph)
    ramp = np.clip(t / 0.5, 0.0, 1.0)
    u *= 0.5 - 0.5 * np.cos(math.pi * ramp)
    return t, u * (d.random_rms_nm / math.sqrt(np.mean(u**2)))


@dataclass
class HoldResponse:
    """The wheel's and the arms' response to a torque disturbance while the driver holds it."""

    t_s: np.ndarray
    torque_nm: np.ndarray
    angle_rad: np.ndarray
    rate_radps: np.ndarray
    hand_force_right_world_n: np.ndarray
    joint_torque_nm: np.ndarray


def simulate_hold(
    plant: ArmWheelPlant,
    table: PostureTable,
    gains: DriverGains,
    torque_nm: np.ndarray,
    engine: str = "compiled",
) -> HoldResponse:
    """Hold the wheel at the initial posture (q_d constant, delta_r = 0) under a wheel torque.

    ``engine``: "compiled" (blocks/compiled.py, the default) or "reference" (the blocks one call
    each, on the same kernels); they agree to 1e-9 (tests/test_impedance.py).
    """
    q0 = np.r_[table.q_nominal, 0.0]
    plant.set_state(q0)
    n = torque_nm.size
    angle, rate = np.empty(n), np.empty(n)
    f_r = np.empty((n, 3))
    taus = np.empty((n, plant.n_arm))
    if engine == "compiled":
        # The planner's reference is 0 throughout: q_d = q_nominal, v_d = a_d = 0, delta_r = 0.
        core = CompiledCore(plant, table, gains)
        for i in range(n):
            angle[i], rate[i] = plant.q[-1], plant.v[-1]
            core.step(0.0, 0.0, 0.0, float(torque_nm[i]))
            f_r[i] = core.hand_force[0:3]
            taus[i] = core.tau
        return HoldResponse(np.arange(n) * plant.dt_s, torque_nm, angle, rate, f_r, taus)
    ctrl = MotionController(gains, plant.n_arm)
    zero = np.zeros(plant.n_arm)
    q_d = table.q_nominal
    for i in range(n):
        plant.compute()
        angle[i], rate[i] = plant.q[-1], plant.v[-1]
        f_r[i] = plant.hand_force_world[0:3]
        tau = ctrl.torque(plant.terms, q_d, zero, zero, 0.0)
        taus[i] = tau
        plant.advance(tau, float(torque_nm[i]))
    return HoldResponse(np.arange(n) * plant.dt_s, torque_nm, angle, rate, f_r, taus)


def fit_impedance(
    t_s: np.ndarray, torque_nm: np.ndarray, angle_rad: np.ndarray, extra_inertia_kgm2: float = 0.0
) -> tuple[ArmImpedance, float]:
    """Output-error fit of eq. 8; returns the impedance and the fit's variance accounted for.

    Start from an equation-error least-squares fit (T = J a + B w + K theta on finite-difference
    derivatives), then minimise the simulated-minus-measured angle with scipy. The fitted inertia
    minus ``extra_inertia_kgm2`` (the wheel's own) is J_hm.
    """
    dt = float(t_s[1] - t_s[0])
    w = np.gradient(angle_rad, dt)
    a = np.gradient(w, dt)
    x0, *_ = np.linalg.lstsq(np.column_stack([a, w, angle_rad]), torque_nm, rcond=None)
    x0 = np.maximum(x0, 1e-3)
    scale = np.sqrt(np.mean(angle_rad**2))

    def resid(logx: np.ndarray) -> np.ndarray:
        j, b, k = np.exp(logx)
        return (ArmImpedance(j, b, k).response(t_s, torque_nm) - angle_rad) / scale

    sol = least_squares(resid, np.log(x0), x_scale=1.0, xtol=1e-10, ftol=1e-12)
    j, b, k = np.exp(sol.x)
    vaf = 1.0 - float(np.mean(sol.fun**2))
    return ArmImpedance(j - extra_inertia_kgm2, b, k), vaf


def nrmse(sim: np.ndarray, ref: np.ndarray) -> float:
    """RMS of the difference over the RMS of the reference (0 = identical)."""
    return float(np.sqrt(np.mean((sim - ref) ** 2)) / np.sqrt(np.mean(ref**2)))


@dataclass
class ModeResult:
    """One driver mode's validation: responses, the fitted and reference impedances, errors."""

    mode: str
    gains: DriverGains
    fitted: ArmImpedance
    reference: ArmImpedance
    fit_vaf: float
    pulse_fit_vaf: float
    nrmse_random: float
    nrmse_pulse: float
    pulse: HoldResponse
    random: HoldResponse
    reference_pulse_rad: np.ndarray
    reference_random_rad: np.ndarray
    sim_time_s: float
    wall_time_s: float

    def summary(self) -> dict[str, float | str]:
        """The JSON summary (units in the keys)."""
        f, r = self.fitted, self.reference
        return {
            "mode": self.mode,
            "J_hm_kgm2": f.inertia_kgm2,
            "B_hm_nms_per_rad": f.damping_nms_per_rad,
            "K_hm_nm_per_rad": f.stiffness_nm_per_rad,
            "natural_frequency_hz": f.natural_frequency_hz,
            "damping_ratio": f.damping_ratio,
            "K_over_B_per_s": f.stiffness_nm_per_rad / f.damping_nms_per_rad,
            "Kp_over_Kd_per_s": self.gains.kp_per_s2 / self.gains.kd_per_s,
            "ref_J_hm_kgm2": r.inertia_kgm2,
            "ref_B_hm_nms_per_rad": r.damping_nms_per_rad,
            "ref_K_hm_nm_per_rad": r.stiffness_nm_per_rad,
            "fit_vaf": self.fit_vaf,
            "pulse_fit_vaf": self.pulse_fit_vaf,
            "nrmse_random": self.nrmse_random,
            "nrmse_pulse": self.nrmse_pulse,
            "sim_time_s": self.sim_time_s,
            "wall_time_s": self.wall_time_s,
        }


def validation_plant(dt_s: float = DEFAULT_DT_S) -> tuple[ArmWheelPlant, PostureTable]:
    """The section III set-up: both arms, the free almost massless wheel, its posture table.

    Raises InputError if dt is beyond the model's stability bound.
    """
    plant = ArmWheelPlant(
        load_model("arms_validation.urdf"), column=FREE_COLUMN, dt_s=check_dt(dt_s)
    )
    table = PostureTable(plant)
    plant.set_state(np.r_[table.q_nominal, 0.0])
    plant.check_step_stable()
    return plant, table


def run_mode(
    mode: str,
    spec: ValidationSpec,
    dt_s: float = DEFAULT_DT_S,
    plant: ArmWheelPlant | None = None,
    table: PostureTable | None = None,
) -> ModeResult:
    """Validate one driver mode: simulate both disturbances, fit eq. 8, compare."""
    gains = driver_mode(mode)
    if mode not in spec.references:
        raise InputError(
            f"no Pick & Cole reference for mode {mode!r}; the file has {', '.join(spec.references)}"
        )
    dt = check_dt(dt_s)
    if plant is None or table is None:
        plant, table = validation_plant(dt)
    j_wheel = plant.wheel_inertia_kgm2
    t0 = time.perf_counter()
    tp, up = pulse_torque(spec.disturbance, dt)
    tr, ur = random_torque(spec.disturbance, dt)
    pulse = simulate_hold(plant, table, gains, up)
    rnd = simulate_hold(plant, table, gains, ur)
    wall = time.perf_counter() - t0
    fitted, vaf = fit_impedance(tr, ur, rnd.angle_rad, extra_inertia_kgm2=j_wheel)
    total = ArmImpedance(
        fitted.inertia_kgm2 + j_wheel, fitted.damping_nms_per_rad, fitted.stiffness_nm_per_rad
    )
    pulse_pred = total.response(tp, up)
    pulse_vaf = 1.0 - float(
        np.mean((pulse_pred - pulse.angle_rad) ** 2) / np.mean(pulse.angle_rad**2)
    )
    ref = spec.references[mode]
    ref_p, ref_r = ref.response(tp, up), ref.response(tr, ur)
    return ModeResult(
        mode,
        gains,
        fitted,
        ref,
        vaf,
        pulse_vaf,
        nrmse(rnd.angle_rad, ref_r),
        nrmse(pulse.angle_rad, ref_p),
        pulse,
        rnd,
        ref_p,
        ref_r,
        sim_time_s=float(tp[-1] + tr[-1] + 2 * dt),
        wall_time_s=wall,
    )


# -- the validation as a whole: run, table, figure, files ----------------------------------


def validate(
    modes: list[str],
    dt_s: float = DEFAULT_DT_S,
    spec_path: Path | None = None,
    prepared: tuple[ArmWheelPlant, PostureTable] | None = None,
) -> list[ModeResult]:
    """Run the validation for each mode, sharing one plant and posture table."""
    spec = load_validation_spec(spec_path)
    plant, table = prepared or validation_plant(dt_s)
    return [run_mode(m, spec, dt_s, plant, table) for m in modes]


def plot(results: list[ModeResult]):
    """Fig. 5 analogue: simulated vs Pick & Cole wheel angle, pulse and random torque."""
    plt = pyplot()
    fig, axes = plt.subplots(len(results), 2, figsize=(11, 3.4 * len(results)), squeeze=False)
    for row, r in zip(axes, results, strict=True):
        p, q = r.pulse, r.random
        row[0].plot(
            p.t_s,
            np.degrees(r.reference_pulse_rad),
            color="0.55",
            lw=2.5,
            label="Pick & Cole model (ESTIMATE params)",
        )
        row[0].plot(p.t_s, np.degrees(p.angle_rad), color="tab:red", lw=1.4, label="humads-pin")
        ax2 = row[0].twinx()
        ax2.plot(p.t_s, p.torque_nm, color="tab:blue", lw=0.8, alpha=0.5)
        ax2.set_ylabel("torque [N m]", color="tab:blue")
        row[0].set_title(f"{r.mode}: {p.torque_nm.max():g} N m pulse (NRMSE {r.nrmse_pulse:.2f})")
        win = (q.t_s >= 10.0) & (q.t_s <= 16.0)
        row[1].plot(
            q.t_s[win],
            np.degrees(r.reference_random_rad[win]),
            color="0.55",
            lw=2.5,
            label="Pick & Cole model",
        )
        row[1].plot(
            q.t_s[win], np.degrees(q.angle_rad[win]), color="tab:red", lw=1.2, label="humads-pin"
        )
        f = r.fitted
        row[1].set_title(
            f"{r.mode}: random torque, NRMSE {r.nrmse_random:.2f}; fit J="
            f"{f.inertia_kgm2:.3f} B={f.damping_nms_per_rad:.2f} "
            f"K={f.stiffness_nm_per_rad:.1f}",
            fontsize=9,
        )
        for ax in row:
            ax.set_xlabel("time [s]")
            ax.set_ylabel("steering wheel angle [deg]")
            ax.grid(alpha=0.3)
        row[0].legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return fig


def write_outputs(results: list[ModeResult], out: Path) -> list[Path]:
    """``impedance_validation.h5`` (signals with units, parameters) and the Fig. 5 analogue."""
    tree = {}
    for r in results:
        tree[r.mode] = {
            "summary": r.summary(),
            "gains": r.gains,
            "pulse": _signals(r.pulse, r.reference_pulse_rad),
            "random": _signals(r.random, r.reference_random_rad),
        }
    params = {
        "modes": [r.mode for r in results],
        "references": {r.mode: r.reference for r in results},
        "gains": {r.mode: r.gains for r in results},
        "dt_s": float(results[0].pulse.t_s[1]),
    }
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
        "right_hand_force_world": Signal(
            h.hand_force_right_world_n, "N", "force of the rim on the right hand, world frame"
        ),
        "joint_torque": Signal(h.joint_torque_nm, "N m", "arm joint torques, model order"),
    }


def table(results: list[ModeResult]) -> str:
    """The text table of fitted against reference impedances."""
    lines = [
        f"{'mode':8s} {'':9s} {'J_hm':>8s} {'B_hm':>8s} {'K_hm':>8s} {'f_n':>6s} "
        f"{'zeta':>5s} {'fit VAF':>8s} {'NRMSE':>6s}",
        f"{'':8s} {'':9s} {'[kg m2]':>8s} {'[Nms/r]':>8s} {'[Nm/r]':>8s} {'[Hz]':>6s}",
    ]
    for r in results:
        f, ref = r.fitted, r.reference
        lines.append(
            f"{r.mode:8s} {'simulated':9s} {f.inertia_kgm2:8.3f} "
            f"{f.damping_nms_per_rad:8.3f} {f.stiffness_nm_per_rad:8.2f} "
            f"{f.natural_frequency_hz:6.2f} {f.damping_ratio:5.2f} {r.fit_vaf:8.4f} "
            f"{r.nrmse_random:6.2f}"
        )
        lines.append(
            f"{'':8s} {'P&C est.':9s} {ref.inertia_kgm2:8.3f} "
            f"{ref.damping_nms_per_rad:8.3f} {ref.stiffness_nm_per_rad:8.2f} "
            f"{ref.natural_frequency_hz:6.2f} {ref.damping_ratio:5.2f}"
        )
        lines.append(
            f"{'':8s} K/B = {f.stiffness_nm_per_rad / f.damping_nms_per_rad:.3f} 1/s "
            f"(K_P/K_D = {r.gains.kp_per_s2 / r.gains.kd_per_s:.3f}); "
            f"{r.sim_time_s:.0f} s simulated in {r.wall_time_s:.2f} s"
        )
    return "\n".join(lines)


def validate_impedance(
    mode: str = "both",
    dt_s: float = DEFAULT_DT_S,
    out: str | Path | None = None,
    spec_path: Path | None = None,
) -> tuple[list[ModeResult], list[Path]]:
    """``humads validate-impedance``: check every input, fit eq. 8 to the simulated arms in
    each mode (``"both"``: relaxed first, then tense) and write the outputs into ``out``.

    Args:
        mode: A key of ``DRIVER_MODES`` or ``"both"``.
        dt_s: Physics step [s].
        out: Folder for impedance_validation.h5 and .png; None writes nothing.
        spec_path: Reference/disturbance TOML (default: the bundled one).

    Returns:
        The results per mode and the files written.
    """
    check_dt(dt_s)
    spec = load_validation_spec(spec_path)
    spec.disturbance.check_for_dt(dt_s, f"{spec.source}: disturbance")
    modes = list(DRIVER_MODES) if mode == "both" else [mode]
    modes.sort(key=lambda m: m != "relaxed")
    missing = [m for m in modes if m not in spec.references]
    if missing:
        raise InputError(
            f"{spec.source}: no [reference.{missing[0]}] table; allowed: a spec with a "
            f"reference for every mode validated ({', '.join(modes)}), or --mode "
            f"{' / '.join(spec.references)}"
        )
    prepared = validation_plant(dt_s)  # every input is checked before the folder is touched
    if out is None:
        return validate(modes, dt_s, spec_path, prepared), []
    with output_folder(out) as folder:
        results = validate(modes, dt_s, spec_path, prepared)
        return results, write_outputs(results, folder)
