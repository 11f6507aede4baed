"""Vehicle dynamics: the paper's "Vehicle Dynamics" block (Sec. II.E).

Lateral motion is the linear two-wheel (bicycle) model in Abe's notation (BACKGROUND, Abe, *Vehicle
Handling Dynamics*, 2015), with K_f, K_r the cornering stiffness of ONE tyre (hence the factors 2)::

    m V (beta' + r) = -2 K_f (beta + l_f r / V - delta_f) - 2 K_r (beta - l_r r / V)
    I_z r'          = -2 l_f K_f (beta + l_f r / V - delta_f) + 2 l_r K_r (beta - l_r r / V)
    delta_f = delta_sw / n

Longitudinal motion is a point mass driven by a pedal map (see :func:`pedal_force_n`) against
rolling resistance and aerodynamic drag: ``m V' = F_pedal(delta_p) - c_rr m g - 0.5 rho C_d A V^2``.
Longitudinal and lateral motion are decoupled (no tyre-force drag, no load transfer), as in the
linear model.

External lateral force ``F_ext`` [N] (at the CG, along the body y axis) and yaw moment ``M_ext``
[N m] (e.g. a crosswind gust, :mod:`humads_pin.blocks.crosswind`) are optional inputs of
:meth:`Vehicle.step`, added to the tyre forces: ``m V (beta' + r) = F_yf + F_yr + F_ext``,
``I_z r' = l_f F_yf - l_r F_yr + M_ext``. They default to 0, which leaves every result
bit-identical.

Road-frame kinematics use the exact trigonometric form ``x' = V cos(psi + beta)``,
``y' = V sin(psi + beta)``, ``psi' = r``; it costs nothing extra and stays right for any heading.
(The driver's forward-gaze predictor in :mod:`humads_pin.blocks.reasoning` keeps Abe's
small-angle form, as the paper does.)

State vector order, see :data:`STATE_NAMES`:
``[x_m, y_m, psi_rad, beta_rad, yaw_rate_radps, speed_mps]``. Sign convention: x forward along
the road, y to the left, psi/beta/r/delta positive counter-clockwise (left turn).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import ClassVar

import numpy as np

from humads_pin.core.config import unknown_key
from humads_pin.core.errors import InputError, Range, SimulationError, check_positive, check_ranges
from humads_pin.kernels.bicycle import pedal_force as _pedal_kernel
from humads_pin.kernels.bicycle import rates as _rates_kernel
from humads_pin.kernels.bicycle import rk4_step as _rk4_kernel
from humads_pin.kernels.bicycle import tyre_forces
from humads_pin.kernels.tyre import FIALA, MAGIC_FORMULA

_tyre_forces = tyre_forces.py_func
# The pedal map's kernel's Python source (the compiled loop inlines the kernel itself).
_pedal_force = _pedal_kernel.py_func

#: Order of the entries of :attr:`Vehicle.state` and of :meth:`Vehicle.derivatives`.
STATE_NAMES = ("x_m", "y_m", "psi_rad", "beta_rad", "yaw_rate_radps", "speed_mps")

#: Standard gravity [m/s^2].
G_MPS2 = 9.80665

#: The model divides by V; below this speed [m/s] a run is stopped with :class:`SimulationError`.
MIN_SPEED_MPS = 0.5

#: Explicit RK4 is stable for real eigenvalues with |lambda dt| < 2.785; this keeps a margin.
RK4_STABILITY_LIMIT = 2.5

# Fields that may be zero: the resistance terms (switching them off is a valid idealisation).
_ZERO_ALLOWED = frozenset(
    {
        "rolling_resistance_coeff",
        "air_density_kg_per_m3",
        "drag_area_m2",
        # the nonlinear model's: no lag, all drive or brake on one axle, no roll transfer
        "relaxation_length_front_m",
        "relaxation_length_rear_m",
        "drive_front_share",
        "brake_front_share",
        "roll_stiffness_front_share",
    }
)

#: Tyre models of the nonlinear vehicle (``[vehicle.tyre] model``), ids of kernels/tyre.py.
TYRE_MODELS = {"magic_formula": MAGIC_FORMULA, "fiala": FIALA}


@dataclass(frozen=True)
class TyreParams:
    """The nonlinear vehicle's tyre (``[vehicle.tyre]``): the lateral Magic Formula of
    commonroad-vehicle-models (kernels/tyre.py), coefficient names as its
    ``parameters_tire.yaml``, so that file's table loads as it is, or the brush (Fiala) model.

    Defaults: CommonRoad's tyre set (Althoff & Wuersching, "CommonRoad: Vehicle Models", 2020,
    Tab. 7, "from the ADAMS handbook"; package commonroad-vehicle-models 3.0.2, BSD 3-clause),
    PUBLISHED there. Only the pure-slip lateral coefficients (``p_*y*``) are used: the
    longitudinal (``p_*x*``) and combined-slip (``r_*``) ones are accepted so the table loads
    whole, and ignored (the model has no longitudinal slip; docs/model.md).
    """

    #: A key of :data:`TYRE_MODELS`: "magic_formula" or "fiala" (mu = p_dy1, cornering
    #: stiffness the vehicle's ``cornering_stiffness_*_n_per_rad``).
    model: str = "magic_formula"
    #: Camber [rad]. ESTIMATE: 0 (CommonRoad's single-track models use 0).
    camber_rad: float = 0.0
    p_cx1: float = 1.6411
    p_dx1: float = 1.1739
    p_dx3: float = 0.0
    p_ex1: float = 0.46403
    p_kx1: float = 22.303
    p_hx1: float = 0.0012297
    p_vx1: float = -8.8098e-06
    r_bx1: float = 13.276
    r_bx2: float = -13.778
    r_cx1: float = 1.2568
    r_ex1: float = 0.65225
    r_hx1: float = 0.0050722
    #: Shape factor C_y [-].
    p_cy1: float = 1.3507
    #: Lateral friction mu_y [-].
    p_dy1: float = 1.0489
    #: Variation of mu_y with camber squared [1/rad^2].
    p_dy3: float = -2.8821
    #: Curvature E_y [-].
    p_ey1: float = -0.0074722
    #: Cornering stiffness / F_z [1/rad] (negative: CommonRoad's slip sign).
    p_ky1: float = -21.92
    p_hy1: float = 0.0026747
    p_hy3: float = 0.031415
    p_vy1: float = 0.037318
    p_vy3: float = -0.32931
    r_by1: float = 7.1433
    r_by2: float = 9.1916
    r_by3: float = -0.027856
    r_cy1: float = 1.0719
    r_ey1: float = -0.27572
    r_hy1: float = 5.7448e-06
    r_vy1: float = -0.027825
    r_vy3: float = -0.27568
    r_vy4: float = 12.12
    r_vy5: float = 1.9
    r_vy6: float = -10.704

    #: Plausible range of each coefficient the model uses (the pure lateral slip ones), checked
    #: by name. ESTIMATE: published passenger-car and truck sets lie well inside (CommonRoad's
    #: Tab. 7; Pacejka, "Tyre and Vehicle Dynamics", 2012, Tab. 4.1); the curvature's bound
    #: E_y <= 1 is the formula's own (beyond it the force turns back before the peak; Pacejka
    #: sec. 4.3.2). A value outside is a typo or a unit error, not a tyre.
    RANGES: ClassVar[dict[str, Range]] = {
        "camber_rad": (-0.5, 0.5, "rad", "a wheel's camber"),
        "p_cy1": (0.1, 3.0, "", "shape factor C_y"),
        "p_dy1": (0.05, 3.0, "", "lateral friction mu_y, ice to racing slicks"),
        "p_dy3": (-50.0, 50.0, "1/rad^2", ""),
        "p_ey1": (-20.0, 1.0, "", "curvature E_y, at most 1"),
        "p_ky1": (-200.0, -0.5, "1/rad", "cornering stiffness / load, CommonRoad's slip sign"),
        "p_hy1": (-0.5, 0.5, "rad", "horizontal shift"),
        "p_hy3": (-10.0, 10.0, "", ""),
        "p_vy1": (-1.0, 1.0, "", "vertical shift / load"),
        "p_vy3": (-20.0, 20.0, "", ""),
    }

    def __post_init__(self) -> None:
        if self.model not in TYRE_MODELS:
            raise unknown_key("vehicle.tyre.model", self.model, TYRE_MODELS, what="tyre model")
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name != "model" and not (isinstance(v, float) and math.isfinite(v)):
                raise InputError(
                    f"vehicle.tyre.{f.name}={v!r} is invalid: allowed: a finite number"
                )
        if not (self.p_cy1 > 0.0 and self.p_dy1 > 0.0 and self.p_ky1 < 0.0):
            raise InputError(
                f"vehicle.tyre: p_cy1={self.p_cy1!r}, p_dy1={self.p_dy1!r}, p_ky1={self.p_ky1!r} "
                "are invalid: allowed: p_cy1 > 0, p_dy1 > 0, p_ky1 < 0 (CommonRoad's slip sign)"
            )
        check_ranges(self, self.RANGES)

    @property
    def friction_coefficient(self) -> float:
        """mu_y = p_dy1 (1 - p_dy3 gamma^2) [-]: the peak force over the load."""
        return self.p_dy1 * (1.0 - self.p_dy3 * self.camber_rad**2)

    def kernel_tuple(self) -> tuple[float, ...]:
        """The tuple ``tp`` of :func:`humads_pin.kernels.tyre.tyre_lateral`."""
        return (
            self.p_cy1, self.p_dy1, self.p_dy3, self.p_ey1, self.p_ky1, self.p_hy1,
            self.p_hy3, self.p_vy1, self.p_vy3, self.camber_rad,
        )  # fmt: skip


@dataclass(frozen=True)
class VehicleParams:
    """Vehicle parameters in SI units.

    Defaults: Abe's example car (BACKGROUND) plus ESTIMATE longitudinal terms.

    The paper takes its vehicle from Kimpara 2019, whose table was not available
    (docs/literature.md).
    """

    mass_kg: float = 1500.0  # BACKGROUND, Abe example car
    yaw_inertia_kgm2: float = 2500.0  # BACKGROUND, Abe example car
    lf_m: float = 1.1  # CG to front axle, BACKGROUND, Abe example car
    lr_m: float = 1.6  # CG to rear axle, BACKGROUND, Abe example car
    cornering_stiffness_front_n_per_rad: float = 55_000.0  # per tyre, BACKGROUND, Abe example car
    cornering_stiffness_rear_n_per_rad: float = 60_000.0  # per tyre, BACKGROUND, Abe example car
    # ESTIMATE: passenger cars use 14-18; the CJME 2020 column model (PUBLISHED) uses 16.5.
    steering_ratio: float = 16.0
    # ESTIMATE: 0-100 km/h in about 9 s (mid-size sedan) averages ~3 m/s^2 at full accelerator.
    max_drive_accel_mps2: float = 3.0
    # ESTIMATE: full braking on dry asphalt reaches ~0.8 g.
    max_brake_accel_mps2: float = 8.0
    # ESTIMATE: typical passenger-car tyre on asphalt, 0.010-0.015.
    rolling_resistance_coeff: float = 0.012
    # ESTIMATE: sea-level air at ~20 degC.
    air_density_kg_per_m3: float = 1.2
    # ESTIMATE: C_d ~0.30 x frontal area ~2.2 m^2 for a mid-size sedan.
    drag_area_m2: float = 0.65
    # ESTIMATE: overall width (no mirrors) and length of a mid-size sedan (~1.8 m x ~4.8 m);
    # Abe's example car gives no body dimensions. Used for cone and lane-edge scoring only.
    width_m: float = 1.8
    length_m: float = 4.8
    # --- the model and the nonlinear single-track model's parameters (issue 17) ------------
    #: The vehicle model, a key of blocks/vehicles.py VEHICLE_MODELS: "linear" (the paper's
    #: bicycle, default) or "single_track" (nonlinear tyres, blocks/single_track.py).
    model: str = "linear"
    #: The parameter set this table started from (``[vehicle] params``, a file of
    #: scenarios/vehicles/), "" for these defaults; kept for provenance.
    params: str = ""
    # The rest is used by the single-track model only; for Abe's car all ESTIMATE.
    #: CG height [m]. ESTIMATE: mid-size sedan ~0.55 m.
    cg_height_m: float = 0.55
    #: Front and rear track [m]. ESTIMATE: mid-size sedan ~1.55 m.
    track_front_m: float = 1.55
    track_rear_m: float = 1.55
    #: Front axle's share of the roll stiffness (of the lateral load transfer) [-]. ESTIMATE:
    #: front-biased, as usual for understeer, 0.55.
    roll_stiffness_front_share: float = 0.55
    #: Tyre relaxation lengths [m]; 0 = no lag. ESTIMATE: of the order of the wheel radius,
    #: Pacejka's rule of thumb (BACKGROUND, Pacejka 2012 via secondary sources), 0.3 m.
    relaxation_length_front_m: float = 0.3
    relaxation_length_rear_m: float = 0.3
    #: Share of the drive force on the front axle [-]. ESTIMATE: front-wheel drive (1).
    drive_front_share: float = 1.0
    #: Share of the brake force on the front axle [-]. ESTIMATE: 0.66 (CommonRoad's T_sb).
    brake_front_share: float = 0.66
    tyre: TyreParams = field(default_factory=TyreParams)

    #: Plausible range of each parameter, checked by name before anything derived from several
    #: of them (the RK4 speed bound, the stability factor). ESTIMATE: from a small city car to
    #: a loaded heavy truck with margin either side; a value outside is a typo or a unit error.
    RANGES: ClassVar[dict[str, Range]] = {
        "mass_kg": (50.0, 100_000.0, "kg", "a vehicle's mass"),
        "yaw_inertia_kgm2": (10.0, 1.0e7, "kg m^2", "a vehicle's yaw inertia"),
        "lf_m": (0.05, 15.0, "m", "centre of mass to front axle"),
        "lr_m": (0.05, 15.0, "m", "centre of mass to rear axle"),
        "cornering_stiffness_front_n_per_rad": (500.0, 2.0e6, "N/rad", "one front tyre"),
        "cornering_stiffness_rear_n_per_rad": (500.0, 2.0e6, "N/rad", "one rear tyre"),
        "steering_ratio": (1.0, 100.0, "", "hand-wheel angle / road-wheel angle"),
        "max_drive_accel_mps2": (0.0, 30.0, "m/s^2", ""),
        "max_brake_accel_mps2": (0.0, 30.0, "m/s^2", ""),
        "rolling_resistance_coeff": (0.0, 0.5, "", ""),
        "air_density_kg_per_m3": (0.0, 5.0, "kg/m^3", ""),
        "drag_area_m2": (0.0, 50.0, "m^2", ""),
        "width_m": (0.3, 5.0, "m", ""),
        "length_m": (0.5, 40.0, "m", ""),
        "cg_height_m": (0.1, 5.0, "m", "centre of mass height"),
        "track_front_m": (0.3, 5.0, "m", ""),
        "track_rear_m": (0.3, 5.0, "m", ""),
        "roll_stiffness_front_share": (0.0, 1.0, "", "front axle's share"),
        "relaxation_length_front_m": (0.0, 5.0, "m", ""),
        "relaxation_length_rear_m": (0.0, 5.0, "m", ""),
        "drive_front_share": (0.0, 1.0, "", "front axle's share"),
        "brake_front_share": (0.0, 1.0, "", "front axle's share"),
    }

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name in ("model", "params", "tyre"):
                continue
            check_positive(f.name, getattr(self, f.name), allow_zero=f.name in _ZERO_ALLOWED)
        check_ranges(self, {k: v for k, v in self.RANGES.items() if hasattr(self, k)})

    @property
    def wheelbase_m(self) -> float:
        """l = l_f + l_r [m]."""
        return self.lf_m + self.lr_m


#: 2004 Toyota Camry. PUBLISHED (IIHS): curb mass 1463 kg, wheelbase 2.72 m, 59/41 front/rear
#: weight split (l_f = 0.41 l, l_r = 0.59 l). ESTIMATE: I_z = m l_f l_r (radius of gyration^2 ~
#: l_f l_r; gives 2640 for Abe's car, close to its 2500); cornering stiffness unknown, Abe's values
#: reused. Longitudinal terms as the default.
CAMRY_2004 = VehicleParams(
    mass_kg=1463.0,
    yaw_inertia_kgm2=1463.0 * (0.41 * 2.72) * (0.59 * 2.72),
    lf_m=0.41 * 2.72,
    lr_m=0.59 * 2.72,
)


def pedal_force_n(params: VehicleParams, pedal_pct: float) -> float:
    """Longitudinal force [N] of the pedal stroke ``pedal_pct`` [%].

    ESTIMATE (no pedal curve available, Ho 2015 missing): linear in the stroke, positive =
    accelerator up to ``m * max_drive_accel`` at +100 %, negative = brake down to
    ``-m * max_brake_accel`` at -100 %. Strokes beyond +/-100 % saturate, as a real pedal does.
    """
    return float(
        _pedal_force(
            params.mass_kg,
            params.max_drive_accel_mps2,
            params.max_brake_accel_mps2,
            float(pedal_pct),
        )
    )


def resistance_force_n(params: VehicleParams, speed_mps: float) -> float:
    """Rolling resistance plus aerodynamic drag [N] opposing forward motion at ``speed_mps`` > 0."""
    v = float(speed_mps)
    return (
        params.rolling_resistance_coeff * params.mass_kg * G_MPS2
        + 0.5 * params.air_density_kg_per_m3 * params.drag_area_m2 * v * v
    )


def cruise_pedal_pct(params: VehicleParams, speed_mps: float) -> float:
    """Accelerator stroke [%] whose drive force balances the resistance at ``speed_mps``."""
    check_positive("speed_mps", speed_mps)
    pct = (
        100.0
        * resistance_force_n(params, speed_mps)
        / (params.mass_kg * params.max_drive_accel_mps2)
    )
    if pct > 100.0:
        raise InputError(
            f"speed_mps={speed_mps!r} is invalid: above the top speed of the pedal map"
        )
    return pct


def min_speed_for_step_mps(params: VehicleParams, dt_s: float) -> float:
    """Lowest speed [m/s] at which an RK4 step of ``dt_s`` [s] is stable for this car (the
    bound :meth:`Vehicle.step` enforces: its lateral eigenvalues grow like 1/V)."""
    kf2, kr2 = (
        2.0 * params.cornering_stiffness_front_n_per_rad,
        2.0 * params.cornering_stiffness_rear_n_per_rad,
    )
    lam_per_v = (kf2 + kr2) / params.mass_kg + (
        params.lf_m**2 * kf2 + params.lr_m**2 * kr2
    ) / params.yaw_inertia_kgm2
    return max(MIN_SPEED_MPS, dt_s * lam_per_v / RK4_STABILITY_LIMIT)


def stability_factor(params: VehicleParams) -> float:
    """Abe's stability factor A = -m (l_f K_f - l_r K_r) / (2 l^2 K_f K_r) [s^2/m^2].

    A > 0 means understeer.
    """
    p = params
    kf, kr, wb = (
        p.cornering_stiffness_front_n_per_rad,
        p.cornering_stiffness_rear_n_per_rad,
        p.wheelbase_m,
    )
    return -p.mass_kg * (p.lf_m * kf - p.lr_m * kr) / (2.0 * wb * wb * kf * kr)


def steady_state_yaw_rate_gain(params: VehicleParams, speed_mps: float) -> float:
    """Steady-state r / delta_f = V / (l (1 + A V^2)) [1/s] at constant speed."""
    v = check_positive("speed_mps", speed_mps)
    return v / (params.wheelbase_m * (1.0 + stability_factor(params) * v * v))


def understeer_gradient(params: VehicleParams) -> float:
    """Understeer gradient K = A l [rad/(m/s^2)].

    Steady state: delta_f = l / R + K a_y, with a_y = V^2 / R.
    """
    return stability_factor(params) * params.wheelbase_m


def state_space(
    params: VehicleParams, speed_mps: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C, D) of the lateral model at constant speed.

    State [beta, r], input delta_f, output [beta, r] (C = I, D = 0).
    """
    v = check_positive("speed_mps", speed_mps)
    p = params
    kf2, kr2 = (
        2.0 * p.cornering_stiffness_front_n_per_rad,
        2.0 * p.cornering_stiffness_rear_n_per_rad,
    )
    m, iz, lf, lr = p.mass_kg, p.yaw_inertia_kgm2, p.lf_m, p.lr_m
    a = np.array(
        [
            [-(kf2 + kr2) / (m * v), -1.0 - (lf * kf2 - lr * kr2) / (m * v * v)],
            [-(lf * kf2 - lr * kr2) / iz, -(lf * lf * kf2 + lr * lr * kr2) / (iz * v)],
        ]
    )
    b = np.array([[kf2 / (m * v)], [lf * kf2 / iz]])
    return a, b, np.eye(2), np.zeros((2, 1))


def _check_inputs(
    t_s: float | None, delta_sw: float, pedal: float, force: float, moment: float
) -> None:
    if not (
        math.isfinite(delta_sw)
        and math.isfinite(pedal)
        and math.isfinite(force)
        and math.isfinite(moment)
    ):
        where = "" if t_s is None else f"at t={t_s:.6g} s: "
        raise SimulationError(
            f"{where}non-finite input delta_sw={delta_sw!r} rad, pedal={pedal!r} %, "
            f"lateral force={force!r} N, yaw moment={moment!r} N m"
        )


class Vehicle:
    """Bicycle model with pedal-driven speed, integrated by fixed-step classical RK4.

    RK4 because at the outer-loop step (20 ms; lambda dt ~ 0.3 at 11 m/s) its 4th-order error is
    negligible, and it needs no Jacobian; the only stiff modes are the lateral ones at very low
    speed (|lambda| ~ 330/V 1/s for the default car), which :meth:`step` checks against the RK4
    stability limit. The state is held as plain Python floats: for six states that is several times
    faster than tiny NumPy arrays. Inputs are held constant over a step (zero-order hold), as the
    controller updates them once per step.
    """

    __slots__ = (
        "_beta",
        "_compiled",
        "_f_rr",
        "_inv_ratio",
        "_iz",
        "_k_aero",
        "_kf2",
        "_kr2",
        "_lam_per_v",
        "_lf",
        "_lr",
        "_m",
        "_p",
        "_psi",
        "_r",
        "_v",
        "_x",
        "_y",
        "params",
        "t_s",
    )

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
        self._kf2 = 2.0 * p.cornering_stiffness_front_n_per_rad
        self._kr2 = 2.0 * p.cornering_stiffness_rear_n_per_rad
        self._m, self._iz, self._lf, self._lr = p.mass_kg, p.yaw_inertia_kgm2, p.lf_m, p.lr_m
        self._inv_ratio = 1.0 / p.steering_ratio
        self._f_rr = p.rolling_resistance_coeff * p.mass_kg * G_MPS2
        self._k_aero = 0.5 * p.air_density_kg_per_m3 * p.drag_area_m2
        # |trace of A| * V: bounds the magnitude of the (real, low-speed) lateral eigenvalues.
        self._lam_per_v = (self._kf2 + self._kr2) / self._m + (
            self._lf**2 * self._kf2 + self._lr**2 * self._kr2
        ) / self._iz
        self.set_state((x_m, y_m, psi_rad, beta_rad, yaw_rate_radps, speed_mps), t_s=t_s)
        # The RK4 step of kernels/bicycle.py: compiled=True runs it compiled with numba, False
        # its Python source (py_func, the readable reference), the same arithmetic.
        self._p = (self._kf2, self._kr2, self._lf, self._lr, self._m, self._iz, self._f_rr,
                   self._k_aero)  # fmt: skip
        self._compiled = _rk4_kernel if compiled else _rk4_kernel.py_func

    def set_state(self, state: np.ndarray | tuple[float, ...], *, t_s: float | None = None) -> None:
        """Overwrite the state (order :data:`STATE_NAMES`) and optionally the time [s]."""
        x, y, psi, beta, r, v = (float(s) for s in state)
        if not math.isfinite(x + y + psi + beta + r + v):
            raise InputError(f"state={tuple(state)!r} is invalid: allowed values are finite")
        if v <= MIN_SPEED_MPS:
            raise InputError(
                f"speed_mps={v!r} is invalid: allowed values are > {MIN_SPEED_MPS} m/s"
            )
        self._x, self._y, self._psi, self._beta, self._r, self._v = x, y, psi, beta, r, v
        if t_s is not None:
            self.t_s = float(t_s)

    @property
    def compiled(self) -> bool:
        """Whether :meth:`step` runs the RK4 kernel compiled (else its Python source)."""
        return self._compiled is _rk4_kernel

    @property
    def kernel_parameters(self) -> tuple[float, ...]:
        """The RK4 kernel's parameter tuple (kernels/bicycle.py): 2 K_f, 2 K_r [N/rad], l_f,
        l_r [m], m [kg], I_z [kg m^2], rolling resistance [N], 0.5 rho C_d A [kg/m]."""
        return self._p

    @property
    def rk4_bound_per_speed(self) -> float:
        """|trace A| V [m/s^2]: the lateral eigenvalues' bound times the speed; :meth:`step`
        refuses a step dt [s] with dt times this above RK4_STABILITY_LIMIT V (RK4 stability)."""
        return float(self._lam_per_v)

    @property
    def state(self) -> np.ndarray:
        """Copy of the state, order :data:`STATE_NAMES`."""
        return np.array((self._x, self._y, self._psi, self._beta, self._r, self._v))

    x_m = property(lambda self: self._x, doc="Longitudinal road position [m].")
    y_m = property(lambda self: self._y, doc="Lateral road position [m], left positive.")
    psi_rad = property(lambda self: self._psi, doc="Heading (yaw angle) [rad].")
    beta_rad = property(lambda self: self._beta, doc="Body side-slip angle at the CG [rad].")
    yaw_rate_radps = property(lambda self: self._r, doc="Yaw rate r [rad/s].")
    speed_mps = property(lambda self: self._v, doc="Speed V [m/s].")

    def _rates(
        self,
        psi: float,
        beta: float,
        r: float,
        v: float,
        delta_f: float,
        f_pedal: float,
        f_ext: float = 0.0,
        m_ext: float = 0.0,
    ) -> tuple[float, float, float, float, float, float]:
        return _rates_kernel(
            psi, beta, r, v, delta_f, f_pedal, f_ext, m_ext, self._kf2, self._kr2, self._lf,
            self._lr, self._m, self._iz, self._f_rr, self._k_aero,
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
        """d(state)/dt for wheel angle ``delta_sw_rad`` [rad] and pedal stroke ``pedal_pct`` [%].

        ``lateral_force_n`` [N] and ``yaw_moment_nm`` [N m] are external loads at the CG.
        """
        _, _, psi, beta, r, v = (float(s) for s in state)
        _check_inputs(None, delta_sw_rad, pedal_pct, lateral_force_n, yaw_moment_nm)
        if not v > MIN_SPEED_MPS:
            raise SimulationError(
                f"speed V={v!r} m/s is at or below {MIN_SPEED_MPS} m/s; the model divides by V"
            )
        f_pedal = pedal_force_n(self.params, pedal_pct)
        return np.array(
            self._rates(
                psi,
                beta,
                r,
                v,
                delta_sw_rad * self._inv_ratio,
                f_pedal,
                float(lateral_force_n),
                float(yaw_moment_nm),
            )
        )

    def lateral_acceleration_mps2(
        self, delta_sw_rad: float, *, lateral_force_n: float = 0.0
    ) -> float:
        """Lateral acceleration a_y = V (beta' + r) = (F_yf + F_yr + F_ext) / m [m/s^2] now.

        The acceleration normal to the velocity (equal to the body-lateral one in the small-angle
        model), for the current state and the inputs that will be held over the next step.

        Args:
            delta_sw_rad: Steering-wheel angle [rad].
            lateral_force_n: External lateral force [N].
        """
        _check_inputs(None, delta_sw_rad, 0.0, lateral_force_n, 0.0)
        delta_f = delta_sw_rad * self._inv_ratio
        # The kernel's Python source: called every outer step, where numba's dispatch (eight
        # float arguments) would cost more than the arithmetic; the same numbers.
        fyf, fyr = _tyre_forces(
            self._beta, self._r, self._v, delta_f, self._kf2, self._kr2, self._lf, self._lr
        )
        return (fyf + fyr + float(lateral_force_n)) / self._m

    def front_lateral_force_n(self, steer_sw_rad: float) -> float:
        """Lateral force of both front tyres [N] at the current state with the angle
        ``steer_sw_rad`` [rad, hand-wheel units] (the steering system's aligning moment)."""
        fyf, _ = _tyre_forces(
            self._beta, self._r, self._v, steer_sw_rad * self._inv_ratio, self._kf2, self._kr2,
            self._lf, self._lr,
        )  # fmt: skip
        return float(fyf)

    def front_slip_angle_rad(self, steer_sw_rad: float) -> float:
        """Front slip angle alpha_f = delta_f - beta - l_f r / V [rad] at the current state with
        the angle ``steer_sw_rad`` [rad, hand-wheel units]."""
        return steer_sw_rad * self._inv_ratio - self._beta - self._lf * self._r / self._v

    def step(
        self,
        dt_s: float,
        delta_sw_rad: float,
        pedal_pct: float,
        *,
        lateral_force_n: float = 0.0,
        yaw_moment_nm: float = 0.0,
    ) -> None:
        """Advance the state and time by ``dt_s`` with inputs held constant over the step.

        Args:
            dt_s: Step [s].
            delta_sw_rad: Steering-wheel angle [rad].
            pedal_pct: Pedal stroke [%].
            lateral_force_n: External lateral force at the CG [N], left positive (default 0).
            yaw_moment_nm: External yaw moment [N m], counter-clockwise positive (default 0).
        """
        _check_inputs(self.t_s, delta_sw_rad, pedal_pct, lateral_force_n, yaw_moment_nm)
        f_ext, m_ext = float(lateral_force_n), float(yaw_moment_nm)
        if not dt_s > 0.0:
            raise InputError(f"dt_s={dt_s!r} is invalid: allowed values are > 0")
        v = self._v
        if dt_s * self._lam_per_v > RK4_STABILITY_LIMIT * v:
            raise SimulationError(
                f"at t={self.t_s:.6g} s: the car's step dt_s={dt_s!r} s (in a run "
                f"simulation.dt_s x simulation.outer_every) is too large for RK4 at "
                f"V={v:.3g} m/s; allowed at this speed: a step <= "
                f"{RK4_STABILITY_LIMIT * v / self._lam_per_v:.3g} s"
            )
        delta_f = delta_sw_rad * self._inv_ratio
        f_pedal = pedal_force_n(self.params, pedal_pct)
        self._x, self._y, self._psi, self._beta, self._r, self._v = self._compiled(
            (self._x, self._y, self._psi, self._beta, self._r, v),
            dt_s, delta_f, f_pedal, f_ext, m_ext, self._p,
        )  # fmt: skip
        self._after_step(dt_s)

    def _after_step(self, dt_s: float) -> None:
        """Advance the time and check the new state."""
        v = self._v
        self.t_s += dt_s
        # One isfinite on the sum catches any NaN/inf in the state.
        if not math.isfinite(self._x + self._y + self._psi + self._beta + self._r + v):
            raise SimulationError(
                f"at t={self.t_s:.6g} s: vehicle state became non-finite: {tuple(self.state)}"
            )
        if v <= MIN_SPEED_MPS:
            raise SimulationError(
                f"at t={self.t_s:.6g} s: speed V={v:.4g} m/s fell to <= {MIN_SPEED_MPS} m/s; "
                "the bicycle model divides by V"
            )
