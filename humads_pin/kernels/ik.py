"""The posture table's inverse kinematics compiled: forward kinematics of a chain of revolute
joints, the virtual markers' weighted residual with its Jacobian, and the Levenberg-Marquardt
solve of blocks/planner.py ``MarkerIK.solve``, step for step (same damping schedule, same
acceptance test, same stop), in one numba call.

The chain is read from the Pinocchio model once (:func:`chain_arrays` in blocks/planner.py):
per joint its parent, its ``q`` index, its placement in the parent (rotation, translation) and
its unit axis in its own frame; per marker frame its parent joint and its offset. Pinocchio
itself (frame placements and ``LOCAL_WORLD_ALIGNED`` Jacobians) stays the reference the tests
hold these kinematics to (tests/test_posture_fast.py). Why compiled: the Python solve spends
~160 us per residual in ~10 calls into Pinocchio and NumPy and needs ~12,000 residuals per
table (~2 s per body); here a residual costs ~2 us.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from humads_pin.kernels.integrator import cholesky_solve


@njit(cache=True)
def axis_rotation(axis: np.ndarray, angle: float, r: np.ndarray) -> None:
    """Rotation matrix of ``angle`` [rad] about the unit ``axis`` (Rodrigues) into ``r``."""
    c, s = math.cos(angle), math.sin(angle)
    x, y, z = axis[0], axis[1], axis[2]
    t = 1.0 - c
    r[0, 0] = c + x * x * t
    r[0, 1] = x * y * t - z * s
    r[0, 2] = x * z * t + y * s
    r[1, 0] = y * x * t + z * s
    r[1, 1] = c + y * y * t
    r[1, 2] = y * z * t - x * s
    r[2, 0] = z * x * t - y * s
    r[2, 1] = z * y * t + x * s
    r[2, 2] = c + z * z * t


@njit(cache=True)
def _joint_frames(
    q: np.ndarray,
    parents: np.ndarray,
    idx_q: np.ndarray,
    joint_rot: np.ndarray,
    joint_pos: np.ndarray,
    axes: np.ndarray,
    o_rot: np.ndarray,
    o_pos: np.ndarray,
    o_axis: np.ndarray,
    r_pj: np.ndarray,
    r_q: np.ndarray,
) -> None:
    """Every joint's world rotation, origin [m] and axis at ``q`` into ``o_rot`` (nj, 3, 3),
    ``o_pos`` (nj, 3) and ``o_axis`` (nj, 3), which must hold zeros in row 0 (the world,
    rotation the identity); ``r_pj``, ``r_q``: (3, 3) scratch."""
    nj = parents.shape[0]
    for j in range(1, nj):
        p = parents[j]
        for a in range(3):
            for b in range(3):
                r_pj[a, b] = (
                    o_rot[p, a, 0] * joint_rot[j, 0, b]
                    + o_rot[p, a, 1] * joint_rot[j, 1, b]
                    + o_rot[p, a, 2] * joint_rot[j, 2, b]
                )
        axis_rotation(axes[j], q[idx_q[j]], r_q)
        for a in range(3):
            o_axis[j, a] = (
                r_pj[a, 0] * axes[j, 0] + r_pj[a, 1] * axes[j, 1] + r_pj[a, 2] * axes[j, 2]
            )
            o_pos[j, a] = (
                o_rot[p, a, 0] * joint_pos[j, 0]
                + o_rot[p, a, 1] * joint_pos[j, 1]
                + o_rot[p, a, 2] * joint_pos[j, 2]
                + o_pos[p, a]
            )
            for b in range(3):
                o_rot[j, a, b] = (
                    r_pj[a, 0] * r_q[0, b] + r_pj[a, 1] * r_q[1, b] + r_pj[a, 2] * r_q[2, b]
                )


@njit(cache=True)
def _frame_points(
    frame_joint: np.ndarray,
    frame_pos: np.ndarray,
    o_rot: np.ndarray,
    o_pos: np.ndarray,
    points: np.ndarray,
) -> None:
    """The marker frames' world positions [m] into ``points`` (n_frames, 3), from the joint
    frames of :func:`_joint_frames`."""
    for f in range(frame_joint.shape[0]):
        fj = frame_joint[f]
        for a in range(3):
            points[f, a] = (
                o_rot[fj, a, 0] * frame_pos[f, 0]
                + o_rot[fj, a, 1] * frame_pos[f, 1]
                + o_rot[fj, a, 2] * frame_pos[f, 2]
                + o_pos[fj, a]
            )


@njit(cache=True)
def _frame_jacobians(
    parents: np.ndarray,
    idx_q: np.ndarray,
    frame_joint: np.ndarray,
    o_pos: np.ndarray,
    o_axis: np.ndarray,
    points: np.ndarray,
    n_cols: int,
    jac: np.ndarray,
) -> None:
    """The marker frames' point Jacobians (world-aligned, the first ``n_cols`` velocity
    columns) into ``jac`` (n_frames, 3, n_cols), from :func:`_joint_frames` and
    :func:`_frame_points`."""
    jac[:] = 0.0
    for f in range(frame_joint.shape[0]):
        k = frame_joint[f]
        while k > 0:  # the joints that move this frame: its parent joint and its ancestors
            col = idx_q[k]
            if col < n_cols:
                ax, ay, az = o_axis[k, 0], o_axis[k, 1], o_axis[k, 2]
                dx = points[f, 0] - o_pos[k, 0]
                dy = points[f, 1] - o_pos[k, 1]
                dz = points[f, 2] - o_pos[k, 2]
                jac[f, 0, col] = ay * dz - az * dy
                jac[f, 1, col] = az * dx - ax * dz
                jac[f, 2, col] = ax * dy - ay * dx
            k = parents[k]


@njit(cache=True)
def marker_points(
    q: np.ndarray,
    parents: np.ndarray,
    idx_q: np.ndarray,
    joint_rot: np.ndarray,
    joint_pos: np.ndarray,
    axes: np.ndarray,
    frame_joint: np.ndarray,
    frame_pos: np.ndarray,
    n_cols: int,
    points: np.ndarray,
    jac: np.ndarray,
) -> None:
    """World positions [m] of the marker frames at ``q`` into ``points`` (n_frames, 3), and
    their point Jacobians (world-aligned, the first ``n_cols`` velocity columns) into ``jac``
    (n_frames, 3, n_cols). Joint 0 is the world; a joint's parent precedes it. The 3x3
    products are written out: numba hands ``@`` to BLAS, whose call costs more than them."""
    nj = parents.shape[0]
    o_rot = np.zeros((nj, 3, 3))
    o_pos = np.zeros((nj, 3))
    o_axis = np.zeros((nj, 3))
    for i in range(3):
        o_rot[0, i, i] = 1.0
    _joint_frames(
        q, parents, idx_q, joint_rot, joint_pos, axes, o_rot, o_pos, o_axis,
        np.empty((3, 3)), np.empty((3, 3)),
    )  # fmt: skip
    _frame_points(frame_joint, frame_pos, o_rot, o_pos, points)
    _frame_jacobians(parents, idx_q, frame_joint, o_pos, o_axis, points, n_cols, jac)


@njit(cache=True)
def marker_residual(
    q: np.ndarray,
    chain: tuple,
    n_arm: int,
    hand_weight: float,
    elbow_weight: float,
    elbow_targets: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The markers' weighted residual (12,) and its Jacobian (12, n_arm), in the order of
    ``MarkerIK._residual``: per side the hand minus its rim point, then the elbow minus its
    target. ``chain``: (parents, idx_q, joint_rot, joint_pos, axes, frame_joint, frame_pos)
    with the frames (right hand, left hand, right rim, left rim, right elbow, left elbow)."""
    parents, idx_q, joint_rot, joint_pos, axes, frame_joint, frame_pos = chain
    nf = frame_joint.shape[0]
    pts = np.empty((nf, 3))
    jac = np.empty((nf, 3, n_arm))
    marker_points(
        q, parents, idx_q, joint_rot, joint_pos, axes, frame_joint, frame_pos, n_arm, pts, jac
    )
    wh, we = math.sqrt(hand_weight), math.sqrt(elbow_weight)
    r = np.empty(12)
    jm = np.empty((12, n_arm))
    for h in range(2):
        b = 6 * h
        for i in range(3):
            r[b + i] = wh * (pts[h, i] - pts[2 + h, i])
            r[b + 3 + i] = we * (pts[4 + h, i] - elbow_targets[h, i])
            for c in range(n_arm):
                # The rim points ride on the wheel, which is not an arm column: no term.
                jm[b + i, c] = wh * (jac[h, i, c] - jac[2 + h, i, c])
                jm[b + 3 + i, c] = we * jac[4 + h, i, c]
    return r, jm


@njit(cache=True)
def marker_solve(
    q0: np.ndarray,
    wheel_idx: int,
    wheel_rad: float,
    chain: tuple,
    n_arm: int,
    hand_weight: float,
    elbow_weight: float,
    elbow_targets: np.ndarray,
    iters: int,
) -> np.ndarray:
    """Levenberg-Marquardt from ``q0`` with the wheel at ``wheel_rad`` [rad]: the schedule of
    ``MarkerIK.solve`` (damping 1e-3, /3 on an accepted step down to 1e-12, x4 on a rejected
    one, stop on a step under 1e-12 or a damping over 1e12).

    Two shortcuts leave every iterate bit for bit as the plain loop's: ``J^T J`` and
    ``J^T r`` are formed once per accepted point (a rejected step leaves ``q``, ``r`` and
    ``J`` unchanged, so they would come out the same), and a trial that rounds to ``q`` in
    every component is rejected without its residual (its cost is ``cost`` exactly, and
    ``cost < cost`` is false), and a trial's Jacobian is formed only once it is accepted (a
    node ends with ~35 rejected steps while the damping climbs to 1e12, the cost at
    round-off). Every evaluation reuses one workspace."""
    q = q0.copy()
    q[wheel_idx] = wheel_rad
    parents, idx_q, joint_rot, joint_pos, axes, frame_joint, frame_pos = chain
    nj, nf = parents.shape[0], frame_joint.shape[0]
    # One workspace for every evaluation (numba's allocations cost a fifth of a residual).
    o_rot, o_pos, o_axis = np.zeros((nj, 3, 3)), np.zeros((nj, 3)), np.zeros((nj, 3))
    for i in range(3):
        o_rot[0, i, i] = 1.0
    r_pj, r_q = np.empty((3, 3)), np.empty((3, 3))
    pts, jac = np.empty((nf, 3)), np.empty((nf, 3, n_arm))
    wh, we = math.sqrt(hand_weight), math.sqrt(elbow_weight)
    r, r_t = np.empty(12), np.empty(12)
    j = np.empty((12, n_arm))
    _joint_frames(q, parents, idx_q, joint_rot, joint_pos, axes, o_rot, o_pos, o_axis, r_pj, r_q)
    _frame_points(frame_joint, frame_pos, o_rot, o_pos, pts)
    _marker_r(pts, wh, we, elbow_targets, r)
    _frame_jacobians(parents, idx_q, frame_joint, o_pos, o_axis, pts, n_arm, jac)
    _marker_j(jac, wh, we, n_arm, j)
    cost = _dot(r, r)
    lam = 1e-3
    nr = r.shape[0]
    jtj = np.empty((n_arm, n_arm))
    a = np.empty((n_arm, n_arm))
    g = np.empty(n_arm)
    step = np.empty(n_arm)
    trial = np.empty_like(q)
    fresh = True  # J^T J and g belong to a new point
    for _ in range(iters):
        if fresh:
            for c in range(n_arm):
                t = 0.0
                for k in range(nr):
                    t += j[k, c] * r[k]
                g[c] = -t
                for d in range(c, n_arm):
                    t = 0.0
                    for k in range(nr):
                        t += j[k, c] * j[k, d]
                    jtj[c, d] = t
            fresh = False
        for c in range(n_arm):
            for d in range(c, n_arm):
                a[c, d] = jtj[c, d]
            a[c, c] = jtj[c, c] + lam * (jtj[c, c] + 1e-9)
        # (J^T J + lam (diag J^T J + 1e-9 I)) step = -J^T r: positive definite for lam > 0.
        if cholesky_solve(a, g, step) != 0:
            lam *= 4.0
            if lam > 1e12:
                break
            continue
        moved = False
        for c in range(q.shape[0]):
            trial[c] = q[c]
        for c in range(n_arm):
            trial[c] = q[c] + step[c]
            if trial[c] != q[c]:
                moved = True
        accepted = False
        if moved:
            # The trial's residual alone; its Jacobian only if it is accepted.
            _joint_frames(
                trial, parents, idx_q, joint_rot, joint_pos, axes, o_rot, o_pos, o_axis,
                r_pj, r_q,
            )  # fmt: skip
            _frame_points(frame_joint, frame_pos, o_rot, o_pos, pts)
            _marker_r(pts, wh, we, elbow_targets, r_t)
            cost_t = _dot(r_t, r_t)
            if cost_t < cost:
                accepted = True
                _frame_jacobians(parents, idx_q, frame_joint, o_pos, o_axis, pts, n_arm, jac)
                _marker_j(jac, wh, we, n_arm, j)
                q, trial = trial, q
                r, r_t = r_t, r
                cost = cost_t
                fresh = True
                lam = max(lam / 3.0, 1e-12)
                if math.sqrt(_dot(step, step)) < 1e-12:
                    break
        if not accepted:
            lam *= 4.0
            if lam > 1e12:
                break
    return q


@njit(cache=True)
def _marker_r(
    pts: np.ndarray, wh: float, we: float, elbow_targets: np.ndarray, r: np.ndarray
) -> None:
    """The residual of :func:`marker_residual` from the marker points, into ``r`` (12,)."""
    for h in range(2):
        b = 6 * h
        for i in range(3):
            r[b + i] = wh * (pts[h, i] - pts[2 + h, i])
            r[b + 3 + i] = we * (pts[4 + h, i] - elbow_targets[h, i])


@njit(cache=True)
def _marker_j(jac: np.ndarray, wh: float, we: float, n_arm: int, jm: np.ndarray) -> None:
    """The Jacobian of :func:`marker_residual` from the frames' Jacobians, into ``jm``."""
    for h in range(2):
        b = 6 * h
        for i in range(3):
            for c in range(n_arm):
                jm[b + i, c] = wh * (jac[h, i, c] - jac[2 + h, i, c])
                jm[b + 3 + i, c] = we * jac[4 + h, i, c]


@njit(cache=True)
def _dot(a: np.ndarray, b: np.ndarray) -> float:
    t = 0.0
    for i in range(a.shape[0]):
        t += a[i] * b[i]
    return t


@njit(cache=True)
def hand_errors(q: np.ndarray, chain: tuple, n_arm: int) -> np.ndarray:
    """Distance of each hand from its rim grip point at ``q`` [m] (right, left)."""
    parents, idx_q, joint_rot, joint_pos, axes, frame_joint, frame_pos = chain
    nf = frame_joint.shape[0]
    pts = np.empty((nf, 3))
    jac = np.empty((nf, 3, n_arm))
    marker_points(
        q, parents, idx_q, joint_rot, joint_pos, axes, frame_joint, frame_pos, n_arm, pts, jac
    )
    out = np.empty(2)
    for h in range(2):
        d = pts[h] - pts[2 + h]
        out[h] = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    return out


@njit(cache=True)
def solve_table(
    q_nominal: np.ndarray,
    grid: np.ndarray,
    i0: int,
    wheel_idx: int,
    chain: tuple,
    n_arm: int,
    hand_weight: float,
    elbow_weight: float,
    elbow_targets: np.ndarray,
    iters: int,
) -> tuple[np.ndarray, np.ndarray]:
    """The posture table of ``PostureTable._solve``: march outwards from ``grid[i0]`` (zero
    steering) both ways, each solve warm-started from its neighbour's posture. Returns the
    joint table (n_grid, n_arm) [rad] and the worst hand-rim distance per angle [m]."""
    n = grid.shape[0]
    table = np.zeros((n, n_arm))
    errs = np.zeros(n)
    for direction in (1, -1):
        q = q_nominal.copy()
        i = i0
        while 0 <= i < n:
            q = marker_solve(
                q, wheel_idx, grid[i], chain, n_arm, hand_weight, elbow_weight,
                elbow_targets, iters,
            )  # fmt: skip
            table[i] = q[:n_arm]
            errs[i] = hand_errors(q, chain, n_arm).max()
            i += direction
    return table, errs


def warm_up() -> None:
    """Compile (or load from numba's cache) the solve on a two-joint stand-in chain, with the
    argument types of a driver model's (blocks/planner.py ``chain_arrays``), before forking."""
    nj = 3
    rot = np.zeros((nj, 3, 3))
    rot[:] = np.eye(3)
    axes = np.zeros((nj, 3))
    axes[:, 2] = 1.0
    chain = (
        np.array([0, 0, 1], dtype=np.int64),
        np.array([0, 0, 1], dtype=np.int64),
        rot,
        np.zeros((nj, 3)),
        axes,
        np.array([1, 1, 2, 2, 1, 1], dtype=np.int64),
        np.ones((6, 3)),
    )
    q = np.zeros(2)
    targets = np.zeros((2, 3))
    marker_solve(q, 1, 0.0, chain, 1, 1.0, 1.0, targets, 1)
    hand_errors(q, chain, 1)
    solve_table(q, np.zeros(1), 0, 1, chain, 1, 1.0, 1.0, targets, 1)
