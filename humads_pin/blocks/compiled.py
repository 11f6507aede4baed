"""A compiled arm-wheel core: planner, controller and plant step in one numba function.

The reference engine (:class:`~humads_pin.blocks.plant.ArmWheelPlant`,
:class:`~humads_pin.blocks.planner.PostureTable`,
:class:`~humads_pin.blocks.controller.MotionController`) spends a physics step in ~40 calls from
Python into C at 0.3-2 us each (docs/performance.md). :class:`CompiledCore` does the same step
with exactly two Pinocchio calls from Python, ``crba`` (WORLD convention: it also fills the joint
placements ``data.oMi`` and the world Jacobians ``data.J``) and ``nonLinearEffects``, and one
numba function for everything else:

- the four grip-frame placements (parent joint placement times the frame's placement) and their
  world-aligned point Jacobians from ``data.J`` (column j is a spatial motion at the world origin;
  the velocity of a point p is lin + ang x p; columns outside the frame's support are zero);
- the grip spring-damper forces, the hands' torque on the wheel T_hm and the column torque;
- the planner: the reach saturation of :meth:`PostureTable.plan` (with its fast path) and the
  spline of :meth:`PostureTable.desired`;
- the controller, eq. 5 and the force term as :meth:`MotionController.torque`, and eq. 3 as
  tau = M_aa a + b_a (the RNEA of the reference, M symmetric from CRBA's upper triangle);
- the grip step of :meth:`ArmWheelPlant.advance` for every scheme of ``GRIP_SCHEMES``: the step
  matrix M + w J_rel^T J_rel factored by a 9 x 9 Cholesky, the semi-implicit Euler update, the
  step's grip force, T_hm over the step and the column sensor;
- the divergence check every 64 steps (the error itself is raised from Python with the plant's
  text, as are the out-of-table and singular-matrix errors).

``data.M``, ``data.nle``, ``data.J`` and the joint placements are read through NumPy views of
Pinocchio's own memory, set up once and checked at set-up to stay live (same memory after the
calls, same values as a fresh ``Data``); if they do not, the core copies them every step.

Numba compiles the function on first use (``cache=True``: once per machine and numba version;
:func:`warm_up` prints one line to stderr when it has to compile).
"""

from __future__ import annotations

import ctypes
import math
import sys
import time
from typing import Any

import numpy as np
import pinocchio as pin
from numba import njit, typeof

from humads_pin.blocks.controller import DriverGains
from humads_pin.blocks.planner import PostureTable
from humads_pin.blocks.plant import MAX_JOINT_SPEED_RADPS, ArmWheelPlant
from humads_pin.core.errors import InputError, SimulationError

# -- layout of the parameter vector P -------------------------------------------------------------
_K, _C, _WG, _IMPC, _IMPK, _DT, _KCOL, _CCOL, _JW = range(9)
_KP, _KD, _KF, _KGS, _RIM = range(9, 14)
_EA, _EL, _RA, _RL = range(14, 18)
_X0, _H, _NINT = range(18, 21)
_VMAX = 21
#: 1.0 when the cabin inertial loads f_cab are added to the step (plant.cabin_loads).
_CAB = 38
#: Per grip frame f = 0..3 (right hand, left hand, right rim point, left rim point): parent joint
#: id at _FJ + f, frame offset in the parent joint frame at _FP + 3 f, support mask (1.0 where the
#: joint's velocity moves the frame) at _FS + nv f.
_FJ = 22
_FP = 26
_FS = 39

# -- layout of the work vector W (outputs first, then scratch) ------------------------------------
#: Scalar outputs: T_hm at the start of the step, column torque, planned angle, its two time
#: derivatives, T_hm over the step, the column sensor [N m, rad, rad/s, rad/s^2].
_O_THM, _O_COL, _O_DR, _O_DRD, _O_DRDD, _O_THS, _O_SENS = range(7)
_O_TAU = 8  # 8 + n_arm values follow: tau, then q_d, then the 6 hand-force values.

#: Layout of a core's ``outputs`` row (the engine contract the closed loop logs in one copy):
#: scalars at these indices, then tau (n_arm), q_d (n_arm) and the hand forces (6) from
#: OUT_TAU on. Values of the start of the step, except the sensor (of the step itself).
OUT_HAND_TORQUE, OUT_COLUMN_TORQUE, OUT_PLANNED, OUT_SENSOR, OUT_TAU = (
    _O_THM, _O_COL, _O_DR, _O_SENS, _O_TAU,
)  # fmt: skip


def output_size(n_arm: int) -> int:
    """Length of a core's ``outputs`` row for ``n_arm`` arm joints."""
    return _O_TAU + 2 * n_arm + 6


#: Return codes of the compiled step (positive values are LAPACK-style Cholesky failures).
_RC_OK = 0
_RC_TABLE = -1
_RC_DIVERGED = -2


@njit(cache=True)
def _soft_saturate(
    x: float, x_dot: float, x_ddot: float, a: float, limit: float
) -> tuple[float, float, float]:
    """numba twin of :func:`humads_pin.blocks.planner.soft_saturate`."""
    if -a <= x <= a:
        return x, x_dot, x_ddot
    w = limit - a
    sgn = 1.0 if x > 0.0 else -1.0
    th = math.tanh((abs(x) - a) / w)
    sech2 = 1.0 - th * th
    d2 = -2.0 * sech2 * th / w * sgn
    return sgn * (a + w * th), sech2 * x_dot, d2 * x_dot * x_dot + sech2 * x_ddot


@njit(cache=True)
def _core_step(  # noqa: C901 - one physics step, deliberately in one piece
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
) -> int:
    """One step from (q, v); updates q, v in place and fills W. Returns a ``_RC_*`` code."""
    nv = q.shape[0]
    na = nv - 1
    wi = na
    k, c, dt = par[_K], par[_C], par[_DT]
    # Scratch blocks of W after the outputs.
    o = _O_TAU
    tau = w[o : o + na]
    q_d = w[o + na : o + 2 * na]
    force = w[o + 2 * na : o + 2 * na + 6]
    s = o + 2 * na + 6
    jh = w[s : s + 6 * nv].reshape((6, nv))
    s += 6 * nv
    jr = w[s : s + 6 * nv].reshape((6, nv))
    s += 6 * nv
    jrel = w[s : s + 6 * nv].reshape((6, nv))
    s += 6 * nv
    a_mat = w[s : s + nv * nv].reshape((nv, nv))
    s += nv * nv
    rhs = w[s : s + nv]
    s += nv
    dv = w[s : s + nv]
    s += nv
    v_d = w[s : s + na]
    s += na
    a_d = w[s : s + na]
    s += na
    acc = w[s : s + na]
    s += na
    tmp6 = w[s : s + 6]
    dp = w[s + 6 : s + 12]

    # ---- grip kinematics: frame positions and world-aligned point Jacobians ----------------
    for f in range(4):
        jid = int(par[_FJ + f])
        r0 = _FP + 3 * f
        px, py, pz = par[r0], par[r0 + 1], par[r0 + 2]
        # omi row: rotation column-major (9), then translation (3).
        x = omi[jid, 0] * px + omi[jid, 3] * py + omi[jid, 6] * pz + omi[jid, 9]
        y = omi[jid, 1] * px + omi[jid, 4] * py + omi[jid, 7] * pz + omi[jid, 10]
        z = omi[jid, 2] * px + omi[jid, 5] * py + omi[jid, 8] * pz + omi[jid, 11]
        out = jh if f < 2 else jr
        row = 3 * (f % 2)
        if f < 2:
            dp[row], dp[row + 1], dp[row + 2] = x, y, z
        else:
            dp[row] -= x
            dp[row + 1] -= y
            dp[row + 2] -= z
        for j in range(nv):
            if par[_FS + nv * f + j] > 0.5:
                lx, ly, lz = jac[0, j], jac[1, j], jac[2, j]
                ax, ay, az = jac[3, j], jac[4, j], jac[5, j]
                out[row, j] = lx + (ay * z - az * y)
                out[row + 1, j] = ly + (az * x - ax * z)
                out[row + 2, j] = lz + (ax * y - ay * x)
            else:
                out[row, j] = 0.0
                out[row + 1, j] = 0.0
                out[row + 2, j] = 0.0
    for i in range(6):
        for j in range(nv):
            jrel[i, j] = jh[i, j] - jr[i, j]
    # force = -k dp - c J_rel v (the rim on the hands)
    for i in range(6):
        t = 0.0
        for j in range(nv):
            t += jrel[i, j] * v[j]
        force[i] = dp[i] * -k - t * c
    thm = 0.0
    for i in range(6):
        thm += jr[i, wi] * force[i]
    thm = -thm
    col = -(par[_KCOL] * q[wi] + par[_CCOL] * v[wi])
    w[_O_THM] = thm
    w[_O_COL] = col

    # ---- planner: reach saturation (PostureTable.plan) and spline (PostureTable.desired) ----
    delta, delta_dot = q[wi], v[wi]
    e = d_raw - delta
    ea, ra = par[_EA], par[_RA]
    if -ea <= e <= ea and -ra <= d_raw <= ra:
        d_r, d_r_dot, d_r_ddot = d_raw, d_raw_dot, d_raw_ddot
    else:
        e, e_dot, e_ddot = _soft_saturate(e, d_raw_dot - delta_dot, d_raw_ddot, ea, par[_EL])
        d_r, d_r_dot, d_r_ddot = _soft_saturate(delta + e, delta_dot + e_dot, e_ddot, ra, par[_RL])
    w[_O_DR], w[_O_DRD], w[_O_DRDD] = d_r, d_r_dot, d_r_ddot
    x0, h, nint = par[_X0], par[_H], int(par[_NINT])
    u = (d_r - x0) / h
    if not (0.0 <= u <= nint):
        return _RC_TABLE
    ii = min(int(u), nint - 1)
    xx = d_r - (x0 + ii * h)
    x2 = xx * xx
    wv, av = d_r_dot, d_r_ddot
    d10, d11 = 3.0 * x2, 2.0 * xx
    b00, b01, b02 = x2 * xx, x2, xx
    b10, b11, b12 = d10 * wv, d11 * wv, wv
    b20, b21, b22 = 6.0 * xx * wv * wv + d10 * av, 2.0 * wv * wv + d11 * av, av
    cf = coef[ii]
    for j in range(na):
        c0, c1, c2, c3 = cf[0, j], cf[1, j], cf[2, j], cf[3, j]
        q_d[j] = b00 * c0 + b01 * c1 + b02 * c2 + c3
        v_d[j] = b10 * c0 + b11 * c1 + b12 * c2
        a_d[j] = b20 * c0 + b21 * c1 + b22 * c2

    # ---- controller: eq. 5, force term, eq. 3 as M_aa a + b_a ------------------------------
    kp, kd, kf = par[_KP], par[_KD], par[_KF]
    for j in range(na):
        acc[j] = (v[j] - v_d[j]) * -kd + a_d[j] - kp * (q[j] - q_d[j])
    if kf != 0.0:
        err = par[_KGS] * (q[wi] - d_r)
        sc = -err / par[_RIM]
        for i in range(6):
            tmp6[i] = jr[i, wi] * sc + force[i]
            if kf != 1.0:
                tmp6[i] *= kf
        for j in range(na):
            t = 0.0
            for i in range(6):
                t += tmp6[i] * jh[i, j]
            acc[j] += t
    for i in range(na):
        t = 0.0
        for j in range(na):
            t += (m_up[i, j] if i <= j else m_up[j, i]) * acc[j]
        tau[i] = t + nle[i]

    # ---- plant step (ArmWheelPlant.advance / _solve_step) ---------------------------------
    for i in range(nv):
        t = 0.0
        for r in range(6):
            t += force[r] * jrel[r, i]
        rhs[i] = t - nle[i]
    for i in range(na):
        rhs[i] += tau[i]
    rhs[wi] += wheel_torque + col
    if par[_CAB] > 0.5:  # cabin inertial loads (plant/cabin.py), as ArmWheelPlant._solve_step
        for i in range(nv):
            rhs[i] += f_cab[i]
    wg = par[_WG]
    impk = par[_IMPK] > 0.5
    for i in range(nv):
        for j in range(i, nv):
            g = 0.0
            if wg > 0.0:
                for r in range(6):
                    g += jrel[r, i] * jrel[r, j]
            a_mat[i, j] = g  # J^T J (upper), scaled below
    if wg > 0.0 and impk:
        kdt = dt * k
        for i in range(nv):
            t = 0.0
            for j in range(nv):
                t += (a_mat[i, j] if i <= j else a_mat[j, i]) * v[j]
            rhs[i] -= kdt * t
    for i in range(nv):
        for j in range(i, nv):
            a_mat[i, j] = a_mat[i, j] * wg + m_up[i, j]
    for i in range(nv):
        rhs[i] *= dt
    # Cholesky A = L L^T in the lower triangle (the upper one holds A).
    for j in range(nv):
        t = a_mat[j, j]
        for r in range(j):
            t -= a_mat[j, r] * a_mat[j, r]
        if not (t > 0.0):
            return j + 1
        ljj = math.sqrt(t)
        a_mat[j, j] = ljj
        for i in range(j + 1, nv):
            t = a_mat[j, i]
            for r in range(j):
                t -= a_mat[i, r] * a_mat[j, r]
            a_mat[i, j] = t / ljj
    for i in range(nv):  # L y = rhs
        t = rhs[i]
        for r in range(i):
            t -= a_mat[i, r] * dv[r]
        dv[i] = t / a_mat[i, i]
    for i in range(nv - 1, -1, -1):  # L^T dv = y
        t = dv[i]
        for r in range(i + 1, nv):
            t -= a_mat[r, i] * dv[r]
        dv[i] = t / a_mat[i, i]
    for i in range(nv):
        v[i] += dv[i]
        q[i] += dt * v[i]
    # The grip force this step applied, T_hm over the step and the column sensor.
    cstep = -c if par[_IMPC] > 0.5 else 0.0
    ths = 0.0
    for r in range(6):
        t = 0.0
        for j in range(nv):
            t += jrel[r, j] * dv[j]
        fr = t * cstep + force[r]
        if impk:
            t = 0.0
            for j in range(nv):
                t += jrel[r, j] * v[j]
            fr -= (dt * k) * t
        ths += jr[r, wi] * fr
    ths = -ths
    w[_O_THS] = ths
    # Plus the cabin's inertial torque on the wheel when the loads are on (plant.advance).
    w[_O_SENS] = ths - par[_JW] * dv[wi] / dt + par[_CAB] * f_cab[wi]
    if step_no % 64 == 0:
        vmax = par[_VMAX]
        for i in range(nv):
            if not (math.isfinite(q[i]) and abs(v[i]) < vmax):
                return _RC_DIVERGED
    return _RC_OK


def _work_size(nv: int) -> int:
    na = nv - 1
    return _O_TAU + 2 * na + 6 + 18 * nv + nv * nv + 2 * nv + 3 * na + 12


def _par_size(nv: int) -> int:
    return _FS + 4 * nv


def _dummy_args(nv: int = 9, njoints: int = 10, n_int: int = 200) -> tuple[Any, ...]:
    """Arguments with the types (dtype, rank, layout) the core passes, for compiling."""
    par = np.zeros(_par_size(nv))
    par[_H], par[_NINT], par[_X0] = 1.0, float(n_int), -1.0
    par[_DT], par[_WG], par[_RIM] = 1e-3, 1.0, 1.0
    m_up = np.asfortranarray(np.eye(nv))
    jac = np.asfortranarray(np.zeros((6, nv)))
    return (
        m_up,
        np.zeros(nv),
        jac,
        np.zeros((njoints, 12)),
        np.zeros(nv),
        np.zeros(nv),
        par,
        np.zeros((n_int, 4, nv - 1)),
        np.zeros(_work_size(nv)),
        0.0,
        0.0,
        0.0,
        0.0,
        1,
        np.zeros(nv),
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
        print("compiling the arm-wheel core (first use only, ~5 s)...", file=sys.stderr)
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

    def __init__(self, plant: ArmWheelPlant, table: PostureTable, gains: DriverGains) -> None:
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
        self._nv = nv
        par = np.zeros(_par_size(nv))
        g = plant.grip
        par[_K], par[_C] = g.stiffness_n_per_m, g.damping_ns_per_m
        par[_WG] = plant._w_grip
        par[_IMPC], par[_IMPK] = float(plant._implicit_c), float(plant._implicit_k)
        par[_DT] = plant.dt_s
        par[_KCOL], par[_CCOL] = plant.column.stiffness_nm_per_rad, plant.column.damping_nms_per_rad
        par[_JW] = plant.wheel_inertia_kgm2
        par[_KP], par[_KD], par[_KF] = gains.kp_per_s2, gains.kd_per_s, gains.kf
        par[_KGS], par[_RIM] = gains.kgs_n_per_rad, plant.rim_radius_m
        par[_EA], par[_EL] = table.error_reach
        par[_RA], par[_RL] = table.reach
        par[_X0], par[_H], par[_NINT] = table._x0, table._h, float(table._nint)
        par[_VMAX] = MAX_JOINT_SPEED_RADPS
        par[_CAB] = float(plant.cabin_loads)
        for f, fid in enumerate((*plant.hand_fids, *plant.rim_fids)):
            frame = model.frames[fid]
            jid = frame.parentJoint
            par[_FJ + f] = jid
            par[_FP + 3 * f : _FP + 3 * f + 3] = frame.placement.translation
            for sj in model.supports[jid]:
                if sj > 0:
                    iv = model.idx_vs[sj]
                    par[_FS + nv * f + iv : _FS + nv * f + iv + model.nvs[sj]] = 1.0
        self._par = par
        self._coef = np.ascontiguousarray(table._coef, dtype=np.float64)
        self._w = np.zeros(_work_size(nv))
        o = _O_TAU
        self.tau = self._w[o : o + na]
        self.q_d = self._w[o + na : o + 2 * na]
        self.hand_force = self._w[o + 2 * na : o + 2 * na + 6]
        #: The scalar outputs as one live array, for cheap logging (the properties below read
        #: it): T_hm at the start of the step, column torque, planned angle, its rate and
        #: acceleration, T_hm over the step, sensor [N m, N m, rad, rad/s, rad/s^2, N m, N m].
        self.scalars = self._w[: _O_TAU - 1]
        #: Every output of the step as one live row, layout OUT_* (the closed loop copies it).
        self.outputs = self._w[: output_size(na)]
        views = _live_views(data, model.njoints)
        self.live = views is not None and self._views_are_live(views)
        if views is not None and self.live:
            self._m, self._nle, self._jac, self._omi = views
        else:
            self._m = np.asfortranarray(np.zeros((nv, nv)))
            self._nle = np.zeros(nv)
            self._jac = np.asfortranarray(np.zeros((6, nv)))
            self._omi = np.zeros((model.njoints, 12))
        self._dt = plant.dt_s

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
        steps = p._steps + 1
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
        )
        if rc == _RC_OK:
            p.t_s += self._dt
            p._steps = steps
            return
        self._fail(rc, steps)

    def _fail(self, rc: int, steps: int) -> None:
        p = self.plant
        if rc == _RC_TABLE:
            self.table._interval(self.planned_rad)  # raises the planner's own error
            raise SimulationError(f"planned angle {self.planned_rad!r} rad outside the table")
        if rc == _RC_DIVERGED:
            p.t_s += self._dt
            p._steps = steps
            p.check_finite()  # raises the plant's own error
            raise SimulationError(f"arm-wheel dynamics diverged at t={p.t_s:.4f} s")
        raise SimulationError(f"singular step matrix at t={p.t_s:.4f} s (LAPACK {rc})")

    @property
    def hand_torque_nm(self) -> float:
        """Torque of the hands on the wheel at the start of the step, T_hm [N m]."""
        return float(self._w[_O_THM])

    @property
    def column_torque_nm(self) -> float:
        """Column self-aligning torque at the start of the step, eq. 7 [N m]."""
        return float(self._w[_O_COL])

    @property
    def planned_rad(self) -> float:
        """The angle the planner planned for (after the reach saturation) [rad]."""
        return float(self._w[_O_DR])

    @property
    def planned_rates(self) -> tuple[float, float]:
        """Rate and acceleration of the planned angle [rad/s, rad/s^2]."""
        return float(self._w[_O_DRD]), float(self._w[_O_DRDD])

    @property
    def hand_torque_step_nm(self) -> float:
        """Torque of the hands on the wheel over the step (as ``plant.hand_torque_step_nm``)."""
        return float(self._w[_O_THS])

    @property
    def sensor_torque_nm(self) -> float:
        """Column sensor reading of the step, T_hm - J_w dd(delta) [N m]."""
        return float(self._w[_O_SENS])
