"""Steering column self-aligning torque, paper eq. 7."""

from __future__ import annotations

from numba import njit


@njit(cache=True, inline="always")
def column_torque(stiffness: float, damping: float, angle: float, rate: float) -> float:
    """Column torque on the wheel, T_sw = -(K_sw delta + C_sw delta_dot) (eq. 7, restoring).

    Args:
        stiffness: K_sw [N m/rad].
        damping: C_sw [N m s/rad].
        angle: steering angle delta [rad].
        rate: its rate delta_dot [rad/s].

    Returns:
        The torque [N m].
    """
    return -(stiffness * angle + damping * rate)
