"""The paper's ADS steering law (eq. 9) and the actuator's limit, written once.

These run in Python every physics step (the ADS block, blocks/ads/), not inside the compiled
core, so they are plain functions: numba's dispatch from Python (~0.3 us a call) would cost
more than the arithmetic.
"""

from __future__ import annotations


def eq9_torque(gain_nm_per_rad: float, wheel_angle_rad: float, reference_rad: float) -> float:
    """Eq. 9 without the limit: T_ADS = -K_GADS (delta_sw - delta_sw^r_ADS).

    Args:
        gain_nm_per_rad: K_GADS [N m/rad].
        wheel_angle_rad: delta_sw [rad].
        reference_rad: the ADS's steering reference delta_sw^r_ADS [rad].

    Returns:
        The torque [N m].
    """
    return -gain_nm_per_rad * (wheel_angle_rad - reference_rad)


def saturate(torque_nm: float, limit_nm: float) -> tuple[float, bool]:
    """The actuator's limit: (torque clipped to +/- ``limit_nm`` [N m], whether it reached it)."""
    if torque_nm >= limit_nm:
        return limit_nm, True
    if torque_nm <= -limit_nm:
        return -limit_nm, True
    return torque_nm, False
