"""The ADS's steering laws (eq. 9, the yielding assist) and the actuator's limit, written once.

The closed loop compiled end to end (sim/compiled_loop.py) inlines these kernels; the ADS
blocks (blocks/ads/) call their Python source (``.py_func``) every physics step, where numba's
dispatch from Python (~0.3 us a call) would cost more than the arithmetic. Same numbers.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from humads_pin.kernels.layout import Layout

#: The yielding assist's state (blocks/ads/yielding.py): its authority (0..1), the time of its
#: last call [s], whether it has one (1.0), and whether it has yielded to the driver (1.0).
YIELD_STATE = Layout((("authority", 1), ("t_prev", 1), ("has_prev", 1), ("yielded", 1)))
_Y = YIELD_STATE.offsets


def new_yield_state() -> np.ndarray:
    """The yielding assist's state at the start of a run: full authority, no call yet."""
    s = np.zeros(YIELD_STATE.size)
    s[YIELD_STATE.authority] = 1.0
    return s


@njit(cache=True, inline="always")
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


@njit(cache=True, inline="always")
def saturate(torque_nm: float, limit_nm: float) -> tuple[float, bool]:
    """The actuator's limit: (torque clipped to +/- ``limit_nm`` [N m], whether it reached it)."""
    if torque_nm >= limit_nm:
        return limit_nm, True
    if torque_nm <= -limit_nm:
        return -limit_nm, True
    return torque_nm, False


@njit(cache=True, inline="always")
def target_authority(
    opposing_torque_nm: float,
    onset_torque_nm: float,
    full_yield_torque_nm: float,
    min_authority: float,
) -> float:
    """The authority a* the yielding assist moves towards for an opposing driver torque [N m]
    (piecewise linear from 1 at the onset to ``min_authority`` at full yield)."""
    t0, t1, amin = onset_torque_nm, full_yield_torque_nm, min_authority
    if opposing_torque_nm <= t0:
        return 1.0
    if opposing_torque_nm >= t1:
        return amin
    return 1.0 - (1.0 - amin) * (opposing_torque_nm - t0) / (t1 - t0)


@njit(cache=True, inline="always")
def yielding_authority(
    state: np.ndarray,
    onset_torque_nm: float,
    full_yield_torque_nm: float,
    min_authority: float,
    yield_time_s: float,
    recover_time_s: float,
    t9_nm: float,
    sensor_nm: float,
    time_s: float,
) -> float:
    """The yielding assist's authority at ``time_s`` [s] (blocks/ads/yielding.py has the law),
    advancing its ``state`` (:data:`YIELD_STATE`) in place.

    Args:
        state: the assist's state, updated.
        onset_torque_nm: opposing torque below which it keeps full authority [N m].
        full_yield_torque_nm: opposing torque of full yield (and the take-over latch) [N m].
        min_authority: authority left after a take-over (0..1).
        yield_time_s: time constant of losing authority [s].
        recover_time_s: time constant of regaining it [s].
        t9_nm: eq. 9's torque at full authority [N m].
        sensor_nm: the column sensor (the hands' torque on the wheel) [N m].
        time_s: simulation time of the call [s].
    """
    opposing = -sensor_nm if t9_nm > 0.0 else sensor_nm if t9_nm < 0.0 else 0.0
    agree = abs(t9_nm) <= onset_torque_nm
    if opposing >= full_yield_torque_nm:
        state[_Y.yielded] = 1.0  # the driver means it: hand over
    elif agree:
        state[_Y.yielded] = 0.0
    a = state[_Y.authority]
    if state[_Y.yielded] > 0.5:
        target = min_authority
    else:
        target = target_authority(
            max(0.0, opposing), onset_torque_nm, full_yield_torque_nm, min_authority
        )
    if target > a and not agree:
        target = a  # no recovery while driver and assist still disagree
    dt = 0.0 if state[_Y.has_prev] < 0.5 else time_s - state[_Y.t_prev]
    state[_Y.t_prev], state[_Y.has_prev] = time_s, 1.0
    tau = yield_time_s if target < a else recover_time_s
    # Exact first-order step for a target held over dt (stable for any dt).
    if dt > 0.0:
        a = target + (a - target) * math.exp(-dt / tau)
        state[_Y.authority] = a
    return a
