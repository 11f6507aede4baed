"""The cabin moves: the car's accelerations as inertial loads on the driver's arms and the wheel.

The model's base frame (``cabin``: x forward, y left, z up, origin midway between the shoulder
joint centres) rides in the car. In that non-inertial frame every mass element at r (relative
velocity u) feels, besides gravity g,

    dF = -dm [a_O + alpha x r + omega x (omega x r) + 2 omega x u]

with a_O the (classical) acceleration of the cabin origin, omega the frame's angular velocity
and alpha its angular acceleration, all in cabin axes. For a rigid body i (mass m_i, CoM c_i,
inertia I_i about its CoM) that integrates to a force at the CoM and a moment,

    F_i = -m_i [a_O + alpha x c_i + omega x (omega x c_i) + 2 omega x c_i_dot]
    M_i = -I_i alpha - omega x (I_i omega) - (terms in omega and the body's own rate),

and the generalized force on the joints is f_cabin = sum_i J_i^T (F_i, M_i). Rather than code
those sums we let Pinocchio do them exactly: the same URDF on a free-flyer root is the arms in an
inertial frame whose base moves; its RNEA with the base at the origin (orientation identity, so
base-local = cabin axes), base velocity (0, omega) and base spatial acceleration (a_O, alpha)
(with zero base linear velocity, the spatial and classical accelerations of the origin agree)
gives the joint torques that hold the arms' motion in the moving cabin. The difference to the
fixed-base torques is what the base motion adds, so

    f_cabin(q, v; a_O, omega, alpha) = nle(q, v) - RNEA_ff(q, v, 0; base (0, omega), (a_O, alpha))

(the joint accelerations cancel: RNEA is affine in them with the same M). Equivalently the
uniform part is a changed gravity g - a_O, the rest the Euler, centrifugal and Coriolis terms.
tests/test_cabin.py checks it against the closed forms above (steady lateral acceleration: the
static torque of a held posture under g_eff = g - a).

The vehicle (bicycle model, no roll or pitch) gives omega = (0, 0, r), alpha = (0, 0, r_dot) and
the CG's acceleration along and normal to its velocity, (V_dot, V (beta_dot + r)), turned into
body axes by the side-slip beta; the cabin origin sits at ``CabinParams.driver_position_m`` from
the CG, so a_O = a_CG + alpha x p + omega x (omega x p).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from humads_pin.core.errors import InputError
from humads_pin.kernels.cabin import cabin_acceleration

# The kernel's Python source (called once per outer step; the compiled loop calls the kernel).
_cabin_acceleration = cabin_acceleration.py_func


@dataclass(frozen=True)
class CabinParams:
    """Scenario table ``[cabin]``: the car's motion as loads on the arms and the wheel.

    The paper's scenario keeps them off (its HuMADS model has a fixed cabin, section II.B: the
    driver's pelvis is locked to the seat and nothing else moves the base), so the default is
    false and the paper-scenario results are unchanged.
    """

    #: Apply the cabin's acceleration, yaw rate and yaw acceleration to the arms and the wheel.
    inertial_loads: bool = False
    #: Cabin origin (the driver's shoulder midpoint) from the vehicle's CG [m], body axes
    #: (x forward, y left, z up). ESTIMATE: a left-hand-drive sedan (the paper's Camry) puts the
    #: driver's shoulders about 0.37 m left of the centre line, close to the CG fore-aft (the CG
    #: lies ~1.1 m behind the front axle, the driver's hip point ~1.2-1.4 m), and about 0.5 m
    #: above the CG (CG ~0.55 m, seated shoulders ~1.05 m above the road).
    driver_position_m: tuple[float, float, float] = (-0.1, 0.37, 0.5)

    def __post_init__(self) -> None:
        if not all(math.isfinite(x) and abs(x) <= 5.0 for x in self.driver_position_m):
            raise InputError(
                f"cabin.driver_position_m={self.driver_position_m!r} is invalid: allowed values "
                "are finite and within 5 m of the CG"
            )


@dataclass(frozen=True)
class CabinMotion:
    """The cabin frame's motion at one instant, cabin axes (x forward, y left, z up)."""

    #: Acceleration of the cabin origin [m/s^2] (classical, inertial, in cabin axes).
    accel_mps2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: Angular velocity [rad/s].
    omega_radps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: Angular acceleration [rad/s^2].
    alpha_radps2: tuple[float, float, float] = (0.0, 0.0, 0.0)


def vehicle_cabin_motion(
    beta_rad: float,
    yaw_rate_radps: float,
    yaw_accel_radps2: float,
    speed_rate_mps2: float,
    normal_accel_mps2: float,
    driver_position_m: tuple[float, float, float],
) -> CabinMotion:
    """The cabin's motion from the bicycle model's state and rates.

    Args:
        beta_rad: Side-slip angle of the CG velocity from the body x axis [rad].
        yaw_rate_radps: r [rad/s].
        yaw_accel_radps2: r_dot [rad/s^2].
        speed_rate_mps2: V_dot, the CG acceleration along its velocity [m/s^2].
        normal_accel_mps2: V (beta_dot + r), the CG acceleration normal to it (to the left)
            [m/s^2].
        driver_position_m: Cabin origin from the CG, body axes [m].

    Returns:
        The cabin origin's acceleration, the yaw rate and the yaw acceleration, cabin axes.
    """
    px, py, _ = driver_position_m
    r, rd = float(yaw_rate_radps), float(yaw_accel_radps2)
    ax, ay = _cabin_acceleration(
        float(beta_rad), r, rd, float(speed_rate_mps2), float(normal_accel_mps2), px, py
    )
    return CabinMotion((ax, ay, 0.0), (0.0, 0.0, r), (0.0, 0.0, rd))


def motion_from_vehicle(
    vehicle: Any,
    delta_sw_rad: float,
    pedal_pct: float,
    params: CabinParams,
    *,
    lateral_force_n: float = 0.0,
    yaw_moment_nm: float = 0.0,
) -> CabinMotion:
    """The cabin's motion now, from a :class:`~humads_pin.blocks.vehicle.Vehicle` and the
    inputs it will hold over its next step (wheel angle [rad], pedal [%], external lateral
    force [N] and yaw moment [N m], e.g. a crosswind gust)."""
    state = vehicle.state
    _, _, _, beta, r, v = (float(x) for x in state)
    d = vehicle.derivatives(
        state, delta_sw_rad, pedal_pct, lateral_force_n=lateral_force_n, yaw_moment_nm=yaw_moment_nm
    )
    beta_dot, r_dot, v_dot = float(d[3]), float(d[4]), float(d[5])
    return vehicle_cabin_motion(beta, r, r_dot, v_dot, v * (beta_dot + r), params.driver_position_m)


class CabinLoads:
    """f_cabin(q, v) of the arms and the wheel for a given cabin motion (module docstring).

    Args:
        urdf_xml: The driver-and-wheel URDF text of the fixed-base model ``model``.
        model: That fixed-base model (joint order of the plant's q, v).
        free_flyer: The free-flyer twin already built from ``urdf_xml`` (shared read-only
            between runs; each CabinLoads has its own Data and motion), or None to build it.
    """

    @staticmethod
    def twin(urdf_xml: str) -> pin.Model:
        """The free-flyer twin of a driver URDF (built once per body, see Models)."""
        return pin.buildModelFromXML(urdf_xml, pin.JointModelFreeFlyer())

    def __init__(
        self, urdf_xml: str, model: pin.Model, free_flyer: pin.Model | None = None
    ) -> None:
        self.model = model
        self.data = model.createData()
        self.ff = free_flyer if free_flyer is not None else self.twin(urdf_xml)
        self.ff.gravity = model.gravity
        self.ff_data = self.ff.createData()
        if self.ff.nv != model.nv + 6:
            raise InputError("cabin loads: the free-flyer twin does not match the driver model")
        # Map the fixed model's joints onto the twin's by name (idx_q, idx_v after the root).
        self._iq = np.zeros(model.nq, dtype=int)
        self._iv = np.zeros(model.nv, dtype=int)
        for j in range(1, model.njoints):
            jf = self.ff.getJointId(model.names[j])
            self._iq[model.idx_qs[j]] = self.ff.idx_qs[jf]
            self._iv[model.idx_vs[j]] = self.ff.idx_vs[jf]
        self._q = pin.neutral(self.ff)  # root at the origin, identity orientation
        self._v = np.zeros(self.ff.nv)
        self._a = np.zeros(self.ff.nv)
        self.set_motion(CabinMotion())

    def set_motion(self, motion: CabinMotion) -> None:
        """Hold this cabin motion until the next call (base-local = cabin axes)."""
        self._v[:] = 0.0
        self._a[:] = 0.0
        self._v[3:6] = motion.omega_radps
        self._a[0:3] = motion.accel_mps2
        self._a[3:6] = motion.alpha_radps2

    def generalized_force(
        self, q: np.ndarray, v: np.ndarray, out: np.ndarray | None = None
    ) -> np.ndarray:
        """f_cabin [N m] on every joint (the plant's order) at (q [rad], v [rad/s])."""
        self._q[self._iq] = q
        self._v[self._iv] = v
        tau_ff = pin.rnea(self.ff, self.ff_data, self._q, self._v, self._a)
        nle = pin.nonLinearEffects(self.model, self.data, q, v)
        res = nle - tau_ff[self._iv]
        if out is None:
            return res
        out[:] = res
        return out
