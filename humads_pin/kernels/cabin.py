"""The cabin's motion from the car's (blocks/cabin.py ``vehicle_cabin_motion``): the
acceleration of the cabin origin, in cabin axes, of a car without roll or pitch.

The CG's acceleration along and normal to its velocity, (V_dot, V (beta_dot + r)), turned into
body axes by the side-slip beta; the cabin origin p from the CG adds alpha x p + omega x
(omega x p) with omega = (0, 0, r) and alpha = (0, 0, r_dot). The generalized force of that
motion on the arms is kernels/rigid_body.py ``cabin_force``.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, inline="always")
def cabin_acceleration(
    beta: float,
    r: float,
    r_dot: float,
    v_dot: float,
    normal_accel: float,
    px: float,
    py: float,
) -> tuple[float, float]:
    """The cabin origin's acceleration in the plane, cabin axes (module docstring).

    Args:
        beta: side slip of the CG velocity from the body x axis [rad].
        r: yaw rate [rad/s].
        r_dot: yaw acceleration [rad/s^2].
        v_dot: the CG's acceleration along its velocity [m/s^2].
        normal_accel: the CG's acceleration normal to it (to the left), V (beta_dot + r)
            [m/s^2].
        px: the cabin origin's x from the CG, body axes [m].
        py: its y [m].

    Returns:
        (a_x, a_y) of the cabin origin [m/s^2] (a_z is 0).
    """
    cb, sb = math.cos(beta), math.sin(beta)
    ax = v_dot * cb - normal_accel * sb
    ay = v_dot * sb + normal_accel * cb
    # alpha x p = r_dot (-py, px, 0); omega x (omega x p) = -r^2 (px, py, 0) about z.
    return ax - r_dot * py - r * r * px, ay + r_dot * px - r * r * py
