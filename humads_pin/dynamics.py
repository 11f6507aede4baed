"""Human-vehicle forward dynamics: the arms-and-wheel plant (paper section II.D).

Pinocchio supplies the rigid-body terms; we supply the fixed-step integrator and the forces that
are not joints: the point-to-point grip spring-dampers between each hand and its rim grip point,
the steering-column torque (paper eq. 7) and external wheel torques (ADS, disturbances).

Integrator: semi-implicit (symplectic) Euler, v+ = v + dt a, q+ = q + dt v+, with the grip
dampers treated linearly implicitly. The grips are the stiff part of the system: 100 N s/m on the
almost massless validation wheel is a 7000 1/s decay rate, beyond any explicit step. With J the
hand-minus-rim point Jacobian, k and c the grip stiffness and damping, a step solves

    (M + (dt c + theta_k dt^2 k) sum J^T J) dv = dt (tau - b + f_grip - theta_k dt k sum J^T J v)

``GRIP_SCHEMES`` names the choices: "imex" (theta_k = 0, default: the conservative part stays
symplectic, so the passive system conserves energy to O(dt) with no drift), "implicit"
(theta_k = 1: backward Euler on the spring too, stable at any step but it adds a numerical
damping of about dt k, 5 N s/m at 1 ms), and "explicit" (no implicit term at all).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from humads_pin.body import ARM_JOINTS, HAND_FRAMES, RIM_FRAMES, WHEEL_JOINT, urdf_dir
from humads_pin.errors import InputError, SimulationError, check_positive


@dataclass(frozen=True)
class GripParams:
    """Hand-rim point-to-point spring-damper (PAPER, section II.D)."""

    stiffness_n_per_m: float = 5000.0
    damping_ns_per_m: float = 100.0

    def __post_init__(self) -> None:
        check_positive("grip.stiffness_n_per_m", self.stiffness_n_per_m)
        check_positive("grip.damping_ns_per_m", self.damping_ns_per_m, allow_zero=True)


@dataclass(frozen=True)
class ColumnParams:
    """Steering column self-aligning stiffness and damping, T_sw = -(K_sw d + C_sw d_dot).

    PAPER Table II prints the units as N/rad and N s/rad; for a torque they must be N m/rad and
    N m s/rad (see docs/model.md). The paper's eq. 7 sign convention is read as restoring.
    """

    stiffness_nm_per_rad: float = 7.5
    damping_nms_per_rad: float = 0.9

    def __post_init__(self) -> None:
        check_positive("column.stiffness_nm_per_rad", self.stiffness_nm_per_rad, allow_zero=True)
        check_positive("column.damping_nms_per_rad", self.damping_nms_per_rad, allow_zero=True)


#: The impedance-validation wheel has no stiffness (paper section III).
FREE_COLUMN = ColumnParams(0.0, 0.0)

#: Default physics step [s]. 1 ms resolves the grip mode (~8 Hz) and the controller's fastest
#: closed-loop pole with a wide margin; see docs/performance.md for the convergence study.
DEFAULT_DT_S = 1.0e-3
#: Upper bound accepted for dt [s]: the explicit controller/force-feedback loop needs dt well
#: below its fastest time constant (~1/30 s for the tense gains).
MAX_DT_S = 5.0e-3


#: Grip integration schemes: name -> (damping implicit, stiffness implicit).
GRIP_SCHEMES: dict[str, tuple[bool, bool]] = {
    "imex": (True, False),
    "implicit": (True, True),
    "explicit": (False, False),
}


def check_dt(dt_s: float) -> float:
    """Validate a physics step at the boundary."""
    dt = float(dt_s)
    if not (math.isfinite(dt) and 0.0 < dt <= MAX_DT_S):
        raise InputError(f"dt={dt_s!r} s is invalid: allowed range is 0 < dt <= {MAX_DT_S:g} s")
    return dt


def load_model(urdf: str | Path = "driver_wheel.urdf") -> pin.Model:
    """Load a bundled URDF by file name, or any path, with Pinocchio (fixed base)."""
    path = Path(urdf)
    if not path.is_absolute() and not path.exists():
        path = urdf_dir() / path
    if not path.is_file():
        raise InputError(f"URDF {str(urdf)!r} not found")
    return pin.buildModelFromUrdf(str(path))


@dataclass
class GripState:
    """Grip-spring quantities of the current state (world frame), one row per hand (r, l)."""

    hand_pos_world: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))
    rim_pos_world: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))
    #: Force the rim exerts on each hand [N], world frame (the hand reaction force).
    force_on_hand_world: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))
    #: Hand point Jacobians [m/rad], world-aligned, 3 x nv each.
    hand_jac: np.ndarray = field(default_factory=lambda: np.zeros((2, 3, 9)))
    #: Rim grip-point Jacobians [m/rad], world-aligned, 3 x nv each.
    rim_jac: np.ndarray = field(default_factory=lambda: np.zeros((2, 3, 9)))
    #: Unit rim tangent at each grip point, direction of increasing steering angle.
    rim_tangent_world: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))


class ArmWheelPlant:
    """The driver's arms and the steering wheel, coupled by grip springs.

    State ``q``, ``v`` follow Pinocchio's joint order: the eight arm joints (``arm_joint_names``)
    then the steering column. All joints are revolute with one coordinate each.
    """

    def __init__(self, model: pin.Model, grip: GripParams | None = None,
                 column: ColumnParams | None = None, dt_s: float = DEFAULT_DT_S,
                 grip_scheme: str = "imex", hands_on: bool = True) -> None:
        self.model = model
        self.data = model.createData()
        self.grip = grip or GripParams()
        self.column = column or ColumnParams()
        self.dt_s = check_dt(dt_s)
        if grip_scheme not in GRIP_SCHEMES:
            raise InputError(f"grip scheme {grip_scheme!r} is unknown: allowed values are "
                             f"{', '.join(GRIP_SCHEMES)}")
        self.grip_scheme = grip_scheme
        #: False detaches the hands from the rim (no grip forces): the hands-off ADS-only mode.
        self.hands_on = hands_on
        self._implicit_c, self._implicit_k = GRIP_SCHEMES[grip_scheme]
        if model.nq != model.nv:
            raise InputError("the driver model must have one coordinate per joint (revolute only)")
        names = [model.names[i] for i in range(1, model.njoints)]
        if sorted(names) != sorted((*ARM_JOINTS, WHEEL_JOINT)) or names[-1] != WHEEL_JOINT:
            raise InputError(f"URDF joints {names} are not the expected {list(ARM_JOINTS)} + wheel")
        self.nv = model.nv
        self.arm_joint_names: tuple[str, ...] = tuple(names[:-1])
        self.n_arm = self.nv - 1
        self.wheel_idx = self.nv - 1
        self.hand_fids = [model.getFrameId(n) for n in HAND_FRAMES]
        self.rim_fids = [model.getFrameId(n) for n in RIM_FRAMES]
        self.q = pin.neutral(model)
        self.v = np.zeros(self.nv)
        self.t_s = 0.0
        self.gs = GripState(hand_jac=np.zeros((2, 3, self.nv)), rim_jac=np.zeros((2, 3, self.nv)))
        self.rim_radius_m = self._rim_radius()
        # Last computed terms (valid after compute()).
        self.mass_matrix = np.zeros((self.nv, self.nv))
        self.nle = np.zeros(self.nv)
        self.grip_gen_force = np.zeros(self.nv)
        self.column_torque_nm = 0.0
        self.hand_torque_on_wheel_nm = 0.0
        self._jtj = np.zeros((self.nv, self.nv))

    # -- set-up ---------------------------------------------------------------------------------
    def _rim_radius(self) -> float:
        pin.forwardKinematics(self.model, self.data, self.q)
        pin.updateFramePlacements(self.model, self.data)
        wheel_jid = self.model.getJointId(WHEEL_JOINT)
        centre = self.data.oMi[wheel_jid].translation
        return float(np.linalg.norm(self.data.oMf[self.rim_fids[0]].translation - centre))

    def set_state(self, q: np.ndarray, v: np.ndarray | None = None, t_s: float = 0.0) -> None:
        self.q = np.array(q, dtype=float).copy()
        self.v = np.zeros(self.nv) if v is None else np.array(v, dtype=float).copy()
        self.t_s = float(t_s)

    @property
    def wheel_inertia_kgm2(self) -> float:
        """Inertia of the wheel about its column axis [kg m^2]."""
        jid = self.model.getJointId(WHEEL_JOINT)
        return float(self.model.inertias[jid].inertia[2, 2])

    @property
    def steering_angle_rad(self) -> float:
        return float(self.q[self.wheel_idx])

    @property
    def steering_rate_radps(self) -> float:
        return float(self.v[self.wheel_idx])

    # -- per-step terms -------------------------------------------------------------------------
    def compute(self) -> None:
        """Rigid-body terms, grip kinematics and forces at the current (q, v)."""
        model, data, q, v, gs = self.model, self.data, self.q, self.v, self.gs
        pin.computeAllTerms(model, data, q, v)
        pin.updateFramePlacements(model, data)
        m = data.M
        # computeAllTerms fills the upper triangle only.
        self.mass_matrix[:] = np.triu(m) + np.triu(m, 1).T
        self.nle[:] = data.nle
        k, c = self.grip.stiffness_n_per_m, self.grip.damping_ns_per_m
        if not self.hands_on:
            k = c = 0.0
        f = self.grip_gen_force
        f[:] = 0.0
        jtj = self._jtj
        jtj[:] = 0.0
        t_hm = 0.0
        lwa = pin.LOCAL_WORLD_ALIGNED
        for h in range(2):
            jh = pin.getFrameJacobian(model, data, self.hand_fids[h], lwa)[:3]
            jr = pin.getFrameJacobian(model, data, self.rim_fids[h], lwa)[:3]
            gs.hand_jac[h] = jh
            gs.rim_jac[h] = jr
            ph = data.oMf[self.hand_fids[h]].translation
            pr = data.oMf[self.rim_fids[h]].translation
            gs.hand_pos_world[h] = ph
            gs.rim_pos_world[h] = pr
            jrel = jh - jr
            force = -k * (ph - pr) - c * (jrel @ v)
            gs.force_on_hand_world[h] = force
            f += jrel.T @ force
            jtj += jrel.T @ jrel
            tangent = jr[:, self.wheel_idx]
            gs.rim_tangent_world[h] = tangent / self.rim_radius_m
            # Torque the hand puts on the wheel: the rim receives -force at its grip point.
            t_hm -= float(tangent @ force)
        self.hand_torque_on_wheel_nm = t_hm
        col = self.column
        self.column_torque_nm = -(col.stiffness_nm_per_rad * q[self.wheel_idx]
                                  + col.damping_nms_per_rad * v[self.wheel_idx])

    def advance(self, tau_arm_nm: np.ndarray, wheel_torque_nm: float = 0.0) -> None:
        """One step with arm joint torques and an external torque on the wheel (ADS, test input).

        ``compute()`` must have been called at the current state.
        """
        dt = self.dt_s
        tau = np.empty(self.nv)
        tau[: self.n_arm] = tau_arm_nm
        tau[self.wheel_idx] = wheel_torque_nm + self.column_torque_nm
        rhs = tau - self.nle + self.grip_gen_force
        k, c = self.grip.stiffness_n_per_m, self.grip.damping_ns_per_m
        if not self.hands_on:
            k = c = 0.0
        w = (dt * c if self._implicit_c else 0.0) + (dt * dt * k if self._implicit_k else 0.0)
        if self._implicit_k:
            rhs -= dt * k * (self._jtj @ self.v)
        dv = np.linalg.solve(self.mass_matrix + w * self._jtj, dt * rhs)
        self.v += dv
        self.q += dt * self.v
        self.t_s += dt
        if not (np.isfinite(self.q).all() and np.abs(self.v).max() < 1.0e3):
            bad = int(np.argmax(~np.isfinite(self.v) | (np.abs(self.v) >= 1.0e3)))
            raise SimulationError(
                f"arm-wheel dynamics diverged at t={self.t_s:.4f} s: "
                f"joint {self._name(bad)} velocity {self.v[bad]:.3g} rad/s")

    def _name(self, i: int) -> str:
        return self.arm_joint_names[i] if i < self.n_arm else WHEEL_JOINT

    # -- diagnostics ----------------------------------------------------------------------------
    def energy_j(self) -> dict[str, float]:
        """Kinetic, gravity, grip-spring and column-spring energy at the current state [J]."""
        model, data = self.model, self.data
        kin = pin.computeKineticEnergy(model, data, self.q, self.v)
        pot = pin.computePotentialEnergy(model, data, self.q)
        pin.updateFramePlacements(model, data)
        d = [data.oMf[h].translation - data.oMf[r].translation
             for h, r in zip(self.hand_fids, self.rim_fids, strict=True)]
        grip = 0.5 * self.grip.stiffness_n_per_m * sum(float(x @ x) for x in d)
        col = 0.5 * self.column.stiffness_nm_per_rad * self.q[self.wheel_idx] ** 2
        return {"kinetic": kin, "gravity": pot, "grip": grip, "column": col,
                "total": kin + pot + grip + col}
