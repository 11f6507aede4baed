"""The steering system between hand wheel and tyres (``[steering] model``): the diagram's
``steering`` block and its parameters.

- ``"paper"`` (the default): the paper's column, a spring-damper from the hand wheel to ground
  (eq. 7, ``[column]``); the car steers with the hand-wheel angle. Bit for bit the paper's.
- ``"eps"``: an electric power steering (kernels/steering.py has the equations and the
  integration): the hand wheel (the arm-wheel plant's wheel), a torsion bar whose torque the
  column sensor measures, the lower column (pinion, EPS motor, rack and road wheels as one
  inertia reflected to the pinion), smooth Coulomb friction and viscous rack damping, the
  motor's boost curve (dead band, speed-scheduled gain, smooth saturation), the ADS torque
  entering at the motor through the same actuator limit, and the tyres' self-aligning moment
  (pneumatic plus mechanical trail) through the steering ratio. The car steers with the pinion
  angle (hand-wheel units).

The block runs at the outer rate, after the cabin: from the vehicle's held state it gives the
arm engine the aligning torque at the pinion as a line in the pinion angle over the next outer
step (the vehicle's ``front_lateral_force_n`` at the pinion angle and its slope, the pneumatic
trail at ``front_slip_angle_rad``) and the speed that schedules the boost. The arm engines
integrate the lower column with the hand wheel in their step (both call kernels/steering.py).
"""

from __future__ import annotations

import difflib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import numpy as np

from humads_pin.core.config import quote
from humads_pin.core.errors import InputError, Range, check_positive, check_ranges
from humads_pin.kernels.steering import ALIGNING_STEP_RAD, EPS
from humads_pin.kernels.steering import aligning_load as _aligning_kernel
from humads_pin.kernels.steering import brush_trail_factor as _brush_kernel

# The kernels' Python source: called once per outer step, where numba's dispatch would cost
# more than the arithmetic; the same numbers as the compiled loop's (sim/compiled_loop.py).
_aligning_load = _aligning_kernel.py_func
_brush_trail_factor = _brush_kernel.py_func

__all__ = [
    "STEERING_MODELS",
    "EpsSteering",
    "PaperColumn",
    "SteeringBlock",
    "SteeringParams",
    "brush_trail_factor",
]


@dataclass(frozen=True)
class SteeringParams:
    """``[steering]``: the steering system's model and the EPS's parameters (docs/model.md,
    "Steering system", has the sources and the reasoning behind each ESTIMATE).

    Parmar & Hung (2004), "A sensorless optimal control system for an automotive electric
    power assist steering system", IEEE Trans. Ind. Electron. 51(2): 290-298, PUBLISHED as
    transcribed in gnestlinger/lka_thesis ``lka/trunk/ssMdl_EPS.m`` (the paper itself not read).
    """

    #: ``"paper"`` (eq. 7, ``[column]``) or ``"eps"``.
    model: str = "paper"
    #: Torsion bar stiffness [N m/rad]. PUBLISHED: 143.24, MathWorks systune example "electric
    #: power steering controller tuning"; 115 CJME 2020 Table 4, 172 Parmar & Hung 2004.
    torsion_bar_stiffness_nm_per_rad: float = 143.24
    #: Torsion bar (column) damping [N m s/rad]. PUBLISHED: Parmar & Hung 2004, B_c.
    torsion_bar_damping_nms_per_rad: float = 0.0225
    #: EPS motor rotor inertia [kg m^2]. PUBLISHED: Parmar & Hung 2004, J_m.
    motor_inertia_kgm2: float = 4.52e-4
    #: Motor-to-column gear ratio (worm gear of a column EPS) [1]. ESTIMATE: no source read;
    #: column-EPS worm gears are of order 15-20, 16 chosen.
    motor_gear_ratio: float = 16.0
    #: Rack and road-wheel assembly mass [kg]. PUBLISHED: Parmar & Hung 2004, M_r.
    rack_mass_kg: float = 32.0
    #: Pinion radius [m] (rack travel per pinion radian). PUBLISHED: Parmar & Hung 2004, r_p.
    pinion_radius_m: float = 0.0071
    #: Rack viscous damping [N s/m]. PUBLISHED: Parmar & Hung 2004, B_r.
    rack_damping_ns_per_m: float = 3920.0
    #: Coulomb friction of rack and gear, as a force on the rack [N]. ESTIMATE: no measured
    #: value read; 100 N (0.71 N m at the pinion) is of the order of the on-centre friction a
    #: column EPS is tuned around (docs/model.md).
    rack_friction_n: float = 100.0
    #: Speed below which the friction's tanh is linear [rad/s]. ESTIMATE: a smoothing choice,
    #: small against the ~0.5 rad/s of a 0.2 Hz weave.
    friction_speed_radps: float = 0.02
    #: Boost curve dead band of the torsion-bar torque [N m]. ESTIMATE.
    boost_deadband_nm: float = 0.3
    #: Largest boost torque at the pinion [N m]. ESTIMATE: a ~4 N m motor through the gear.
    boost_max_nm: float = 60.0
    #: Boost gain dT_a/dT_tb standing still [1]. ESTIMATE (parking assist of order 10).
    boost_gain_parking: float = 10.0
    #: Boost gain at high speed [1]. ESTIMATE; CarMaker's "dynamic steer ratio" model uses a
    #: constant amplification of 3 (PUBLISHED, IPG CarMaker 4.0 as in gnestlinger/lka_thesis).
    boost_gain_high_speed: float = 1.0
    #: Speed at which the gain is halfway between parking and high speed [m/s]. ESTIMATE:
    #: 40 km/h.
    boost_speed_mps: float = 11.11
    #: Pneumatic trail at zero slip [m]. BACKGROUND: the brush model's a / 3 (Pacejka, Tire and
    #: Vehicle Dynamics, ch. 3) with a contact half-length a = 0.075 m (ESTIMATE).
    pneumatic_trail_m: float = 0.025
    #: Mechanical (caster) trail [m]. ESTIMATE: passenger cars 10-30 mm.
    mechanical_trail_m: float = 0.02
    #: Front slip angle at which the brush model's pneumatic trail reaches zero (full sliding),
    #: tan(alpha_sl) = 3 mu F_z / C_alpha [rad]. ESTIMATE: mu = 1, Abe's car's static front
    #: tyre load (4.36 kN) and cornering stiffness (55 kN/rad) give 0.24.
    sliding_slip_angle_rad: float = 0.24

    #: Plausible range of each number, checked by name after the signs (field -> (low, high,
    #: unit, why)). ESTIMATE: every published set read (Parmar & Hung 2004, the MathWorks
    #: example, CJME 2020; docs/model.md) lies well inside; a value outside is a typo or a unit
    #: error (N m/deg for N m/rad, N for kN), not a steering system.
    RANGES: ClassVar[dict[str, Range]] = {
        "torsion_bar_stiffness_nm_per_rad": (10.0, 2000.0, "N m/rad", "real bars 60-200"),
        "torsion_bar_damping_nms_per_rad": (0.0, 10.0, "N m s/rad", ""),
        "motor_inertia_kgm2": (0.0, 0.01, "kg m^2", "a motor rotor"),
        "motor_gear_ratio": (1.0, 100.0, "", "column worm gears 15-20"),
        "rack_mass_kg": (0.0, 200.0, "kg", "rack and road wheels"),
        "pinion_radius_m": (0.002, 0.05, "m", ""),
        "rack_damping_ns_per_m": (0.0, 1e5, "N s/m", ""),
        "rack_friction_n": (0.0, 2000.0, "N", "2 kN is 14 N m at the pinion"),
        "friction_speed_radps": (1e-4, 1.0, "rad/s", "the tanh's smoothing"),
        "boost_deadband_nm": (0.0, 5.0, "N m", ""),
        "boost_max_nm": (0.1, 500.0, "N m", ""),
        "boost_gain_parking": (0.0, 50.0, "", ""),
        "boost_gain_high_speed": (0.0, 50.0, "", ""),
        "boost_speed_mps": (0.5, 60.0, "m/s", ""),
        "pneumatic_trail_m": (0.0, 0.1, "m", "a contact patch's third"),
        "mechanical_trail_m": (0.0, 0.1, "m", "caster trail, cars 10-30 mm"),
        "sliding_slip_angle_rad": (0.02, 0.6, "rad", ""),
    }

    def __post_init__(self) -> None:
        if self.model not in STEERING_MODELS:
            close = difflib.get_close_matches(str(self.model), STEERING_MODELS, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise InputError(
                f"steering.model={quote(self.model)} is invalid{hint}: allowed: "
                f"{', '.join(STEERING_MODELS)}"
            )
        positive = (
            "torsion_bar_stiffness_nm_per_rad",
            "motor_gear_ratio",
            "pinion_radius_m",
            "friction_speed_radps",
            "boost_max_nm",
            "boost_speed_mps",
            "sliding_slip_angle_rad",
        )
        for name, val in vars(self).items():
            if name != "model":
                check_positive(f"steering.{name}", val, allow_zero=name not in positive)
        check_ranges(self, self.RANGES, prefix="steering.")
        if self.boost_gain_high_speed > self.boost_gain_parking:
            raise InputError(
                f"steering.boost_gain_high_speed={self.boost_gain_high_speed!r} is invalid: "
                f"allowed values are <= steering.boost_gain_parking ({self.boost_gain_parking!r})"
            )

    @property
    def lower_inertia_kgm2(self) -> float:
        """Inertia of the lower column at the pinion [kg m^2]: J_m N_m^2 + M_r r_p^2."""
        return (
            self.motor_inertia_kgm2 * self.motor_gear_ratio**2
            + self.rack_mass_kg * self.pinion_radius_m**2
        )

    @property
    def lower_damping_nms_per_rad(self) -> float:
        """Viscous damping of the lower column at the pinion, B_r r_p^2 [N m s/rad]."""
        return self.rack_damping_ns_per_m * self.pinion_radius_m**2

    @property
    def friction_torque_nm(self) -> float:
        """Coulomb friction at the pinion, F_c r_p [N m]."""
        return self.rack_friction_n * self.pinion_radius_m

    def vector(self) -> np.ndarray:
        """The EPS law's parameter vector (kernels/steering.py ``EPS``, by field name; the
        torsion bar fills the column law's fields)."""
        values = {
            "stiffness_nm_per_rad": self.torsion_bar_stiffness_nm_per_rad,
            "damping_nms_per_rad": self.torsion_bar_damping_nms_per_rad,
        }
        return np.array([values[n] if n in values else getattr(self, n) for n, _ in EPS.fields])


def brush_trail_factor(slip_angle_rad: float, sliding_slip_angle_rad: float) -> float:
    """Pneumatic trail over its zero-slip value in the brush model [1] (kernels/steering.py
    ``brush_trail_factor``, its Python source).

    Args:
        slip_angle_rad: the tyre's slip angle [rad].
        sliding_slip_angle_rad: alpha_sl [rad].
    """
    return float(_brush_trail_factor(slip_angle_rad, sliding_slip_angle_rad))


class SteeringVehicle(Protocol):
    """What the steering block reads of a vehicle model (the agreed interface)."""

    speed_mps: float

    def front_lateral_force_n(self, steer_sw_rad: float) -> float:
        """Front axle lateral force [N] at the current state and this angle (hand-wheel units)."""
        ...

    def front_slip_angle_rad(self, steer_sw_rad: float) -> float:
        """Front slip angle [rad] at the current state and this angle."""
        ...


#: The aligning load the block hands the arm engine for one outer step: the aligning torque
#: at the pinion at theta_0 [N m], its slope in the pinion angle [N m/rad], theta_0 [rad] and
#: the car's speed [m/s].
AligningLoad = tuple[float, float, float, float]


class SteeringBlock(Protocol):
    """The diagram's ``steering`` block."""

    params: SteeringParams

    def load(self, vehicle: SteeringVehicle, pinion_rad: float) -> AligningLoad | None:
        """The aligning load over the next outer step (None: the paper's column has none)."""
        ...


class PaperColumn:
    """The paper's column (eq. 7): no lower column, no aligning moment, nothing to hold.

    Args:
        params: the ``[steering]`` parameters (``model = "paper"``).
        steering_ratio: the car's steering ratio [1] (unused).
    """

    def __init__(self, params: SteeringParams, steering_ratio: float) -> None:
        self.params = params

    def load(self, vehicle: SteeringVehicle, pinion_rad: float) -> AligningLoad | None:
        """None: the paper's column has no aligning moment."""
        return None


#: Step of the finite difference giving the front force's slope in the pinion angle [rad].
_SLOPE_STEP_RAD = ALIGNING_STEP_RAD


class EpsSteering:
    """The EPS's outer-rate part: the self-aligning moment at the pinion, linear in the pinion
    angle over the outer step (module docstring).

    T_sa = -(t_m + t_p(alpha_f)) F_yf / n at the pinion in hand-wheel units: the front axle's
    lateral force acts behind the steering axis by the mechanical plus pneumatic trail, and the
    rack and linkage pass the moment about the kingpins to the pinion through the ratio n.

    Args:
        params: the ``[steering]`` parameters (``model = "eps"``).
        steering_ratio: the car's steering ratio n [1].
    """

    def __init__(self, params: SteeringParams, steering_ratio: float) -> None:
        self.params = params
        self._inv_ratio = 1.0 / check_positive("vehicle.steering_ratio", steering_ratio)

    def trail_m(self, slip_angle_rad: float) -> float:
        """Total trail [m] at a front slip angle: mechanical plus the brush model's pneumatic."""
        p = self.params
        return p.mechanical_trail_m + p.pneumatic_trail_m * brush_trail_factor(
            slip_angle_rad, p.sliding_slip_angle_rad
        )

    def load(self, vehicle: SteeringVehicle, pinion_rad: float) -> AligningLoad:
        """The aligning torque at the pinion at ``pinion_rad`` [rad], its slope, the angle and
        the car's speed (:data:`AligningLoad`)."""
        p = self.params
        t0, slope = _aligning_load(
            vehicle.front_lateral_force_n(pinion_rad),
            vehicle.front_lateral_force_n(pinion_rad + _SLOPE_STEP_RAD),
            vehicle.front_slip_angle_rad(pinion_rad), self._inv_ratio, p.mechanical_trail_m,
            p.pneumatic_trail_m, p.sliding_slip_angle_rad,
        )  # fmt: skip
        return (t0, slope, float(pinion_rad), float(vehicle.speed_mps))


#: ``[steering] model`` -> the block's factory ``(params, steering_ratio) -> SteeringBlock``.
STEERING_MODELS: dict[str, Callable[[SteeringParams, float], Any]] = {
    "paper": PaperColumn,
    "eps": EpsSteering,
}
