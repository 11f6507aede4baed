"""A compiled arm-wheel core: planner, controller and plant step in one numba function.

The reference engine (:class:`~humads_pin.blocks.plant.ArmWheelPlant`,
:class:`~humads_pin.blocks.planner.PostureTable`,
:class:`~humads_pin.blocks.controller.MotionController`) spends a physics step in ~40 calls from
Python into C at 0.3-2 us each (docs/performance.md). :class:`CompiledCore` does the same step
with exactly two Pinocchio calls from Python, ``crba`` (WORLD convention: it also fills the joint
placements ``data.oMi`` and the world Jacobians ``data.J``) and ``nonLinearEffects``, and one
numba function for everything else. That function is a sequence of the physics kernels of
:mod:`humads_pin.kernels`, the same functions the reference engine calls (numba inlines them):

- :func:`~humads_pin.kernels.grip.grip_kinematics`: the four grip-frame placements and their
  world-aligned point Jacobians from ``data.J`` (the reference takes Pinocchio's frame
  Jacobians instead: an independent check of these kinematics);
- the grip spring-damper forces, the hands' torque on the wheel T_hm and the column torque;
- the planner: the reach saturation of :meth:`PostureTable.plan` and the spline of
  :meth:`PostureTable.desired`;
- the controller, eq. 5 and its force term as :meth:`MotionController.torque`, and eq. 3 as
  tau = M_aa a + b_a;
- the grip step of :meth:`ArmWheelPlant.advance` for every scheme of ``GRIP_SCHEMES``: the step
  matrix M + w J_rel^T J_rel, its Cholesky solve, the semi-implicit Euler update, the step's
  grip force, T_hm over the step and the column sensor;
- the divergence check every 64 steps (the error itself is raised from Python with the plant's
  text, as are the out-of-table and singular-matrix errors).

Its parameters and work arrays are two flat vectors laid out by name (:data:`PAR`,
:data:`WORK`, :class:`~humads_pin.kernels.layout.Layout`), filled from the plant's, table's and
gains' public attributes.

``data.M``, ``data.nle``, ``data.J`` and the joint placements are read through NumPy views of
Pinocchio's own memory, set up once and checked at set-up to stay live (same memory after the
calls, same values as a fresh ``Data``); if they do not, the core copies them every step.

Numba compiles the function on first use (``cache=True``: once per machine and numba version;
:func:`warm_up` prints one line to stderr when it has to compile).
"""

from __future__ import annotations

import ctypes
import sys
import time
from typing import Any

import numpy as np
import pinocchio as pin
from numba import njit, typeof

from humads_pin.blocks.body import ARM_JOINTS, WHEEL_JOINT
from humads_pin.blocks.controller import DriverGains
from humads_pin.blocks.planner import HandsParams, PostureTable
from humads_pin.blocks.plant import MAX_JOINT_SPEED_RADPS, ArmWheelPlant
from humads_pin.core.errors import InputError, SimulationError
from humads_pin.kernels import source_digest
from humads_pin.kernels.column import column_torque
from humads_pin.kernels.controller import force_term, inverse_dynamics_arm, motion_acceleration
from humads_pin.kernels.grip import (
    GRIP_STATE,
    frame_point,
    grip_activation,
    grip_force,
    grip_kinematics,
    hand_rim_angle,
    hand_torque_on_wheel,
    rim_offset,
    sensor_torque,
    step_grip_force,
)
from humads_pin.kernels.integrator import (
    cholesky_solve,
    semi_implicit_update,
    state_within_bounds,
    step_system,
)
from humads_pin.kernels.layout import Layout
from humads_pin.kernels.planner import (
    REGRIP,
    plan_hands,
    plan_reach,
    spline_interval,
    spline_rates,
    spline_rates_side,
)
from humads_pin.kernels.steering import EPS, STEER, eps_finish, eps_prepare

#: Joints of the driver model: the arm joints, then the wheel (ArmWheelPlant checks the model).
NV = len(ARM_JOINTS) + 1
NA = NV - 1

#: The parameter vector: grip, step and column (the paper's column in the EPS layout's first fields,
#: or the EPS, kernels/steering.py) and whether it is the EPS (1.0); gains; planner saturations and
#: spline grid; divergence bound; cabin loads on (1.0) or off; then per grip frame f = 0..3 (right
#: hand, left hand, right rim point, left rim point) its parent joint id, its offset in the parent
#: joint frame (3 each) and its support mask (1.0 where joint j's velocity moves it, NV each).
PAR = Layout(
    (
        ("grip_k", 1),
        ("grip_c", 1),
        ("grip_weight", 1),
        ("damping_step", 1),
        ("stiffness_step", 1),
        ("dt", 1),
        ("column", EPS.size),
        ("eps", 1),
        ("wheel_inertia", 1),
        ("kp", 1),
        ("kd", 1),
        ("kf", 1),
        ("kgs", 1),
        ("rim_radius", 1),
        ("error_start", 1),
        ("error_limit", 1),
        ("reach_start", 1),
        ("reach_limit", 1),
        ("spline_x0", 1),
        ("spline_h", 1),
        ("spline_n", 1),
        ("max_speed", 1),
        ("cabin", 1),
        ("frame_joint", 4),
        ("frame_offset", 12),
        ("frame_support", 4 * NV),
        # regripping hands (blocks/planner.py HandsParams): on (1.0) or off, the regrip
        # planner's parameters, each arm joint's arm (0.0 right, 1.0 left), the wheel joint's
        # id and the nominal grip points in its frame (right xyz, left xyz)
        ("moving", 1),
        ("regrip", REGRIP.size),
        ("side", NA),
        ("wheel_joint", 1),
        ("rim_offset0", 6),
    )
)

#: The outputs of a step, the ``outputs`` row of every arm engine (blocks/arm.py): the first fields
#: of the work vector, named as the diagram's signals (sim/diagram.py) where they are logged. Values
#: of the start of the step, except the step's own T_hm and sensor: T_hm [N m], the column torque
#: [N m], the planned angle [rad] and its two time derivatives [rad/s, rad/s^2], T_hm over the step
#: [N m], the column sensor [N m], the EPS's boost and the aligning torque at the pinion of the step
#: [N m] (0 with the paper's column), the arm joint torques [N m] and desired angles [rad], and the
#: rim's forces on the hands [N] (world frame, rows 0-2 the right hand, 3-5 the left, as the grip
#: kernels stack them).
OUTPUT = Layout(
    (
        ("driver_torque", 1),
        ("column_torque", 1),
        ("steering_ref_driver", 1),
        ("planned_rate", 1),
        ("planned_accel", 1),
        ("hand_torque_step", 1),
        ("sensor_torque", 1),
        ("assist_torque", 1),
        ("aligning_torque", 1),
        ("joint_torque", NA),
        ("joint_angle_desired", NA),
        ("hand_force", 6),
        ("right_grip_activation", 1),
        ("left_grip_activation", 1),
        ("right_grip_rim_angle", 1),
        ("left_grip_rim_angle", 1),
    )
)

#: The work vector: the outputs (:data:`OUTPUT`), then scratch.
WORK = Layout(
    (
        *OUTPUT.fields,
        # scratch
        ("jh", 6 * NV),
        ("jr", 6 * NV),
        ("jrel", 6 * NV),
        ("a_mat", NV * NV),
        ("rhs", NV),
        ("dv", NV),
        ("v_d", NA),
        ("a_d", NA),
        ("acc", NA),
        ("tmp6", 6),
        ("dp", 6),
        ("f_step", 6),
        ("rim_frames", 12),
        ("hands", 6),
    )
)
_P = PAR.offsets
_W = WORK.offsets
_ST = STEER.offsets
_G = GRIP_STATE.offsets
_RG = REGRIP.offsets

#: Return codes of the compiled step (positive values are LAPACK-style Cholesky failures).
_RC_OK = 0
_RC_TABLE = -1
_RC_DIVERGED = -2


#: numba's target option turning reference counting off (see _make_core_step).
_NO_NRT: dict[str, Any] = {"_nrt": False}


def _make_core_step(kernels_digest: str) -> Any:
    """The fused step, its numba cache keyed also by the kernels' source (``kernels_digest``):
    numba would otherwise reuse a cached core compiled against older kernels."""

    # _nrt=False: no reference counting. The core allocates nothing and every array it sees
    # is held by the caller for the call, so the counts would only cost: with the kernels
    # inlined, numba emits ~170 atomic incref/decref calls per step (measured ~10 % of the
    # compiled function's time).
    @njit(cache=True, **_NO_NRT)
    def _core_step(
        m_up: np.ndarray,
        nle: np.ndarray,
        jac: np.ndarray,
        omi: np.ndarray,
        q: np.ndarray,
        v: np.ndarray,
        par: np.ndarray,
        coef: np.ndarray,
        w: np.ndarray,
        d_raw: float,
        d_raw_dot: float,
        d_raw_ddot: float,
        wheel_torque: float,
        step_no: int,
        f_cab: np.ndarray,
        st: np.ndarray,
        gst: np.ndarray,
    ) -> int:
        """One step from (q, v); updates q, v in place and fills W. Returns a ``_RC_*`` code."""
        _ = kernels_digest  # part of the cache key only
        wi = NV - 1
        tau = w[_W.joint_torque : _W.joint_torque + NA]
        q_d = w[_W.joint_angle_desired : _W.joint_angle_desired + NA]
        force = w[_W.hand_force : _W.hand_force + 6]
        jh = w[_W.jh : _W.jh + 6 * NV].reshape((6, NV))
        jr = w[_W.jr : _W.jr + 6 * NV].reshape((6, NV))
        jrel = w[_W.jrel : _W.jrel + 6 * NV].reshape((6, NV))
        a_mat = w[_W.a_mat : _W.a_mat + NV * NV].reshape((NV, NV))
        rhs = w[_W.rhs : _W.rhs + NV]
        dv = w[_W.dv : _W.dv + NV]
        v_d = w[_W.v_d : _W.v_d + NA]
        a_d = w[_W.a_d : _W.a_d + NA]
        acc = w[_W.acc : _W.acc + NA]
        tmp6 = w[_W.tmp6 : _W.tmp6 + 6]
        dp = w[_W.dp : _W.dp + 6]
        f_step = w[_W.f_step : _W.f_step + 6]
        frame_joint = par[_P.frame_joint : _P.frame_joint + 4]
        frame_offset = par[_P.frame_offset : _P.frame_offset + 12].reshape((4, 3))
        frame_support = par[_P.frame_support : _P.frame_support + 4 * NV].reshape((4, NV))

        act = gst[_G.activation : _G.activation + 2]
        moving = par[_P.moving] > 0.5
        rp = par[_P.regrip : _P.regrip + _RG.size]
        # Grip kinematics, forces, T_hm and the column torque at the start of the step.
        if moving:  # the grips' activation and rim points from the grip state
            grip_activation(gst, rp[_RG.release_s], rp[_RG.grip_s])
            offsets = w[_W.rim_frames : _W.rim_frames + 12].reshape((4, 3))
            for f in range(2):
                for c in range(3):
                    offsets[f, c] = frame_offset[f, c]
            for b in range(2):
                p0 = par[_P.rim_offset0 + 3 * b : _P.rim_offset0 + 3 * b + 3]
                rim_offset(p0, gst[_G.rim_angle + b], offsets[2 + b])
            grip_kinematics(omi, jac, frame_joint, offsets, frame_support, dp, jh, jr)
        else:
            grip_kinematics(omi, jac, frame_joint, frame_offset, frame_support, dp, jh, jr)
        grip_force(dp, jh, jr, v, par[_P.grip_k], par[_P.grip_c], act, jrel, force)
        w[_W.driver_torque] = hand_torque_on_wheel(jr, force, wi)
        col = column_torque(par, _P.column, q[wi], v[wi], st[_ST.theta], st[_ST.omega])
        w[_W.column_torque] = col

        # Planner: reach saturation (PostureTable.plan) and spline (PostureTable.desired).
        d_r, d_r_dot, d_r_ddot = plan_reach(
            d_raw, d_raw_dot, d_raw_ddot, q[wi], v[wi],
            par[_P.error_start], par[_P.error_limit], par[_P.reach_start], par[_P.reach_limit],
        )  # fmt: skip
        w[_W.steering_ref_driver], w[_W.planned_rate], w[_W.planned_accel] = d_r, d_r_dot, d_r_ddot
        x0, hh, n_int = par[_P.spline_x0], par[_P.spline_h], int(par[_P.spline_n])
        if moving:
            # Regrips (PostureTable with HandsParams): each arm at its own hand's angle.
            hands = w[_W.hands : _W.hands + 6].reshape((3, 2))
            wj = int(par[_P.wheel_joint])
            x, y, z = frame_point(omi, int(frame_joint[0]), frame_offset[0])
            p0 = par[_P.rim_offset0 : _P.rim_offset0 + 3]
            m_r, o_r = hand_rim_angle(x, y, z, omi[wj], p0)
            x, y, z = frame_point(omi, int(frame_joint[1]), frame_offset[1])
            p0 = par[_P.rim_offset0 + 3 : _P.rim_offset0 + 6]
            m_l, o_l = hand_rim_angle(x, y, z, omi[wj], p0)
            d_r, d_r_dot, d_r_ddot = plan_hands(
                gst, rp, q[wi], d_r, d_r_dot, d_r_ddot, m_r, m_l, o_r, o_l, par[_P.dt], hands
            )
            w[_W.steering_ref_driver], w[_W.planned_rate] = d_r, d_r_dot
            w[_W.planned_accel] = d_r_ddot
            for b in range(2):
                ii, xx = spline_interval(hands[0, b], x0, hh, n_int)
                if ii < 0:
                    return _RC_TABLE
                spline_rates_side(
                    coef, ii, xx, hands[1, b], hands[2, b], par[_P.side : _P.side + NA],
                    float(b), q_d, v_d, a_d,
                )  # fmt: skip
            w[_W.right_grip_activation] = gst[_G.activation]
            w[_W.left_grip_activation] = gst[_G.activation + 1]
            w[_W.right_grip_rim_angle] = gst[_G.rim_angle]
            w[_W.left_grip_rim_angle] = gst[_G.rim_angle + 1]
        else:
            ii, xx = spline_interval(d_r, x0, hh, n_int)
            if ii < 0:
                return _RC_TABLE
            spline_rates(coef, ii, xx, d_r_dot, d_r_ddot, q_d, v_d, a_d)

        # Controller: eq. 5 with its force term, eq. 3 as M_aa a + b_a.
        motion_acceleration(q, v, q_d, v_d, a_d, par[_P.kp], par[_P.kd], acc)
        kf = par[_P.kf]
        if kf != 0.0:
            force_term(
                acc, kf, par[_P.kgs], q[wi], d_r, par[_P.rim_radius], jr[:, wi], force, jh, act,
                tmp6,
            )  # fmt: skip
        inverse_dynamics_arm(m_up, nle, acc, tau)

        # Plant step (ArmWheelPlant.advance).
        dt = par[_P.dt]
        stiffness_step = par[_P.stiffness_step]
        eps = par[_P.eps] > 0.5
        # The paper's column and the ADS on the wheel, explicit; or the EPS's implicit torsion
        # bar with the ADS at its motor (kernels/steering.py).
        if eps:
            ext, add = eps_prepare(par, _P.column, st, q[wi], v[wi], wheel_torque, dt)
        else:
            ext, add = wheel_torque + col, 0.0
        step_system(
            m_up, nle, jrel, force, tau, ext, f_cab, par[_P.cabin] > 0.5, v, dt,
            par[_P.grip_weight], stiffness_step, act, a_mat, rhs,
        )  # fmt: skip
        if eps:
            a_mat[wi, wi] += add
        info = cholesky_solve(a_mat, rhs, dv)
        if info != 0:
            return info
        semi_implicit_update(q, v, dv, dt)
        if eps:
            eps_finish(st, dv[wi], dt)
            w[_W.assist_torque] = st[_ST.assist]
            w[_W.aligning_torque] = st[_ST.aligning]
        # The grip force this step applied, T_hm over the step and the column sensor.
        step_grip_force(jrel, dv, v, force, par[_P.damping_step], stiffness_step, act, f_step)
        ths = hand_torque_on_wheel(jr, f_step, wi)
        w[_W.hand_torque_step] = ths
        w[_W.sensor_torque] = sensor_torque(
            ths, par[_P.wheel_inertia], dv[wi], dt, par[_P.cabin] * f_cab[wi]
        )
        if step_no % 64 == 0 and not state_within_bounds(q, v, par[_P.max_speed]):
            return _RC_DIVERGED
        return _RC_OK

    return _core_step


_core_step = _make_core_step(source_digest())
#: The fused step, for a loop compiled around it (sim/compiled_loop.py calls it from numba):
#: ``core_step(m_up, nle, jac, omi, q, v, par, coef, w, d_raw, d_raw_dot, d_raw_ddot,
#: wheel_torque, step_no, f_cab, st, gst) -> rc``, :data:`RC_OK` when the step went through.
core_step = _core_step
RC_OK = _RC_OK


def _dummy_args(njoints: int = NV + 1, n_int: int = 200) -> tuple[Any, ...]:
    """Arguments with the types (dtype, rank, layout) the core passes, for compiling."""
    par = np.zeros(PAR.size)
    par[PAR.spline_h], par[PAR.spline_n], par[PAR.spline_x0] = 1.0, float(n_int), -1.0
    par[PAR.dt], par[PAR.grip_weight], par[PAR.rim_radius] = 1e-3, 1.0, 1.0
    m_up = np.asfortranarray(np.eye(NV))
    jac = np.asfortranarray(np.zeros((6, NV)))
    return (
        m_up,
        np.zeros(NV),
        jac,
        np.zeros((njoints, 12)),
        np.zeros(NV),
        np.zeros(NV),
        par,
        np.zeros((n_int, 4, NA)),
        np.zeros(WORK.size),
        0.0,
        0.0,
        0.0,
        0.0,
        1,
        np.zeros(NV),
        np.zeros(STEER.size),
        np.zeros(GRIP_STATE.size),
    )


def _cache_is_warm() -> bool | None:
    """Whether numba's on-disk cache holds the core for these argument types (None: unknown)."""
    try:
        args = _dummy_args()
        sig = tuple(typeof(a) for a in args)
        disp: Any = _core_step
        cache = disp._cache
        key = cache._index_key(sig, disp.targetctx.codegen())
        return key in cache._cache_file._load_index()
    except Exception:  # numba internals differ: say nothing rather than guess
        return None


_WARM: float | None = None


def warm_up(verbose: bool = True) -> float:
    """Compile (or load from numba's cache) the compiled core once per process.

    Prints ``compiling the arm-wheel core (first use only, ~N s)...`` to stderr only when the
    on-disk cache is cold. Returns the seconds this call took (0 after the first call).
    """
    global _WARM
    if _WARM is not None:
        return 0.0
    t0 = time.perf_counter()
    if verbose and _cache_is_warm() is False:
        print("compiling the arm-wheel core (first use only, ~15 s)...", file=sys.stderr)
    disp: Any = _core_step
    disp.compile(tuple(typeof(a) for a in _dummy_args()))
    # One signature only: later calls convert compatible arguments (an int torque, say)
    # instead of compiling another specialisation.
    disp.disable_compile()
    _WARM = time.perf_counter() - t0
    return _WARM


def _live_views(data: pin.Data, njoints: int) -> tuple[np.ndarray, ...] | None:
    """Views of data.M, data.nle, data.J and the joint placements, or None if not possible.

    The placements are read as one (njoints, 12) array (rotation column-major, translation)
    over ``data.oMi``'s storage when it is laid out contiguously, 96 bytes per SE3.
    """
    rot0 = data.oMi[0].rotation
    base = rot0.ctypes.data
    for i in range(njoints):
        r, t = data.oMi[i].rotation, data.oMi[i].translation
        if not (r.flags.f_contiguous and r.ctypes.data == base + 96 * i):
            return None
        if t.ctypes.data != base + 96 * i + 72:
            return None
    buf = (ctypes.c_double * (12 * njoints)).from_address(base)
    omi = np.ctypeslib.as_array(buf).reshape(njoints, 12)
    m, nle, jac = data.M, data.nle, data.J
    if not (m.flags.f_contiguous and jac.flags.f_contiguous and nle.flags.c_contiguous):
        return None
    return m, nle, jac, omi


class CompiledCore:
    """Planner, controller and plant step of one physics step, compiled (module docstring).

    Args:
        plant: the plant to advance (hands on the wheel); its ``q``, ``v`` and ``t_s`` are
            advanced in place.
        table: the posture table of the planner.
        gains: the driver mode's gains (eq. 5).

    After :meth:`step`, the attributes hold the values of the start of the step (as the
    reference loop logs them): ``tau`` (n_arm,) [N m], ``q_d`` (n_arm,) [rad], ``hand_force``
    (6,) [N] (rim on hands, world, right xyz then left xyz), ``hand_torque_nm`` (T_hm) [N m],
    ``column_torque_nm`` [N m], ``planned_rad`` (the planned angle after the reach saturation);
    and of the step itself ``sensor_torque_nm`` [N m]. The arrays are overwritten by the next
    step (copy them to keep them).
    """

    def __init__(
        self,
        plant: ArmWheelPlant,
        table: PostureTable,
        gains: DriverGains,
        hands: HandsParams | None = None,
    ) -> None:
        if not plant.hands_on:
            raise InputError(
                "the compiled engine needs the hands on the wheel: hands-off runs use the "
                "reference engine (the wheel alone)"
            )
        warm_up()
        self.plant, self.table, self.gains = plant, table, gains
        model, data = plant.model, plant.data
        nv, na = plant.nv, plant.n_arm
        if table.n_arm != na:
            raise InputError("posture table and plant have different arm joints")
        if nv != NV:
            raise InputError(f"the compiled engine is built for {NV} joints, the model has {nv}")
        self._nv = nv
        par = np.zeros(PAR.size)
        g = plant.grip
        par[PAR.grip_k], par[PAR.grip_c] = g.stiffness_n_per_m, g.damping_ns_per_m
        par[PAR.grip_weight] = plant.grip_weight
        par[PAR.damping_step] = plant.damping_step
        par[PAR.stiffness_step] = plant.stiffness_step
        par[PAR.dt] = plant.dt_s
        col = plant.steering.vector() if plant.eps else plant.column.vector()
        par[PAR.column : PAR.column + col.size] = col
        par[PAR.eps] = float(plant.eps)
        par[PAR.wheel_inertia] = plant.wheel_inertia_kgm2
        par[PAR.kp], par[PAR.kd], par[PAR.kf] = gains.kp_per_s2, gains.kd_per_s, gains.kf
        par[PAR.kgs], par[PAR.rim_radius] = gains.kgs_n_per_rad, plant.rim_radius_m
        par[PAR.error_start], par[PAR.error_limit] = table.error_reach
        par[PAR.reach_start], par[PAR.reach_limit] = table.reach
        x0, h, n_int = table.spline_grid
        par[PAR.spline_x0], par[PAR.spline_h], par[PAR.spline_n] = x0, h, float(n_int)
        par[PAR.max_speed] = MAX_JOINT_SPEED_RADPS
        par[PAR.cabin] = float(plant.cabin_loads)
        joint, offset = par[PAR.span("frame_joint")], par[PAR.span("frame_offset")].reshape(4, 3)
        support = par[PAR.span("frame_support")].reshape(4, nv)
        for f, fid in enumerate((*plant.hand_fids, *plant.rim_fids)):
            frame = model.frames[fid]
            jid = frame.parentJoint
            joint[f] = jid
            offset[f] = frame.placement.translation
            for sj in model.supports[jid]:
                if sj > 0:
                    iv = model.idx_vs[sj]
                    support[f, iv : iv + model.nvs[sj]] = 1.0
        hands = hands or HandsParams()
        plant.moving_grips = hands.regrips
        par[PAR.moving] = float(hands.regrips)
        par[PAR.span("regrip")] = hands.vector(table.reach)
        if hands.regrips:  # the wheel's reach; each hand keeps the table's (plan_hands)
            par[PAR.reach_start], par[PAR.reach_limit] = table.wheel_reach(hands)
            par[PAR.error_start], par[PAR.error_limit] = table.lead_reach(hands)
        par[PAR.span("side")] = [0.0 if n.startswith("r_") else 1.0 for n in plant.arm_joint_names]
        par[PAR.wheel_joint] = model.getJointId(WHEEL_JOINT)
        par[PAR.span("rim_offset0")] = plant.rim_offset0.ravel()
        self._par = par
        #: The fused step's parameter vector (:data:`PAR`), spline coefficients and work vector
        #: (:data:`WORK`), for a loop that calls the step itself (sim/compiled_loop.py).
        self.parameters = par
        self._gst = plant.grip_state
        self._advance_clock = plant.advance_clock  # bound once: called every step
        self._coef = np.array(table.spline_coefficients, dtype=np.float64, order="C")
        self._w = np.zeros(WORK.size)
        self.coefficients = self._coef
        self.work = self._w
        self.tau = self._w[WORK.span("joint_torque")]
        self.q_d = self._w[WORK.span("joint_angle_desired")]
        self.hand_force = self._w[WORK.span("hand_force")]
        self._w[WORK.right_grip_activation] = self._w[WORK.left_grip_activation] = 1.0
        #: The scalar outputs as one live array, for cheap logging (the properties below read
        #: it): T_hm at the start of the step, column torque, planned angle, its rate and
        #: acceleration, T_hm over the step, sensor, the EPS's boost and aligning torque
        #: [N m, N m, rad, rad/s, rad/s^2, N m, N m, N m, N m].
        self.scalars = self._w[: WORK.joint_torque]
        #: Every output of the step as one live row, layout :data:`OUTPUT` (the closed loop
        #: copies it).
        self.outputs = self._w[: OUTPUT.size]
        views = _live_views(data, model.njoints)
        self.live = views is not None and self._views_are_live(views)
        if views is not None and self.live:
            self._m, self._nle, self._jac, self._omi = views
        else:
            self._m = np.asfortranarray(np.zeros((nv, nv)))
            self._nle = np.zeros(nv)
            self._jac = np.asfortranarray(np.zeros((6, nv)))
            self._omi = np.zeros((model.njoints, 12))

    def _views_are_live(self, views: tuple[np.ndarray, ...]) -> bool:
        """The views show what the two Pinocchio calls compute, call after call."""
        p = self.plant
        model, data = p.model, p.data
        rng = np.random.default_rng(0)
        ref = model.createData()
        for _ in range(2):
            q = pin.randomConfiguration(model)
            v = rng.standard_normal(model.nv)
            for d in (data, ref):
                pin.crba(model, d, q, pin.Convention.WORLD)
                pin.nonLinearEffects(model, d, q, v)
            m, nle, jac, omi = views
            if not (
                np.shares_memory(m, data.M)
                and np.shares_memory(nle, data.nle)
                and np.shares_memory(jac, data.J)
            ):
                return False
            if not (
                np.array_equal(np.triu(m), np.triu(ref.M))
                and np.array_equal(nle, ref.nle)
                and np.array_equal(jac, ref.J)
            ):
                return False
            for i in range(model.njoints):
                if not (
                    np.array_equal(omi[i, :9], ref.oMi[i].rotation.ravel(order="F"))
                    and np.array_equal(omi[i, 9:], ref.oMi[i].translation)
                ):
                    return False
        return True

    def _copy_terms(self) -> None:
        """Fallback when Pinocchio's arrays are not live views: copy them (slower)."""
        data = self.plant.data
        self._m[:] = data.M
        self._nle[:] = data.nle
        self._jac[:] = data.J
        for i in range(self._omi.shape[0]):
            self._omi[i, :9] = data.oMi[i].rotation.ravel(order="F")
            self._omi[i, 9:] = data.oMi[i].translation

    def step(
        self, d_raw: float, d_raw_dot: float, d_raw_ddot: float, wheel_torque_nm: float
    ) -> None:
        """One physics step from the plant's current (q, v): plan, control, advance.

        Args:
            d_raw: the driver's steering reference before the reach saturation [rad].
            d_raw_dot: its rate [rad/s].
            d_raw_ddot: its acceleration [rad/s^2].
            wheel_torque_nm: external torque on the wheel over the step (ADS) [N m].

        Raises:
            SimulationError: the planned angle is outside the posture table (state not
                advanced), the step matrix is singular, or the divergence check (every 64
                steps) finds a non-finite or too fast state (state advanced, as the plant does).
        """
        p = self.plant
        model, data, q, v = p.model, p.data, p.q, p.v
        pin.crba(model, data, q, pin.Convention.WORLD)
        pin.nonLinearEffects(model, data, q, v)
        if not self.live:
            self._copy_terms()
        steps = p.step_count + 1
        rc = _core_step(
            self._m,
            self._nle,
            self._jac,
            self._omi,
            q,
            v,
            self._par,
            self._coef,
            self._w,
            d_raw,
            d_raw_dot,
            d_raw_ddot,
            wheel_torque_nm,
            steps,
            p.cabin_gen_force,
            p.steer,
            self._gst,
        )
        if rc == _RC_OK:
            self._advance_clock()
            return
        self._fail(rc)

    def _fail(self, rc: int) -> None:
        p = self.plant
        if rc == _RC_TABLE:
            self.table.evaluate(self.planned_rad)  # raises the planner's own error
            raise SimulationError(f"planned angle {self.planned_rad!r} rad outside the table")
        if rc == _RC_DIVERGED:
            p.advance_clock()
            p.check_finite()  # raises the plant's own error
            raise SimulationError(f"arm-wheel dynamics diverged at t={p.t_s:.4f} s")
        raise SimulationError(f"singular step matrix at t={p.t_s:.4f} s (LAPACK {rc})")

    @property
    def hand_torque_nm(self) -> float:
        """Torque of the hands on the wheel at the start of the step, T_hm [N m]."""
        return float(self._w[WORK.driver_torque])

    @property
    def column_torque_nm(self) -> float:
        """Column self-aligning torque at the start of the step, eq. 7 [N m]."""
        return float(self._w[WORK.column_torque])

    @property
    def planned_rad(self) -> float:
        """The angle the planner planned for (after the reach saturation) [rad]."""
        return float(self._w[WORK.steering_ref_driver])

    @property
    def planned_rates(self) -> tuple[float, float]:
        """Rate and acceleration of the planned angle [rad/s, rad/s^2]."""
        return float(self._w[WORK.planned_rate]), float(self._w[WORK.planned_accel])

    @property
    def hand_torque_step_nm(self) -> float:
        """Torque of the hands on the wheel over the step (as ``plant.hand_torque_step_nm``)."""
        return float(self._w[WORK.hand_torque_step])

    @property
    def sensor_torque_nm(self) -> float:
        """Column sensor reading of the step, T_hm - J_w dd(delta) [N m]."""
        return float(self._w[WORK.sensor_torque])

    @property
    def assist_torque_nm(self) -> float:
        """The EPS motor's boost torque at the pinion over the step [N m] (0: paper's column)."""
        return float(self._w[WORK.assist_torque])

    @property
    def aligning_torque_nm(self) -> float:
        """The tyres' aligning torque at the pinion over the step [N m] (0: paper's column)."""
        return float(self._w[WORK.aligning_torque])
