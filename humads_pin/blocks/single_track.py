"""The nonlinear single-track vehicle (``[vehicle] model = "single_track"``).

Beside the paper's linear bicycle (:mod:`humads_pin.blocks.vehicle`, still the default), the
same six states (x, y, psi, beta, r, V) plus the two lagged slip angles of the tyres'
relaxation, with the exact trigonometric body equations of CommonRoad's single-track drift
model, nonlinear tyres with a friction limit (the Magic Formula of commonroad-vehicle-models or
the brush model) and the longitudinal and lateral load transfer: all written once in
:mod:`humads_pin.kernels.single_track` and :mod:`humads_pin.kernels.tyre`, which this block
runs compiled (numba) or as their Python source (``compiled=False``, the reference engine).

The pedal map and the resistance are the linear model's (:func:`pedal_force_n`,
:func:`resistance_force_n`); the pedal force is split between the axles as drive
(``drive_front_share``) or brake (``brake_front_share``) force along the wheels. There is no
longitudinal slip: each tyre carries the drive or brake force asked of it up to its friction
circle, and its lateral force shrinks by sqrt(1 - (F_x / mu F_z)^2) (docs/model.md).

The interface is the linear model's: :meth:`step` takes the HAND-WHEEL angle (the road-wheel
angle is it over ``steering_ratio``); :meth:`front_lateral_force_n` and
:meth:`front_slip_angle_rad` give the front axle's force and slip for the steering's
self-aligning moment.
"""

from __future__ import annotations

import math

import numpy as np

from humads_pin.blocks.vehicle import (
    G_MPS2,
    MIN_SPEED_MPS,
    RK4_STABILITY_LIMIT,
    TYRE_MODELS,
    VehicleParams,
    pedal_force_n,
)
from humads_pin.core.errors import InputError, SimulationError
from humads_pin.kernels.single_track import (
    acceleration_x,
    axle_drive_forces,
    axle_forces,
    rk4_step,
    substeps,
)
from humads_pin.kernels.single_track import rates as _rates

# The kernels' Python source where the block calls them once per outer step (numba's dispatch
# would cost more than the arithmetic); the compiled loop (sim/compiled_loop.py) calls the
# kernels themselves.
_axle_forces = axle_forces.py_func
_acceleration_x = acceleration_x.py_func
_axle_drive_forces = axle_drive_forces.py_func
_substeps = substeps.py_func


def kernel_params(params: VehicleParams, g_mps2: float = G_MPS2) -> tuple[float, ...]:
    """The parameter tuple ``p`` of kernels/single_track.py for ``params`` (gravity
    ``g_mps2`` [m/s^2])."""
    p = params
    return (
        p.mass_kg, p.yaw_inertia_kgm2, p.lf_m, p.lr_m, p.cg_height_m, g_mps2,
        p.track_front_m, p.track_rear_m, p.roll_stiffness_front_share,
        p.relaxation_length_front_m, p.relaxation_length_rear_m,
        p.rolling_resistance_coeff * p.mass_kg * G_MPS2,
        0.5 * p.air_density_kg_per_m3 * p.drag_area_m2,
        p.cornering_stiffness_front_n_per_rad, p.cornering_stiffness_rear_n_per_rad,
    )  # fmt: skip


def axle_cornering_stiffness_n_per_rad(params: VehicleParams) -> tuple[float, float]:
    """Front and rear axle cornering stiffness at zero slip and static load [N/rad]: the Magic
    Formula's B C D = |p_ky1| F_z, the brush model's 2 C per axle."""
    p = params
    if p.tyre.model == "fiala":
        return (
            2.0 * p.cornering_stiffness_front_n_per_rad,
            2.0 * p.cornering_stiffness_rear_n_per_rad,
        )
    w = p.mass_kg * G_MPS2 / p.wheelbase_m
    k = abs(p.tyre.p_ky1)
    return k * w * p.lr_m, k * w * p.lf_m


def _check_inputs(t_s: float | None, *values: float) -> None:
    if not all(math.isfinite(v) for v in values):
        where = "" if t_s is None else f"at t={t_s:.6g} s: "
        raise SimulationError(f"{where}non-finite vehicle input {values!r}")


class SingleTrackVehicle:
    """Nonlinear single-track model with pedal-driven speed, integrated by fixed-step RK4.

    The same constructor, state (order blocks/vehicle.py ``STATE_NAMES``), :meth:`step` and
    queries as :class:`humads_pin.blocks.vehicle.Vehicle`; where one RK4 step would be unstable
    (lateral modes at low speed, the tyres' lag at high speed) :meth:`step` takes equal
    sub-steps instead of refusing, so any speed above ``MIN_SPEED_MPS`` runs. The lagged slip
    angles are
    :attr:`slip_state_rad`. :attr:`peak_lateral_acceleration_mps2` keeps the largest
    |a_y| :meth:`lateral_acceleration_mps2` returned (the loop asks once per outer step), and
    :attr:`peak_tyre_lateral_acceleration_mps2` the largest of its tyres' share (without an
    external force such as a gust: the part friction limits).
    """

    def __init__(
        self,
        params: VehicleParams | None = None,
        *,
        speed_mps: float,
        x_m: float = 0.0,
        y_m: float = 0.0,
        psi_rad: float = 0.0,
        beta_rad: float = 0.0,
        yaw_rate_radps: float = 0.0,
        t_s: float = 0.0,
        compiled: bool = False,
    ) -> None:
        p = VehicleParams() if params is None else params
        self.params = p
        self._p = kernel_params(p)
        self._tp = p.tyre.kernel_tuple()
        self._kind = TYRE_MODELS[p.tyre.model]
        self._inv_ratio = 1.0 / p.steering_ratio
        cf, cr = axle_cornering_stiffness_n_per_rad(p)
        # |trace of A| * V of the linearised lateral model (as the linear Vehicle) bounds the
        # lateral eigenvalues; the relaxation adds V / sigma (checked in step).
        self._lam_per_v = (cf + cr) / p.mass_kg + (
            p.lf_m**2 * cf + p.lr_m**2 * cr
        ) / p.yaw_inertia_kgm2
        sig = [s for s in (p.relaxation_length_front_m, p.relaxation_length_rear_m) if s > 0.0]
        self._inv_sigma = 1.0 / min(sig) if sig else 0.0
        self._step = rk4_step if compiled else rk4_step.py_func
        self._rates = _rates if compiled else _rates.py_func
        self.peak_lateral_acceleration_mps2 = 0.0
        self.peak_tyre_lateral_acceleration_mps2 = 0.0
        self._pedal = 0.0
        self._s: tuple[float, float, float, float, float, float, float, float] = (0.0,) * 8
        self.t_s = float(t_s)
        self.set_state((x_m, y_m, psi_rad, beta_rad, yaw_rate_radps, speed_mps), t_s=t_s)

    def set_state(self, state: np.ndarray | tuple[float, ...], *, t_s: float | None = None) -> None:
        """Overwrite the state (order ``STATE_NAMES``) and optionally the time [s]; the lagged
        slip angles start at the kinematic ones (the tyres relaxed, as in steady motion)."""
        x, y, psi, beta, r, v = (float(s) for s in state)
        if not math.isfinite(x + y + psi + beta + r + v):
            raise InputError(f"state={tuple(state)!r} is invalid: allowed values are finite")
        if v <= MIN_SPEED_MPS:
            raise InputError(
                f"speed_mps={v!r} is invalid: allowed values are > {MIN_SPEED_MPS} m/s"
            )
        lf, lr = self.params.lf_m, self.params.lr_m
        # Without a wheel angle here, the front's kinematic slip at zero steer.
        vx, vy = v * math.cos(beta), v * math.sin(beta)
        af, ar = -math.atan((vy + lf * r) / vx), -math.atan((vy - lr * r) / vx)
        self._s = (x, y, psi, beta, r, v, af, ar)
        if t_s is not None:
            self.t_s = float(t_s)

    @property
    def state(self) -> np.ndarray:
        """Copy of (x, y, psi, beta, r, V), the linear model's order."""
        return np.array(self._s[:6])

    @property
    def slip_state_rad(self) -> tuple[float, float]:
        """The lagged front and rear slip angles [rad] (relaxation states)."""
        return self._s[6], self._s[7]

    x_m = property(lambda self: self._s[0], doc="Longitudinal road position [m].")
    y_m = property(lambda self: self._s[1], doc="Lateral road position [m], left positive.")
    psi_rad = property(lambda self: self._s[2], doc="Heading (yaw angle) [rad].")
    beta_rad = property(lambda self: self._s[3], doc="Body side-slip angle at the CG [rad].")
    yaw_rate_radps = property(lambda self: self._s[4], doc="Yaw rate r [rad/s].")
    speed_mps = property(lambda self: self._s[5], doc="Speed V [m/s].")

    @property
    def kernel_parameters(self) -> tuple[float, ...]:
        """The kernels' parameter tuple ``p`` (kernels/single_track.py, :func:`kernel_params`)."""
        return self._p

    @property
    def tyre(self) -> tuple[tuple[float, ...], int]:
        """The kernels' tyre tuple ``tp`` and tyre model id ``kind``."""
        return self._tp, self._kind

    @property
    def substep_rates_per_speed(self) -> tuple[float, float]:
        """What :meth:`step`'s sub-steps bound: |trace A| V of the lateral modes [m/s^2] and the
        tyres' lag 1 / sigma [1/m] (the eigenvalue bound is the larger of the first over V
        and V times the second)."""
        return float(self._lam_per_v), float(self._inv_sigma)

    @property
    def full_state(self) -> tuple[float, ...]:
        """(x, y, psi, beta, r, V, lagged front slip, lagged rear slip), :meth:`restore`'s."""
        return self._s

    @property
    def last_pedal_pct(self) -> float:
        """The pedal of the last :meth:`step` [%] (0 before it): the drive force's share of the
        friction circle in :meth:`lateral_acceleration_mps2`."""
        return self._pedal

    def restore(
        self,
        full_state: tuple[float, ...],
        *,
        t_s: float,
        pedal_pct: float,
        peaks: tuple[float, float],
    ) -> None:
        """Overwrite the whole state as :meth:`step` leaves it (the compiled loop's final
        state or its start): :attr:`full_state`, the time [s], :attr:`last_pedal_pct` [%] and
        the two peaks [m/s^2]."""
        x, y, psi, beta, r, v, af, ar = (float(c) for c in full_state)
        self._s = (x, y, psi, beta, r, v, af, ar)
        self.t_s, self._pedal = float(t_s), float(pedal_pct)
        self.peak_lateral_acceleration_mps2, self.peak_tyre_lateral_acceleration_mps2 = peaks

    def _long_forces(self, pedal_pct: float) -> tuple[float, float]:
        p = self.params
        f = pedal_force_n(p, pedal_pct)
        return _axle_drive_forces(f, p.drive_front_share, p.brake_front_share)

    def _a_x(self, v: float, fxf: float, fxr: float) -> float:
        return float(_acceleration_x(v, fxf, fxr, self._p))

    def _full_rates(
        self,
        state: tuple[float, ...],
        delta_sw_rad: float,
        pedal_pct: float,
        f_ext: float,
        m_ext: float,
    ) -> tuple[float, ...]:
        fxf, fxr = self._long_forces(pedal_pct)
        x, y, psi, beta, r, v, af, ar = (float(c) for c in state)
        s = (x, y, psi, beta, r, v, af, ar)
        return self._rates(
            s, delta_sw_rad * self._inv_ratio, fxf, fxr, f_ext, m_ext,
            self._a_x(s[5], fxf, fxr), self._p, self._tp, self._kind,
        )  # fmt: skip

    def derivatives(
        self,
        state: np.ndarray,
        delta_sw_rad: float,
        pedal_pct: float,
        *,
        lateral_force_n: float = 0.0,
        yaw_moment_nm: float = 0.0,
    ) -> np.ndarray:
        """d(state)/dt of (x, y, psi, beta, r, V) for a hand-wheel angle [rad] and pedal [%];
        the slip states are this vehicle's current ones. External loads as in :meth:`step`."""
        _check_inputs(None, delta_sw_rad, pedal_pct, lateral_force_n, yaw_moment_nm)
        st = tuple(float(s) for s in state)
        if not st[5] > MIN_SPEED_MPS:
            raise SimulationError(
                f"speed V={st[5]!r} m/s is at or below {MIN_SPEED_MPS} m/s; the model divides by V"
            )
        full = (*st[:6], self._s[6], self._s[7])
        d = self._full_rates(full, delta_sw_rad, pedal_pct, lateral_force_n, yaw_moment_nm)
        return np.array(d[:6])

    def _forces(self, steer_sw_rad: float) -> tuple[float, ...]:
        _, _, _, beta, r, v, af, ar = self._s
        # Coasting (a query does not know the pedal): no drive force, the resistance's a_x.
        a_x = self._a_x(v, 0.0, 0.0)
        return _axle_forces(
            beta, r, v, steer_sw_rad * self._inv_ratio, af, ar, 0.0, 0.0, a_x, self._p,
            self._tp, self._kind,
        )  # fmt: skip

    def front_lateral_force_n(self, steer_sw_rad: float) -> float:
        """Front axle lateral force [N] (wheel frame, left positive) at the current state for
        the hand-wheel angle ``steer_sw_rad`` [rad]."""
        return float(self._forces(steer_sw_rad)[0])

    def front_slip_angle_rad(self, steer_sw_rad: float) -> float:
        """Front slip angle the tyres see [rad] (ours: positive gives a left force)."""
        return float(self._forces(steer_sw_rad)[4])

    def lateral_acceleration_mps2(
        self, delta_sw_rad: float, *, lateral_force_n: float = 0.0
    ) -> float:
        """Acceleration normal to the velocity, V (beta' + r) [m/s^2], now, for a hand-wheel
        angle [rad] held over the next step, an external lateral force [N] and the pedal of the
        last step (the drive force's share of the friction circle); also kept in
        :attr:`peak_lateral_acceleration_mps2` (its largest magnitude so far)."""
        _check_inputs(None, delta_sw_rad, lateral_force_n)
        # The pedal of the last step (the loop asks before it passes this step's pedal).
        d = self._full_rates(self._s, delta_sw_rad, self._pedal, float(lateral_force_n), 0.0)
        v, r, beta = self._s[5], self._s[4], self._s[3]
        a_y = v * (d[3] + r)
        self.peak_lateral_acceleration_mps2 = max(self.peak_lateral_acceleration_mps2, abs(a_y))
        # The tyres' share: without the external force's component normal to the velocity.
        a_tyres = a_y - float(lateral_force_n) * math.cos(beta) / self._p[0]
        self.peak_tyre_lateral_acceleration_mps2 = max(
            self.peak_tyre_lateral_acceleration_mps2, abs(a_tyres)
        )
        return a_y

    def step(
        self,
        dt_s: float,
        delta_sw_rad: float,
        pedal_pct: float,
        *,
        lateral_force_n: float = 0.0,
        yaw_moment_nm: float = 0.0,
    ) -> None:
        """Advance the state and time by ``dt_s`` [s] with inputs held over the step.

        Args:
            dt_s: Step [s].
            delta_sw_rad: Hand-wheel angle [rad] (road wheels: over ``steering_ratio``).
            pedal_pct: Pedal stroke [%].
            lateral_force_n: External lateral force at the CG [N], left positive.
            yaw_moment_nm: External yaw moment [N m], counter-clockwise positive.
        """
        _check_inputs(self.t_s, delta_sw_rad, pedal_pct, lateral_force_n, yaw_moment_nm)
        if not dt_s > 0.0:
            raise InputError(f"dt_s={dt_s!r} is invalid: allowed values are > 0")
        v = self._s[5]
        # Sub-steps where one RK4 step of dt_s would be unstable (the kernel says why).
        n = _substeps(dt_s, self._lam_per_v, v, self._inv_sigma, RK4_STABILITY_LIMIT)
        h = dt_s / n
        fxf, fxr = self._long_forces(pedal_pct)
        self._pedal = float(pedal_pct)
        s = self._s
        for _ in range(n):
            s = self._step(
                s, h, delta_sw_rad * self._inv_ratio, fxf, fxr, float(lateral_force_n),
                float(yaw_moment_nm), self._p, self._tp, self._kind,
            )  # fmt: skip
        self._s = s
        self.t_s += dt_s
        if not math.isfinite(sum(self._s)):
            raise SimulationError(
                f"at t={self.t_s:.6g} s: vehicle state became non-finite: {self._s}"
            )
        if self._s[5] <= MIN_SPEED_MPS:
            raise SimulationError(
                f"at t={self.t_s:.6g} s: speed V={self._s[5]:.4g} m/s fell to <= "
                f"{MIN_SPEED_MPS} m/s; the single-track model divides by V"
            )


def warm_up() -> None:
    """Compile (or load from numba's cache) the single-track RK4 step, once."""
    p = kernel_params(VehicleParams())
    tp = VehicleParams().tyre.kernel_tuple()
    for kind in TYRE_MODELS.values():
        rk4_step(
            (0.0, 0.0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0), 0.02, 0.0, 0.0, 0.0, 0.0, 0.0, p, tp, kind
        )
