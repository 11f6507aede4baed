"""Rigid-body dynamics of a tree of revolute joints on flat arrays: forward kinematics with the
world Jacobian, the joint-space inertia matrix (CRBA) and inverse dynamics (RNEA) with a moving
base, equal to Pinocchio's ``crba(..., Convention.WORLD)``, ``nonLinearEffects`` and ``rnea``
to rounding (tests/test_rigid_body.py).

Why: the closed loop calls Pinocchio from Python twice a step (``crba``, ``nonLinearEffects``)
and, with cabin loads, once more on the free-flyer twin (blocks/cabin.py); as kernels the whole
loop can be one numba function. The tree is read from the Pinocchio model once, above this
layer (:func:`humads_pin.blocks.rigid_tree.tree_vector`), into one float vector:

    tree = [HEAD | JOINT record of joint 0 | JOINT record of joint 1 | ...]

``HEAD``: ``njoints`` (joint 0 is the universe), ``nv``, ``gravity`` (3, world, [m/s^2]).
``JOINT`` (one per joint, joint 0's unused): ``parent`` (index, parent < joint), ``idx_v``
(velocity index = configuration index, revolute joints only), ``kind`` (0, 1, 2: about the
joint's own x, y, z; 3: about ``axis``), ``rot`` (3x3 row-major) and ``pos`` (3) [m]: the
joint's placement in its parent joint's frame, ``axis`` (3, unit, own frame), and the body's
``mass`` [kg], ``com`` (3) [m] and ``inertia`` (3x3 row-major, about the CoM) [kg m^2] in the
joint frame (Pinocchio's ``model.inertias[j]``).

Everything is computed in world axes at the world origin (spatial vectors linear part first:
motion (v, w), force (f, n)), so no vector is carried from frame to frame: a joint's motion
subspace is its Jacobian column, a body's spatial inertia about the origin is 10 numbers
(``yo``: mass, first moment h = m c, rotational inertia about the origin xx, yy, zz, xy, xz,
yz). The kernels allocate nothing (callers pass every output and scratch array) so that a
caller compiled with ``_nrt=False`` can inline them; 3x3 products are written out (numba hands
``@`` to BLAS, whose call costs more than them).

Call order in a step: :func:`kinematics` (q) -> :func:`world_inertias` -> :func:`crba`,
:func:`nonlinear_effects`, :func:`rnea`, :func:`cabin_force` (any of them, on the same
``jac`` and ``yo``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from humads_pin.kernels.layout import Layout

#: The tree vector's header.
HEAD = Layout((("njoints", 1), ("nv", 1), ("gravity", 3)))
#: One joint's record, after the header (joint j at ``HEAD.size + j * JOINT.size``).
JOINT = Layout(
    (
        ("parent", 1),
        ("idx_v", 1),
        ("kind", 1),
        ("rot", 9),
        ("pos", 3),
        ("axis", 3),
        ("mass", 1),
        ("com", 3),
        ("inertia", 9),
    )
)
#: Columns of a body's spatial inertia about the world origin (``yo`` rows).
YO_COLS = 10
#: Columns of the RNEA scratch (per joint: velocity 6, acceleration 6, force 6).
WORK_COLS = 18

#: Joint kinds: rotation about the joint frame's x, y, z axis, or about a unit ``axis``.
KIND_X, KIND_Y, KIND_Z, KIND_AXIS = 0, 1, 2, 3

_H = HEAD.offsets
_J = JOINT.offsets
_HS = HEAD.size
_JS = JOINT.size


def tree_size(njoints: int) -> int:
    """Length of the tree vector of ``njoints`` joints (universe included)."""
    return HEAD.size + njoints * JOINT.size


@njit(cache=True, inline="always")
def _rec(j: int) -> int:
    return _HS + j * _JS


@njit(cache=True, inline="always")
def kinematics(tree: np.ndarray, q: np.ndarray, omi: np.ndarray, jac: np.ndarray) -> None:
    """World placements of the joints and the world Jacobian at ``q``.

    Args:
        tree: the tree vector (module docstring).
        q: joint angles (nv,) [rad].
        omi: out (njoints, 12): joint j's world placement as Pinocchio's ``data.oMi[j]`` memory,
            rotation column-major (9), then translation (3) [m]; row 0 the identity.
        jac: out (6, nv): column k the motion subspace of the joint of velocity k in world
            axes at the world origin, linear part first (``data.J`` after ``crba`` WORLD)
            [m/rad; 1].
    """
    nj = int(tree[_H.njoints])
    for i in range(12):
        omi[0, i] = 0.0
    omi[0, 0] = 1.0
    omi[0, 4] = 1.0
    omi[0, 8] = 1.0
    for j in range(1, nj):
        b = _rec(j)
        p = int(tree[b + _J.parent])
        k = int(tree[b + _J.idx_v])
        kind = int(tree[b + _J.kind])
        s, c = math.sin(q[k]), math.cos(q[k])
        ax = tree[b + _J.axis]
        ay = tree[b + _J.axis + 1]
        az = tree[b + _J.axis + 2]
        # Joint rotation rq (row-major r00..r22).
        if kind == KIND_X:
            r00, r01, r02 = 1.0, 0.0, 0.0
            r10, r11, r12 = 0.0, c, -s
            r20, r21, r22 = 0.0, s, c
        elif kind == KIND_Y:
            r00, r01, r02 = c, 0.0, s
            r10, r11, r12 = 0.0, 1.0, 0.0
            r20, r21, r22 = -s, 0.0, c
        elif kind == KIND_Z:
            r00, r01, r02 = c, -s, 0.0
            r10, r11, r12 = s, c, 0.0
            r20, r21, r22 = 0.0, 0.0, 1.0
        else:
            t = 1.0 - c
            sx, sy, sz = s * ax, s * ay, s * az
            txy, txz, tyz = t * ax * ay, t * ax * az, t * ay * az
            r00, r01, r02 = t * ax * ax + c, txy - sz, txz + sy
            r10, r11, r12 = txy + sz, t * ay * ay + c, tyz - sx
            r20, r21, r22 = txz - sy, tyz + sx, t * az * az + c
        # Local rotation rl = placement rotation * rq (as Pinocchio's liMi), then the world
        # rotation omi[p] * rl (omi column-major: R[a, e] = omi[p, 3 e + a]).
        o = b + _J.rot
        l00 = tree[o] * r00 + tree[o + 1] * r10 + tree[o + 2] * r20
        l01 = tree[o] * r01 + tree[o + 1] * r11 + tree[o + 2] * r21
        l02 = tree[o] * r02 + tree[o + 1] * r12 + tree[o + 2] * r22
        l10 = tree[o + 3] * r00 + tree[o + 4] * r10 + tree[o + 5] * r20
        l11 = tree[o + 3] * r01 + tree[o + 4] * r11 + tree[o + 5] * r21
        l12 = tree[o + 3] * r02 + tree[o + 4] * r12 + tree[o + 5] * r22
        l20 = tree[o + 6] * r00 + tree[o + 7] * r10 + tree[o + 8] * r20
        l21 = tree[o + 6] * r01 + tree[o + 7] * r11 + tree[o + 8] * r21
        l22 = tree[o + 6] * r02 + tree[o + 7] * r12 + tree[o + 8] * r22
        px = tree[b + _J.pos]
        py = tree[b + _J.pos + 1]
        pz = tree[b + _J.pos + 2]
        for a in range(3):
            pa0, pa1, pa2 = omi[p, a], omi[p, 3 + a], omi[p, 6 + a]
            omi[j, a] = pa0 * l00 + pa1 * l10 + pa2 * l20
            omi[j, 3 + a] = pa0 * l01 + pa1 * l11 + pa2 * l21
            omi[j, 6 + a] = pa0 * l02 + pa1 * l12 + pa2 * l22
            omi[j, 9 + a] = pa0 * px + pa1 * py + pa2 * pz + omi[p, 9 + a]
        # Column k: angular w = R axis, linear p x w (the joint's axis line seen at the origin).
        if kind == KIND_X:
            wx, wy, wz = omi[j, 0], omi[j, 1], omi[j, 2]
        elif kind == KIND_Y:
            wx, wy, wz = omi[j, 3], omi[j, 4], omi[j, 5]
        elif kind == KIND_Z:
            wx, wy, wz = omi[j, 6], omi[j, 7], omi[j, 8]
        else:
            wx = omi[j, 0] * ax + omi[j, 3] * ay + omi[j, 6] * az
            wy = omi[j, 1] * ax + omi[j, 4] * ay + omi[j, 7] * az
            wz = omi[j, 2] * ax + omi[j, 5] * ay + omi[j, 8] * az
        ox, oy, oz = omi[j, 9], omi[j, 10], omi[j, 11]
        jac[0, k] = oy * wz - oz * wy
        jac[1, k] = oz * wx - ox * wz
        jac[2, k] = ox * wy - oy * wx
        jac[3, k] = wx
        jac[4, k] = wy
        jac[5, k] = wz


@njit(cache=True, inline="always")
def world_inertias(tree: np.ndarray, omi: np.ndarray, yo: np.ndarray) -> None:
    """Each body's spatial inertia about the world origin in world axes, from :func:`kinematics`.

    Args:
        tree: the tree vector.
        omi: the joints' world placements (njoints, 12) (:func:`kinematics`).
        yo: out (njoints, 10): mass [kg], first moment m c (3) [kg m], rotational inertia about
            the world origin xx, yy, zz, xy, xz, yz [kg m^2]; row 0 zero.
    """
    nj = int(tree[_H.njoints])
    for c in range(YO_COLS):
        yo[0, c] = 0.0
    for j in range(1, nj):
        b = _rec(j)
        m = tree[b + _J.mass]
        cx, cy, cz = tree[b + _J.com], tree[b + _J.com + 1], tree[b + _J.com + 2]
        # World CoM.
        gx = omi[j, 0] * cx + omi[j, 3] * cy + omi[j, 6] * cz + omi[j, 9]
        gy = omi[j, 1] * cx + omi[j, 4] * cy + omi[j, 7] * cz + omi[j, 10]
        gz = omi[j, 2] * cx + omi[j, 5] * cy + omi[j, 8] * cz + omi[j, 11]
        # T = I_com R^T (row-major I), then R T = R I_com R^T: only its 6 distinct terms.
        o = b + _J.inertia
        t00 = tree[o] * omi[j, 0] + tree[o + 1] * omi[j, 3] + tree[o + 2] * omi[j, 6]
        t10 = tree[o + 3] * omi[j, 0] + tree[o + 4] * omi[j, 3] + tree[o + 5] * omi[j, 6]
        t20 = tree[o + 6] * omi[j, 0] + tree[o + 7] * omi[j, 3] + tree[o + 8] * omi[j, 6]
        t01 = tree[o] * omi[j, 1] + tree[o + 1] * omi[j, 4] + tree[o + 2] * omi[j, 7]
        t11 = tree[o + 3] * omi[j, 1] + tree[o + 4] * omi[j, 4] + tree[o + 5] * omi[j, 7]
        t21 = tree[o + 6] * omi[j, 1] + tree[o + 7] * omi[j, 4] + tree[o + 8] * omi[j, 7]
        t02 = tree[o] * omi[j, 2] + tree[o + 1] * omi[j, 5] + tree[o + 2] * omi[j, 8]
        t12 = tree[o + 3] * omi[j, 2] + tree[o + 4] * omi[j, 5] + tree[o + 5] * omi[j, 8]
        t22 = tree[o + 6] * omi[j, 2] + tree[o + 7] * omi[j, 5] + tree[o + 8] * omi[j, 8]
        ixx = omi[j, 0] * t00 + omi[j, 3] * t10 + omi[j, 6] * t20
        iyy = omi[j, 1] * t01 + omi[j, 4] * t11 + omi[j, 7] * t21
        izz = omi[j, 2] * t02 + omi[j, 5] * t12 + omi[j, 8] * t22
        ixy = omi[j, 0] * t01 + omi[j, 3] * t11 + omi[j, 6] * t21
        ixz = omi[j, 0] * t02 + omi[j, 3] * t12 + omi[j, 6] * t22
        iyz = omi[j, 1] * t02 + omi[j, 4] * t12 + omi[j, 7] * t22
        # Parallel axes to the origin: + m (|c|^2 1 - c c^T).
        hx, hy, hz = m * gx, m * gy, m * gz
        yo[j, 0] = m
        yo[j, 1] = hx
        yo[j, 2] = hy
        yo[j, 3] = hz
        yo[j, 4] = ixx + hy * gy + hz * gz
        yo[j, 5] = iyy + hx * gx + hz * gz
        yo[j, 6] = izz + hx * gx + hy * gy
        yo[j, 7] = ixy - hx * gy
        yo[j, 8] = ixz - hx * gz
        yo[j, 9] = iyz - hy * gz


@njit(cache=True, inline="always")
def _inertia_times(
    y: np.ndarray, i: int, m0: float, m1: float, m2: float, m3: float, m4: float, m5: float
) -> tuple[float, float, float, float, float, float]:
    """Spatial inertia row ``y[i]`` (about the origin) times the motion (m0..m2 linear, m3..m5
    angular): the force (f, n) with f = m v + w x h, n = h x v + I_O w."""
    m, hx, hy, hz = y[i, 0], y[i, 1], y[i, 2], y[i, 3]
    f0 = m * m0 + (m4 * hz - m5 * hy)
    f1 = m * m1 + (m5 * hx - m3 * hz)
    f2 = m * m2 + (m3 * hy - m4 * hx)
    n0 = (hy * m2 - hz * m1) + y[i, 4] * m3 + y[i, 7] * m4 + y[i, 8] * m5
    n1 = (hz * m0 - hx * m2) + y[i, 7] * m3 + y[i, 5] * m4 + y[i, 9] * m5
    n2 = (hx * m1 - hy * m0) + y[i, 8] * m3 + y[i, 9] * m4 + y[i, 6] * m5
    return f0, f1, f2, n0, n1, n2


@njit(cache=True, inline="always")
def crba(
    tree: np.ndarray, jac: np.ndarray, yo: np.ndarray, ycrb: np.ndarray, m_mat: np.ndarray
) -> None:
    """Joint-space inertia matrix by composite rigid bodies in world axes.

    Args:
        tree: the tree vector.
        jac: the world Jacobian (6, nv) (:func:`kinematics`).
        yo: the bodies' inertias about the origin (njoints, 10) (:func:`world_inertias`).
        ycrb: scratch (njoints, 10): on return the composite inertia of each joint's subtree.
        m_mat: out (nv, nv): M [kg m^2], both triangles (zero between joints of different
            branches).
    """
    nj = int(tree[_H.njoints])
    nv = int(tree[_H.nv])
    for r in range(nv):
        for c in range(nv):
            m_mat[r, c] = 0.0
    for j in range(nj):
        for c in range(YO_COLS):
            ycrb[j, c] = yo[j, c]
    for j in range(nj - 1, 0, -1):  # children (higher index) are folded in before their parent
        b = _rec(j)
        k = int(tree[b + _J.idx_v])
        f0, f1, f2, n0, n1, n2 = _inertia_times(
            ycrb, j, jac[0, k], jac[1, k], jac[2, k], jac[3, k], jac[4, k], jac[5, k]
        )
        a = j
        while a > 0:
            ka = int(tree[_rec(a) + _J.idx_v])
            e = (
                jac[0, ka] * f0
                + jac[1, ka] * f1
                + jac[2, ka] * f2
                + jac[3, ka] * n0
                + jac[4, ka] * n1
                + jac[5, ka] * n2
            )
            m_mat[ka, k] = e
            m_mat[k, ka] = e
            a = int(tree[_rec(a) + _J.parent])
        p = int(tree[b + _J.parent])
        if p > 0:
            for c in range(YO_COLS):
                ycrb[p, c] += ycrb[j, c]


@njit(cache=True, inline="always")
def _rnea(
    tree: np.ndarray,
    jac: np.ndarray,
    yo: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    with_a: bool,
    base_v: np.ndarray,
    base_a: np.ndarray,
    with_base: bool,
    tau: np.ndarray,
    work: np.ndarray,
) -> None:
    nj = int(tree[_H.njoints])
    gx, gy, gz = tree[_H.gravity], tree[_H.gravity + 1], tree[_H.gravity + 2]
    # Root: velocity base_v, acceleration base_a - (g, 0) (gravity as an upward acceleration
    # of the base, as Pinocchio's a_gf[0] = -gravity).
    for c in range(WORK_COLS):
        work[0, c] = 0.0
    if with_base:
        for c in range(6):
            work[0, c] = base_v[c]
            work[0, 6 + c] = base_a[c]
    work[0, 6] -= gx
    work[0, 7] -= gy
    work[0, 8] -= gz
    for j in range(1, nj):
        b = _rec(j)
        p = int(tree[b + _J.parent])
        k = int(tree[b + _J.idx_v])
        qd = v[k]
        s0, s1, s2, s3, s4, s5 = jac[0, k], jac[1, k], jac[2, k], jac[3, k], jac[4, k], jac[5, k]
        # V = V_p + S qd.
        v0 = work[p, 0] + s0 * qd
        v1 = work[p, 1] + s1 * qd
        v2 = work[p, 2] + s2 * qd
        w0 = work[p, 3] + s3 * qd
        w1 = work[p, 4] + s4 * qd
        w2 = work[p, 5] + s5 * qd
        # A = A_p + S qdd + V x (S qd); motion cross (v, w) x (l, r) = (w x l + v x r, w x r).
        u0, u1, u2, u3, u4, u5 = s0 * qd, s1 * qd, s2 * qd, s3 * qd, s4 * qd, s5 * qd
        c0 = (w1 * u2 - w2 * u1) + (v1 * u5 - v2 * u4)
        c1 = (w2 * u0 - w0 * u2) + (v2 * u3 - v0 * u5)
        c2 = (w0 * u1 - w1 * u0) + (v0 * u4 - v1 * u3)
        c3 = w1 * u5 - w2 * u4
        c4 = w2 * u3 - w0 * u5
        c5 = w0 * u4 - w1 * u3
        if with_a:
            qdd = a[k]
            c0 += s0 * qdd
            c1 += s1 * qdd
            c2 += s2 * qdd
            c3 += s3 * qdd
            c4 += s4 * qdd
            c5 += s5 * qdd
        a0 = work[p, 6] + c0
        a1 = work[p, 7] + c1
        a2 = work[p, 8] + c2
        a3 = work[p, 9] + c3
        a4 = work[p, 10] + c4
        a5 = work[p, 11] + c5
        work[j, 0], work[j, 1], work[j, 2] = v0, v1, v2
        work[j, 3], work[j, 4], work[j, 5] = w0, w1, w2
        work[j, 6], work[j, 7], work[j, 8] = a0, a1, a2
        work[j, 9], work[j, 10], work[j, 11] = a3, a4, a5
        # F = Y A + V x* (Y V); force cross (v, w) x* (f, n) = (w x f, w x n + v x f).
        h0, h1, h2, h3, h4, h5 = _inertia_times(yo, j, v0, v1, v2, w0, w1, w2)
        f0, f1, f2, f3, f4, f5 = _inertia_times(yo, j, a0, a1, a2, a3, a4, a5)
        work[j, 12] = f0 + (w1 * h2 - w2 * h1)
        work[j, 13] = f1 + (w2 * h0 - w0 * h2)
        work[j, 14] = f2 + (w0 * h1 - w1 * h0)
        work[j, 15] = f3 + (w1 * h5 - w2 * h4) + (v1 * h2 - v2 * h1)
        work[j, 16] = f4 + (w2 * h3 - w0 * h5) + (v2 * h0 - v0 * h2)
        work[j, 17] = f5 + (w0 * h4 - w1 * h3) + (v0 * h1 - v1 * h0)
    for j in range(nj - 1, 0, -1):
        b = _rec(j)
        k = int(tree[b + _J.idx_v])
        tau[k] = (
            jac[0, k] * work[j, 12]
            + jac[1, k] * work[j, 13]
            + jac[2, k] * work[j, 14]
            + jac[3, k] * work[j, 15]
            + jac[4, k] * work[j, 16]
            + jac[5, k] * work[j, 17]
        )
        p = int(tree[b + _J.parent])
        if p > 0:
            for c in range(12, 18):
                work[p, c] += work[j, c]


@njit(cache=True, inline="always")
def rnea(
    tree: np.ndarray,
    jac: np.ndarray,
    yo: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    base_v: np.ndarray,
    base_a: np.ndarray,
    tau: np.ndarray,
    work: np.ndarray,
) -> None:
    """Inverse dynamics: the joint torques of the motion (q, v, a) on a moving base.

    Args:
        tree: the tree vector (its gravity acts).
        jac: the world Jacobian at q (6, nv) (:func:`kinematics`).
        yo: the bodies' inertias about the origin at q (njoints, 10) (:func:`world_inertias`).
        v: joint velocities (nv,) [rad/s].
        a: joint accelerations (nv,) [rad/s^2].
        base_v: the base's spatial velocity (6,) at the world origin in world axes, linear
            first [m/s, rad/s] (the free-flyer twin's base velocity with the base at the origin).
        base_a: its spatial acceleration (6,) [m/s^2, rad/s^2].
        tau: out (nv,) [N m]: M a + C(v) v + g(q) in the moving base (Pinocchio's ``rnea``).
        work: scratch (njoints, 18): per joint its velocity, acceleration, subtree force.
    """
    _rnea(tree, jac, yo, v, a, True, base_v, base_a, True, tau, work)


@njit(cache=True, inline="always")
def nonlinear_effects(
    tree: np.ndarray,
    jac: np.ndarray,
    yo: np.ndarray,
    v: np.ndarray,
    tau: np.ndarray,
    work: np.ndarray,
) -> None:
    """Coriolis, centrifugal and gravity torques C(q, v) v + g(q) [N m] into ``tau`` (nv,):
    :func:`rnea` with a = 0 on a base at rest (Pinocchio's ``nonLinearEffects``). Arguments as
    :func:`rnea`."""
    _rnea(tree, jac, yo, v, v, False, v, v, False, tau, work)


@njit(cache=True, inline="always")
def cabin_force(
    tree: np.ndarray,
    jac: np.ndarray,
    yo: np.ndarray,
    v: np.ndarray,
    nle: np.ndarray,
    base_v: np.ndarray,
    base_a: np.ndarray,
    tau: np.ndarray,
    work: np.ndarray,
) -> None:
    """The generalized force of the cabin's motion, ``CabinLoads.generalized_force``:
    ``nle - rnea(q, v, 0; base_v, base_a)``.

    Args:
        tree, jac, yo, v, work: as :func:`rnea`.
        nle: :func:`nonlinear_effects` at the same (q, v) (nv,) [N m].
        base_v: (0, 0, 0, omega) of the cabin [m/s, rad/s] (cabin axes = world axes).
        base_a: (a_O, alpha) of the cabin [m/s^2, rad/s^2].
        tau: out (nv,) [N m]; may not be ``nle``.
    """
    _rnea(tree, jac, yo, v, v, False, base_v, base_a, True, tau, work)
    nv = int(tree[_H.nv])
    for k in range(nv):
        tau[k] = nle[k] - tau[k]


@njit(cache=True, inline="always")
def dynamics(
    tree: np.ndarray,
    q: np.ndarray,
    v: np.ndarray,
    omi: np.ndarray,
    jac: np.ndarray,
    yo: np.ndarray,
    ycrb: np.ndarray,
    m_mat: np.ndarray,
    nle: np.ndarray,
    work: np.ndarray,
) -> None:
    """What a step takes from Pinocchio today (``crba`` WORLD then ``nonLinearEffects``):
    :func:`kinematics`, :func:`world_inertias`, :func:`crba` and :func:`nonlinear_effects` at
    (q [rad], v [rad/s]) into ``omi``, ``jac``, ``yo``, ``m_mat`` and ``nle``; ``ycrb`` and
    ``work`` scratch. Shapes as those functions."""
    kinematics(tree, q, omi, jac)
    world_inertias(tree, omi, yo)
    crba(tree, jac, yo, ycrb, m_mat)
    nonlinear_effects(tree, jac, yo, v, nle, work)
