"""Hand-rim grips: frame kinematics, the spring-damper force law and what the wheel feels.

Rows of the stacked 6-vectors and 6 x nv Jacobians: 0-2 right hand, 3-5 left hand (world
frame). ``jh`` are the hand points' world-aligned point Jacobians, ``jr`` the rim grip points',
``jrel = jh - jr``; ``dp`` is hand minus rim position.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def grip_kinematics(
    omi: np.ndarray,
    jac: np.ndarray,
    frame_joint: np.ndarray,
    frame_offset: np.ndarray,
    frame_support: np.ndarray,
    dp: np.ndarray,
    jh: np.ndarray,
    jr: np.ndarray,
) -> None:
    """Grip-point separations and world-aligned point Jacobians from the joint placements.

    Frames f = 0..3 are the right hand, left hand, right rim point, left rim point. Each
    frame's world position is its parent joint's placement times its offset; the Jacobian
    column j of a point p is lin_j + ang_j x p, with (lin_j, ang_j) the world Jacobian's
    spatial motion at the world origin (Pinocchio's ``data.J`` after ``crba`` in the WORLD
    convention), zero outside the frame's support.

    Args:
        omi: joint placements (njoints, 12): rotation column-major (9), translation (3) [m].
        jac: world joint Jacobians (6, nv): linear rows then angular [m/rad, 1].
        frame_joint: parent joint id of each frame (4,), stored as floats.
        frame_offset: each frame's position in its parent joint frame (4, 3) [m].
        frame_support: 1.0 where joint velocity j moves frame f, else 0.0 (4, nv).
        dp: out, hand minus rim position (6,) [m].
        jh: out, hand point Jacobians (6, nv) [m/rad].
        jr: out, rim point Jacobians (6, nv) [m/rad].
    """
    nv = jac.shape[1]
    for f in range(4):
        jid = int(frame_joint[f])
        px, py, pz = frame_offset[f, 0], frame_offset[f, 1], frame_offset[f, 2]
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
            if frame_support[f, j] > 0.5:
                lx, ly, lz = jac[0, j], jac[1, j], jac[2, j]
                ax, ay, az = jac[3, j], jac[4, j], jac[5, j]
                out[row, j] = lx + (ay * z - az * y)
                out[row + 1, j] = ly + (az * x - ax * z)
                out[row + 2, j] = lz + (ax * y - ay * x)
            else:
                out[row, j] = 0.0
                out[row + 1, j] = 0.0
                out[row + 2, j] = 0.0


@njit(cache=True, inline="always")
def grip_force(
    dp: np.ndarray,
    jh: np.ndarray,
    jr: np.ndarray,
    v: np.ndarray,
    stiffness: float,
    damping: float,
    jrel: np.ndarray,
    force: np.ndarray,
) -> None:
    """The grip spring-dampers' force of the rim on the hands, force = -k dp - c J_rel v.

    Args:
        dp: hand minus rim position (6,) [m].
        jh: hand point Jacobians (6, nv) [m/rad].
        jr: rim point Jacobians (6, nv) [m/rad].
        v: joint velocities (nv,) [rad/s].
        stiffness: grip stiffness k [N/m].
        damping: grip damping c [N s/m].
        jrel: out, J_rel = jh - jr (6, nv) [m/rad].
        force: out, the force of the rim on each hand (6,) [N].
    """
    nv = v.shape[0]
    for i in range(6):
        for j in range(nv):
            jrel[i, j] = jh[i, j] - jr[i, j]
    for i in range(6):
        t = 0.0
        for j in range(nv):
            t += jrel[i, j] * v[j]
        force[i] = dp[i] * -stiffness - t * damping


@njit(cache=True, inline="always")
def generalized_grip_force(force: np.ndarray, jrel: np.ndarray, out: np.ndarray) -> None:
    """The grips' generalised force on the joints, J_rel^T force.

    Args:
        force: force of the rim on the hands (6,) [N].
        jrel: hand-minus-rim point Jacobians (6, nv) [m/rad].
        out: out, the generalised force (nv,) [N m].
    """
    for i in range(out.shape[0]):
        t = 0.0
        for r in range(6):
            t += force[r] * jrel[r, i]
        out[i] = t


@njit(cache=True, inline="always")
def hand_torque_on_wheel(jr: np.ndarray, force: np.ndarray, wheel: int) -> float:
    """Torque of the hands on the wheel, T_hm: each rim point receives minus the hand's force.

    Args:
        jr: rim point Jacobians (6, nv) [m/rad]; column ``wheel`` is d p_rim / d delta.
        force: force of the rim on the hands (6,) [N].
        wheel: index of the wheel joint.

    Returns:
        T_hm [N m].
    """
    t = 0.0
    for i in range(6):
        t += jr[i, wheel] * force[i]
    return -t


@njit(cache=True, inline="always")
def step_grip_force(
    jrel: np.ndarray,
    dv: np.ndarray,
    v: np.ndarray,
    force: np.ndarray,
    damping_step: float,
    stiffness_step: float,
    out: np.ndarray,
) -> None:
    """The grip force a semi-implicit step applied: the start-of-step force plus the implicit
    increments, force - c J_rel dv (damping at v+) - dt k J_rel v+ (the spring's increment).

    Args:
        jrel: hand-minus-rim point Jacobians (6, nv) [m/rad].
        dv: the step's velocity increment (nv,) [rad/s].
        v: the velocities after the step, v+ (nv,) [rad/s].
        force: the start-of-step force of the rim on the hands (6,) [N].
        damping_step: c when the damping is implicit, else 0 [N s/m].
        stiffness_step: dt k when the spring is implicit, else 0 [N s/m].
        out: out, the step's force (6,) [N].
    """
    nv = v.shape[0]
    cstep = -damping_step
    for r in range(6):
        t = 0.0
        for j in range(nv):
            t += jrel[r, j] * dv[j]
        fr = t * cstep + force[r]
        if stiffness_step != 0.0:
            t = 0.0
            for j in range(nv):
                t += jrel[r, j] * v[j]
            fr -= stiffness_step * t
        out[r] = fr


@njit(cache=True, inline="always")
def sensor_torque(
    hand_torque_step: float,
    wheel_inertia: float,
    wheel_dv: float,
    dt: float,
    cabin_wheel_torque: float,
) -> float:
    """Column sensor between actuator and wheel (paper Fig. 3), T_hm - J_w dd(delta) + f_cab[w].

    What the wheel passes on: the hands' torque minus J_w times its absolute angular
    acceleration about the column. In a moving cabin that acceleration is dd(delta) plus the
    cabin's, whose inertial torque on the wheel is f_cab[w] = -J_w (cabin part). For the rigid
    column it equals -(T_ADS + T_column) to rounding (M's wheel row holds only J_w).

    Args:
        hand_torque_step: T_hm over the step [N m] (0 with the hands off).
        wheel_inertia: J_w [kg m^2].
        wheel_dv: the wheel's velocity increment over the step [rad/s].
        dt: the step [s].
        cabin_wheel_torque: the cabin's inertial torque on the wheel f_cab[w] [N m] (0 when
            the cabin loads are off).

    Returns:
        The sensor torque [N m].
    """
    return hand_torque_step - wheel_inertia * wheel_dv / dt + cabin_wheel_torque
