"""Human-vehicle forward dynamics: the arms-and-wheel plant (paper section II.D).

Pinocchio supplies the rigid-body terms; we supply the fixed-step integrator and the forces that
are not joints: the point-to-point grip spring-dampers between each hand and its rim grip point,
the steering-column torque (paper eq. 7) and external wheel torques (ADS, disturbances).

Integrator: semi-implicit Euler (symplectic only for a constant M), v+ = v + dt a,
q+ = q + dt v+, with the grip dampers treated linearly implicitly. The grips are the stiff part
of the system: 100 N s/m on the almost massless validation wheel is a 7000 1/s decay rate, beyond
any explicit step. With J the hand-minus-rim point Jacobian, k and c the grip stiffness and
damping, a step solves

    (M + (dt c + theta_k dt^2 k) sum J^T J) dv = dt (tau - b + f_grip - theta_k dt k sum J^T J v)

``GRIP_SCHEMES`` names the choices: "imex" (theta_k = 0, default: the conservative part is
integrated by semi-implicit Euler alone), "implicit" (theta_k = 1: backward Euler on the spring
too, stable at any step but it adds a numerical damping of about dt k, 5 N s/m at 1 ms), and
"explicit" (no implicit term at all).

Energy: semi-implicit Euler in (q, v) with a configuration-dependent M(q) is not symplectic, so
the passive, undamped system does not conserve energy exactly: the error is O(dt), an
oscillation plus a slow drift. Measured (benchmarks/energy_drift.py, imex, arms falling onto the
grips from a 0.05 rad wheel offset, ~0.64 J of kinetic energy in play): the error oscillates
within 0.032 J at 1 ms and trends by +0.16 mJ/s (+4.7 mJ over 30 s, 0.7 % of that kinetic
energy, 0.03 % of |E0| = 16.3 J with gravity referred to the shoulders); both halve at 0.5 ms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.linalg import eigh

from humads_pin.blocks.body import (
    ARM_JOINTS,
    HAND_FRAMES,
    RIM_FRAMES,
    WHEEL_JOINT,
    BodyParams,
    urdf_dir,
    urdf_text,
)
from humads_pin.blocks.steering import SteeringParams
from humads_pin.core.errors import InputError, SimulationError, check_positive, lookup
from humads_pin.kernels.column import COLUMN, column_energy, column_torque
from humads_pin.kernels.grip import (
    GRIP_STATE,
    generalized_grip_force,
    grip_force,
    hand_rim_angle,
    hand_torque_on_wheel,
    initial_grip_state,
    rim_offset,
    sensor_torque,
    step_grip_force,
)
from humads_pin.kernels.integrator import cholesky_solve, semi_implicit_update, step_system
from humads_pin.kernels.steering import STEER, eps_energy, eps_finish, eps_prepare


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

    def vector(self) -> np.ndarray:
        """The column law's parameter vector (kernels/column.py ``COLUMN``, by field name)."""
        return np.array([getattr(self, name) for name, _ in COLUMN.fields], dtype=float)


#: The impedance-validation wheel has no stiffness (paper section III).
FREE_COLUMN = ColumnParams(0.0, 0.0)

#: Default physics step [s] of the arm-wheel core. 1 ms for the impedance validation (its
#: almost massless wheel has a 96 Hz grip mode); the overtaking scenario uses 5 ms (see
#: scenarios/overtake.toml and docs/performance.md for the convergence study).
DEFAULT_DT_S = 1.0e-3
#: Upper bound accepted for dt [s] before the model-specific bound (grip_stable_dt_s) is known.
MAX_DT_S = 2.0e-2


#: Joint speed beyond which a run is declared diverged [rad/s]. ESTIMATE: several times the
#: fastest human arm-joint speeds (of order 10-20 rad/s in throwing), far above steering.
MAX_JOINT_SPEED_RADPS = 100.0

#: Grip integration schemes: name -> (damping implicit, stiffness implicit).
GRIP_SCHEMES: dict[str, tuple[bool, bool]] = {
    "imex": (True, False),
    "implicit": (True, True),
    "explicit": (False, False),
}


def check_trajectory(time_s: np.ndarray, angles: dict[str, np.ndarray]) -> None:
    """The divergence bound of :meth:`ArmWheelPlant.check_finite` applied to a logged run:
    every angle finite and every joint speed (finite differences of the log) below
    MAX_JOINT_SPEED_RADPS. The plant checks it while running (every 64 steps); a caller that
    keeps a run's log (the sweep) checks the last steps too. Raises SimulationError."""
    dt = np.diff(time_s)
    for name, q in angles.items():
        q2 = q.reshape(len(q), -1)
        bad_rows = ~np.isfinite(q2).all(axis=1)
        speed = np.abs(np.diff(q2, axis=0)) / dt[:, None] if len(q2) > 1 else np.zeros((0, 1))
        fast = np.zeros(len(q2), dtype=bool)
        with np.errstate(invalid="ignore"):
            fast[1:] = (speed >= MAX_JOINT_SPEED_RADPS).any(axis=1)
        hit = np.flatnonzero(bad_rows | fast)
        if hit.size:
            k = int(hit[0])
            raise SimulationError(
                f"arm-wheel dynamics diverged at t={float(time_s[k]):.4f} s: {name} "
                f"{'not finite' if bad_rows[k] else 'speed'} beyond the bound "
                f"{MAX_JOINT_SPEED_RADPS:g} rad/s"
            )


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


def driver_urdf_xml(body: BodyParams | None = None) -> str:
    """The URDF text of :func:`driver_model` (the bundled file's, or the scaled body's)."""
    if body is None or body.is_bundled:
        return (urdf_dir() / "driver_wheel.urdf").read_text()
    return urdf_text(body.body_model())


def driver_model(body: BodyParams | None = None) -> pin.Model:
    """The driver-and-wheel Pinocchio model of ``body``: the bundled urdf/driver_wheel.urdf for
    the default body, else a scaled body built in memory from its generated URDF text (no file
    written; ``pin.buildModelFromXML``)."""
    if body is None or body.is_bundled:
        return load_model("driver_wheel.urdf")
    return pin.buildModelFromXML(urdf_text(body.body_model()))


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


class PlantTerms:
    """What the plant's :meth:`ArmWheelPlant.compute` gives the driver's controller each step.

    The arrays are the plant's own, refreshed in place by every ``compute()`` (the closed loop
    says so where it calls it); treat them as read-only. Rows of the stacked hand quantities:
    0-2 right hand, 3-5 left hand (world frame).
    """

    __slots__ = (
        "grip_activation",
        "hand_force",
        "hand_jac_arm",
        "hand_torque_nm",
        "mass_matrix_upper",
        "nle",
        "q",
        "rim_radius_m",
        "rim_wheel_column",
        "v",
    )

    def __init__(self, plant: ArmWheelPlant) -> None:
        #: Joint positions [rad] and velocities [rad/s], arms then wheel (the plant's state).
        self.q, self.v = plant.q, plant.v
        #: Force of the rim on each hand [N], (6,).
        self.hand_force = plant._force
        #: Hand point Jacobians on the arm joints [m/rad], (6, n_arm).
        self.hand_jac_arm = plant._jh[:, : plant.n_arm]
        #: d p_rim / d delta for both grip points [m/rad], (6,): the rim radius times the tangent.
        self.rim_wheel_column = plant._jr[:, plant.wheel_idx]
        #: Joint-space inertia [kg m^2], upper triangle valid (CRBA), and C(q, v) + N(q) [N m].
        self.mass_matrix_upper = plant.data.M
        self.nle = plant.nle
        self.rim_radius_m = plant.rim_radius_m
        #: Torque of the hands on the wheel at the start of the step, T_hm [N m].
        self.hand_torque_nm = 0.0
        #: Grip activation of each hand (2,) [1] (1: holding the rim; the plant's grip state).
        self.grip_activation = plant.grip_activation


class ArmWheelPlant:
    """The driver's arms and the steering wheel, coupled by grip springs.

    State ``q``, ``v`` follow Pinocchio's joint order: the eight arm joints (``arm_joint_names``)
    then the steering column. All joints are revolute with one coordinate each.

    With ``steering.model = "eps"`` the column is the EPS's torsion bar to a lower column whose
    state, held inputs and outputs live in ``steer`` (kernels/steering.py ``STEER``); it is
    integrated with the wheel in the same step, and the external wheel torque of
    :meth:`advance` (the ADS) acts at the EPS motor. ``road_angle`` is a one-element view of
    the angle that steers the car [rad, hand-wheel units]: the wheel's (the paper's column) or
    the pinion's (the EPS).
    """

    def __init__(
        self,
        model: pin.Model,
        grip: GripParams | None = None,
        column: ColumnParams | None = None,
        dt_s: float = DEFAULT_DT_S,
        grip_scheme: str = "imex",
        hands_on: bool = True,
        steering: SteeringParams | None = None,
    ) -> None:
        self.model = model
        self.data = model.createData()
        self.grip = grip or GripParams()
        self.column = column or ColumnParams()
        self.dt_s = check_dt(dt_s)
        self.grip_scheme = grip_scheme
        #: False detaches the hands from the rim (no grip forces): the hands-off ADS-only mode.
        self.hands_on = hands_on
        self._implicit_c, self._implicit_k = lookup(GRIP_SCHEMES, grip_scheme, "grip scheme")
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
        # State arrays are updated in place, so views into them stay valid.
        self.q = pin.neutral(model)
        self.v = np.zeros(self.nv)
        self.q_arm, self.v_arm = self.q[: self.nv - 1], self.v[: self.nv - 1]
        self.t_s = 0.0
        self._gs = GripState(hand_jac=np.zeros((2, 3, self.nv)), rim_jac=np.zeros((2, 3, self.nv)))
        self.rim_radius_m = self._rim_radius()
        # Last computed terms (valid after compute()); preallocated for the hot loop.
        self.nle = np.zeros(self.nv)
        self.grip_gen_force = np.zeros(self.nv)
        self.column_torque_nm = 0.0
        self.hand_torque_on_wheel_nm = 0.0
        self._jh = np.zeros((6, self.nv))
        #: Stacked hand Jacobians on the arm joints only (a view of the full ones).
        self.hand_jacobians_arm = self._jh[:, : self.n_arm]
        self._jr = np.zeros((6, self.nv))
        self._jrel = np.zeros((6, self.nv))
        self._dp = np.zeros(6)
        self._dp_r, self._dp_l = self._dp[0:3], self._dp[3:6]
        self._c = self.grip.damping_ns_per_m
        self.steering = steering or SteeringParams()
        #: Whether the column is the EPS's torsion bar to a moving lower column.
        self.eps = self.steering.model == "eps"
        #: The column law's parameter vector: kernels/column.py COLUMN (the paper's column), or
        #: kernels/steering.py EPS (the torsion bar in its COLUMN fields, then the EPS's).
        self._column = self.steering.vector() if self.eps else self.column.vector()
        #: The lower column's state, held aligning load and outputs (kernels/steering.py
        #: STEER); all zero for the paper's column (its lower column is ground).
        self.steer = np.zeros(STEER.size)
        self.road_angle = (
            self.steer[STEER.theta : STEER.theta + 1] if self.eps else self.q[self.nv - 1 :]
        )
        self._wheel_inertia = self.wheel_inertia_kgm2
        self._force = np.zeros(6)
        self._force_step = np.zeros(6)
        #: Torque of the hands on the wheel over the last step and the column sensor reading
        #: of that step [N m] (valid after advance()).
        self.hand_torque_step_nm = 0.0
        self.sensor_torque_nm = 0.0
        self._rhs = np.zeros(self.nv)
        self._a_mat = np.zeros((self.nv, self.nv))
        self._dv = np.zeros(self.nv)
        #: Generalized cabin inertial force f_cabin on every joint [N m] (blocks/cabin.py), added
        #: to the step's right-hand side when ``cabin_loads`` is True (set by the closed loop).
        self.cabin_gen_force = np.zeros(self.nv)
        self.cabin_loads = False
        self._a_full = np.zeros(self.nv)
        self._steps = 0
        #: The hands' grip state (kernels.grip ``GRIP_STATE``): mode, grip points' rim angles,
        #: activation, ... per hand. Updated in place (engines hold views of it).
        self.grip_state = initial_grip_state()
        #: Each hand's grip activation g (2,) [1], a view of the grip state.
        self.grip_activation = self.grip_state[GRIP_STATE.span("activation")]
        #: Each grip point's rim angle (2,) [rad], a view of the grip state.
        self.grip_rim_angle = self.grip_state[GRIP_STATE.span("rim_angle")]
        #: True when the hands may regrip (an arm engine with a regripping hand style sets it):
        #: the rim points then follow the grip state's rim angles.
        self.moving_grips = False
        self._wheel_jid = model.getJointId(WHEEL_JOINT)
        #: The nominal grip points in the wheel joint's frame (2, 3) [m] (the rim frames'
        #: offsets; the URDF puts them on the wheel link, whose frame is the joint's).
        self.rim_offset0 = np.array([model.frames[f].placement.translation for f in self.rim_fids])
        self._rim_local = np.zeros(3)
        self._hand_pos = np.zeros((2, 3))
        self._wheel_placement = np.zeros(12)
        k, c = self.grip.stiffness_n_per_m, self.grip.damping_ns_per_m
        self.terms = PlantTerms(self)
        self._w_grip = (self.dt_s * c if self._implicit_c else 0.0) + (
            self.dt_s**2 * k if self._implicit_k else 0.0
        )
        # The implicit parts of the step's grip force (kernels.grip.step_grip_force).
        self._damping_step = c if self._implicit_c else 0.0
        self._stiffness_step = self.dt_s * k if self._implicit_k else 0.0

    # -- set-up ---------------------------------------------------------------------------------
    def _rim_radius(self) -> float:
        pin.forwardKinematics(self.model, self.data, self.q)
        pin.updateFramePlacements(self.model, self.data)
        wheel_jid = self.model.getJointId(WHEEL_JOINT)
        centre = self.data.oMi[wheel_jid].translation
        return float(np.linalg.norm(self.data.oMf[self.rim_fids[0]].translation - centre))

    def set_state(self, q: np.ndarray, v: np.ndarray | None = None, t_s: float = 0.0) -> None:
        """Set the joint angles [rad], rates [rad/s] (default 0) and time [s]."""
        self.q[:] = q
        self.v[:] = 0.0 if v is None else v
        self.t_s = float(t_s)
        self._steps = 0
        if self.eps:  # the lower column at rest where the wheel is (no twist)
            self.steer[:] = 0.0
            self.steer[STEER.theta] = self.q[-1]
        self.grip_state[:] = initial_grip_state()  # in place: engines hold views

    def hold_aligning_load(self, load: tuple[float, float, float, float] | None) -> None:
        """Hold the steering block's aligning load over the next outer step (blocks/steering.py
        ``AligningLoad``: aligning torque at the pinion [N m] at theta_0, its slope [N m/rad],
        theta_0 [rad], the car's speed [m/s]); None: nothing (the paper's column)."""
        if load is None:
            return
        st = self.steer
        st[STEER.aligning0], st[STEER.aligning_slope], st[STEER.theta0], st[STEER.speed] = load

    @property
    def wheel_inertia_kgm2(self) -> float:
        """Inertia of the wheel about its column axis [kg m^2]."""
        jid = self.model.getJointId(WHEEL_JOINT)
        return float(self.model.inertias[jid].inertia[2, 2])

    @property
    def grip_weight(self) -> float:
        """Weight w of J_rel^T J_rel in the step matrix, dt c (implicit damping) + dt^2 k
        (implicit spring) [N s/m] (module docstring)."""
        return self._w_grip

    @property
    def damping_step(self) -> float:
        """Grip damping c the step treats implicitly (0 with the "explicit" scheme) [N s/m]."""
        return self._damping_step

    @property
    def stiffness_step(self) -> float:
        """dt k when the step treats the grip spring implicitly, else 0 [N s/m]."""
        return self._stiffness_step

    @property
    def step_count(self) -> int:
        """Steps taken since the last :meth:`set_state` (the divergence check runs every 64)."""
        return self._steps

    def set_clock(self, t_s: float, steps: int) -> None:
        """Set the time [s] and the step count, for a loop that advanced ``q`` and ``v`` over
        many steps itself (sim/compiled_loop.py)."""
        self.t_s = float(t_s)
        self._steps = int(steps)

    def advance_clock(self) -> None:
        """Count one step and advance the time by dt, for an engine that advanced ``q`` and
        ``v`` itself (the compiled core); :meth:`advance` does it on its own."""
        self.t_s += self.dt_s
        self._steps += 1

    # -- per-step terms -------------------------------------------------------------------------
    def compute(self) -> PlantTerms:
        """Rigid-body terms, grip kinematics and forces at the current (q, v); returns them.

        The hot loop of every simulation: two Pinocchio passes and a dozen small NumPy
        operations on preallocated, hand-stacked arrays (rows 0-2 right hand, 3-5 left).
        """
        model, data, q, v = self.model, self.data, self.q, self.v
        if not self.hands_on:
            # Hands off: the arms are not simulated (they rest), the wheel turns alone.
            self.hand_torque_on_wheel_nm = self.terms.hand_torque_nm = 0.0
            self.column_torque_nm = self._column_torque()
            return self.terms
        # CRBA in the WORLD convention fills the upper triangle of M and, on the way, the joint
        # placements and world Jacobians (tests compare with computeAllTerms).
        pin.crba(model, data, q, pin.Convention.WORLD)
        self.nle[:] = pin.nonLinearEffects(model, data, q, v)
        lwa = pin.LOCAL_WORLD_ALIGNED
        jh, jr = self._jh, self._jr
        (hr, hl), (rr, rl) = self.hand_fids, self.rim_fids
        upd, jac = pin.updateFramePlacement, pin.getFrameJacobian
        # updateFramePlacement returns the frame's world placement (only the 4 we need).
        if self.moving_grips:
            self._moving_rim_points()
        else:
            np.subtract(
                upd(model, data, hr).translation, upd(model, data, rr).translation, out=self._dp_r
            )
            np.subtract(
                upd(model, data, hl).translation, upd(model, data, rl).translation, out=self._dp_l
            )
            jr[0:3] = jac(model, data, rr, lwa)[:3]
            jr[3:6] = jac(model, data, rl, lwa)[:3]
        jh[0:3] = jac(model, data, hr, lwa)[:3]
        jh[3:6] = jac(model, data, hl, lwa)[:3]
        # The force laws are the kernels the compiled core runs (humads_pin.kernels.grip);
        # the kinematics above stay Pinocchio's, an independent check on the core's.
        jrel, force = self._jrel, self._force
        act = self.grip_activation
        grip_force(self._dp, jh, jr, v, self.grip.stiffness_n_per_m, self._c, act, jrel, force)
        generalized_grip_force(force, jrel, self.grip_gen_force)
        self.hand_torque_on_wheel_nm = hand_torque_on_wheel(jr, force, self.wheel_idx)
        self.terms.hand_torque_nm = self.hand_torque_on_wheel_nm
        self.column_torque_nm = self._column_torque()
        self.terms.mass_matrix_upper = data.M
        return self.terms

    def _column_torque(self) -> float:
        """The column law at the current state (the lower column at rest at 0: the paper's)."""
        st = self.steer
        return column_torque(
            self._column, 0, self.q[-1], self.v[-1], st[STEER.theta], st[STEER.omega]
        )

    def _external_wheel_torque(self, wheel_torque_nm: float) -> tuple[float, float]:
        """(torque on the wheel for the step's right-hand side [N m], addition to the wheel's
        diagonal of the step matrix [kg m^2]): the paper's column and the ADS explicit, or the
        EPS's implicit torsion bar with the ADS at its motor (kernels/steering.py)."""
        if not self.eps:
            return float(wheel_torque_nm) + self.column_torque_nm, 0.0
        return eps_prepare(
            self._column, 0, self.steer, float(self.q[-1]), float(self.v[-1]),
            float(wheel_torque_nm), self.dt_s,
        )  # fmt: skip

    def _moving_rim_points(self) -> None:
        """The grip points at their rim angles (the grip state), and their Jacobians from the
        wheel joint's (Pinocchio's): a rim point p moves with v_O + omega x (p - O)."""
        model, data = self.model, self.data
        wheel = data.oMi[self._wheel_jid]
        rot, origin = wheel.rotation, wheel.translation
        jw = pin.getJointJacobian(model, data, self._wheel_jid, pin.LOCAL_WORLD_ALIGNED)
        for b, fid in enumerate(self.hand_fids):
            rows = slice(3 * b, 3 * b + 3)
            rim_offset(self.rim_offset0[b], float(self.grip_rim_angle[b]), self._rim_local)
            arm = rot @ self._rim_local
            hand = pin.updateFramePlacement(model, data, fid).translation
            self._hand_pos[b] = hand
            self._dp[rows] = hand - (origin + arm)
            self._jr[rows] = jw[:3] - pin.skew(arm) @ jw[3:]
        self._wheel_placement[:9] = rot.ravel(order="F")
        self._wheel_placement[9:] = origin

    def hand_rim_angles(self) -> tuple[float, float, float, float]:
        """Each hand's rim angle (kernels.grip.hand_rim_angle, modulo whole turns) [rad] and
        distance from the rim [m] at the last computed state, with moving grips: right angle,
        left angle, right distance, left distance."""
        wp, p0, hp = self._wheel_placement, self.rim_offset0, self._hand_pos
        a_r, o_r = hand_rim_angle(hp[0, 0], hp[0, 1], hp[0, 2], wp, p0[0])
        a_l, o_l = hand_rim_angle(hp[1, 0], hp[1, 1], hp[1, 2], wp, p0[1])
        return a_r, a_l, o_r, o_l

    @property
    def mass_matrix(self) -> np.ndarray:
        """Full, symmetric joint-space inertia matrix at the last computed state [kg m^2]."""
        m = self.data.M
        return np.triu(m) + np.triu(m, 1).T

    @property
    def gs(self) -> GripState:
        """Grip quantities of the last computed state, unstacked per hand (for tests, logs)."""
        g = self._gs
        for h, rows in ((0, slice(0, 3)), (1, slice(3, 6))):
            g.hand_jac[h] = self._jh[rows]
            g.rim_jac[h] = self._jr[rows]
            g.force_on_hand_world[h] = self._force[rows]
            g.rim_tangent_world[h] = self._jr[rows, self.wheel_idx] / self.rim_radius_m
            g.hand_pos_world[h] = self.data.oMf[self.hand_fids[h]].translation
            g.rim_pos_world[h] = self.data.oMf[self.rim_fids[h]].translation
        return g

    @property
    def hand_force_world(self) -> np.ndarray:
        """Forces of the rim on the hands [N], world frame, stacked (right xyz, left xyz)."""
        return self._force

    @property
    def hand_jacobians(self) -> np.ndarray:
        """Stacked hand point Jacobians (6 x nv), world-aligned, right rows first."""
        return self._jh

    @property
    def rim_jacobians(self) -> np.ndarray:
        """Stacked rim grip-point Jacobians (6 x nv); the wheel column is r times the tangent."""
        return self._jr

    def inverse_dynamics(self, a_arm: np.ndarray) -> np.ndarray:
        """tau = M(q) a + C(q, v) + N(q) for the arm joints (RNEA), eq. 3 without contacts."""
        self._a_full[: self.n_arm] = a_arm
        return pin.rnea(self.model, self.data, self.q, self.v, self._a_full)[: self.n_arm]

    def advance(self, tau_arm_nm: np.ndarray, wheel_torque_nm: float = 0.0) -> None:
        """One step with arm joint torques and an external torque on the wheel (ADS, test input).

        ``compute()`` must have been called at the current state. With the hands off only the
        wheel moves (the arm torques are ignored).
        """
        dt = self.dt_s
        w = self.wheel_idx
        q, v = self.q, self.v
        if not self.hands_on:
            if self.eps:
                ext, add = self._external_wheel_torque(wheel_torque_nm)
                dv_w = dt * ext / (self._wheel_inertia + add)
            else:
                dv_w = dt * (wheel_torque_nm + self.column_torque_nm) / self._wheel_inertia
            v[w] += dv_w
            q[w] += dt * v[w]
            self.hand_torque_step_nm = 0.0
            self.sensor_torque_nm = sensor_torque(0.0, self._wheel_inertia, dv_w, dt, 0.0)
            if self.eps:
                eps_finish(self.steer, dv_w, dt)
        else:
            dv = self._solve_step(tau_arm_nm, wheel_torque_nm)
            semi_implicit_update(q, v, dv, dt)
            if self.eps:
                eps_finish(self.steer, float(dv[w]), dt)
            # The grip force this step applied: the start-of-step spring, the damping at v+ (and,
            # with the "implicit" scheme, the spring's increment over the step, dt k J v+).
            f = self._force_step
            step_grip_force(
                self._jrel, dv, v, self._force, self._damping_step, self._stiffness_step,
                self.grip_activation, f,
            )  # fmt: skip
            self.hand_torque_step_nm = hand_torque_on_wheel(self._jr, f, w)
            # Column sensor between actuator and wheel (paper Fig. 3), T_hm - J_w dd(delta)
            # + f_cabin[w] (kernels.grip.sensor_torque says why).
            cabin = float(self.cabin_gen_force[w]) if self.cabin_loads else 0.0
            self.sensor_torque_nm = sensor_torque(
                self.hand_torque_step_nm, self._wheel_inertia, float(dv[w]), dt, cabin
            )
        self.t_s += dt
        self._steps += 1
        if self._steps % 64 == 0:
            self.check_finite()

    def _solve_step(self, tau_arm_nm: np.ndarray, wheel_torque_nm: float) -> np.ndarray:
        """Velocity increment dv of one imex step (module docstring), hands on the rim."""
        # Upper triangle of M + w J^T J and the right-hand side, then its Cholesky solve: the
        # kernels of the compiled core (humads_pin.kernels.integrator).
        tau = np.asarray(tau_arm_nm, dtype=np.float64)
        ext, add = self._external_wheel_torque(wheel_torque_nm)
        step_system(
            self.data.M, self.nle, self._jrel, self._force, tau,
            ext, self.cabin_gen_force,
            bool(self.cabin_loads), self.v, self.dt_s, self._w_grip, self._stiffness_step,
            self.grip_activation, self._a_mat, self._rhs,
        )  # fmt: skip
        if add != 0.0:
            self._a_mat[self.wheel_idx, self.wheel_idx] += add
        info = cholesky_solve(self._a_mat, self._rhs, self._dv)
        if info != 0:
            raise SimulationError(f"singular step matrix at t={self.t_s:.4f} s (LAPACK {info})")
        return self._dv

    def check_finite(self) -> None:
        """Stop with a clear error if the state is not finite or beyond physical bounds."""
        if np.isfinite(self.q).all() and np.abs(self.v).max() < MAX_JOINT_SPEED_RADPS:
            return
        bad = int(np.argmax(~np.isfinite(self.v) | (np.abs(self.v) >= MAX_JOINT_SPEED_RADPS)))
        raise SimulationError(
            f"arm-wheel dynamics diverged at t={self.t_s:.4f} s: "
            f"joint {self._name(bad)} velocity {self.v[bad]:.3g} rad/s "
            f"(bound {MAX_JOINT_SPEED_RADPS:g} rad/s)"
        )

    def _name(self, i: int) -> str:
        return self.arm_joint_names[i] if i < self.n_arm else WHEEL_JOINT

    def grip_stable_dt_s(self) -> float:
        """Largest step the explicit grip springs allow at the current posture [s], or inf.

        Symplectic Euler on an undamped mode is stable for omega dt < 2; we allow half of that,
        omega_max dt <= 1, omega_max^2 the largest eigenvalue of (k J^T J, M).
        """
        if self._implicit_k or not self.hands_on:
            return math.inf
        self.compute()
        lam = eigh(
            self.grip.stiffness_n_per_m * (self._jrel.T @ self._jrel),
            self.mass_matrix,
            eigvals_only=True,
        )
        return 1.0 / math.sqrt(float(lam.max()))

    def check_step_stable(self) -> None:
        """Raise InputError naming the bound if dt is too large for this model's grips."""
        bound = self.grip_stable_dt_s()
        if self.dt_s > bound:
            raise InputError(
                f"dt={self.dt_s:g} s is invalid: allowed range is 0 < dt <= "
                f"{bound:.4g} s for this model (its stiffest grip mode, "
                f"{1 / bound / (2 * math.pi):.0f} Hz, needs omega dt <= 1 with the "
                f"{self.grip_scheme!r} grip scheme)"
            )

    # -- diagnostics ----------------------------------------------------------------------------
    def energy_j(self) -> dict[str, float]:
        """Kinetic, gravity, grip-spring and column-spring energy at the current state [J]
        (with the EPS "column" is the torsion bar's spring plus the lower column's kinetic
        energy)."""
        model, data = self.model, self.data
        kin = pin.computeKineticEnergy(model, data, self.q, self.v)
        pot = pin.computePotentialEnergy(model, data, self.q)
        pin.updateFramePlacements(model, data)
        d = [
            data.oMf[h].translation - data.oMf[r].translation
            for h, r in zip(self.hand_fids, self.rim_fids, strict=True)
        ]
        grip = 0.5 * self.grip.stiffness_n_per_m * sum(float(x @ x) for x in d)
        delta = float(self.q[self.wheel_idx])
        col = (
            eps_energy(self._column, 0, self.steer, delta)
            if self.eps
            else column_energy(self._column, 0, delta, 0.0)
        )
        return {
            "kinetic": kin,
            "gravity": pot,
            "grip": grip,
            "column": col,
            "total": kin + pot + grip + col,
        }
