"""Task reasoning (paper eqs. 1 and 2) and its transport delays, as kernels.

The readable blocks (blocks/reasoning.py ``TaskReasoning``, ``DelayLine``) and the compiled
closed loop (sim/compiled_loop.py) compute the same numbers: the laws below are called by both
(the blocks call their Python source), and the delay line's ring buffer here repeats
``DelayLine``'s arithmetic step for step (``tests/test_compiled_loop.py`` checks them equal
sample for sample).

A delay line is one flat float array laid out as :data:`DELAY`: its length ``n`` (slots), the
index of the newest sample, whether it is still empty (1.0), 1/dt [1/s], its history [s], then
``n`` slots. :func:`delay_size` gives the array's size for a step and a history.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from humads_pin.kernels.layout import Layout

#: Delays within this fraction of a sample of a whole number of samples are taken as exact
#: (the value of blocks/reasoning.py ``_SNAP``).
SNAP = 1e-9

#: A delay line's header; its ``n`` slots follow.
DELAY = Layout((("n", 1), ("head", 1), ("empty", 1), ("inv_dt", 1), ("history", 1)))
_D = DELAY.offsets


def delay_slots(dt_s: float, history_s: float) -> int:
    """Slots of a delay line of step ``dt_s`` [s] keeping ``history_s`` [s]: the newest sample
    and the neighbour needed to interpolate at ``history_s`` beyond it."""
    return math.ceil(history_s / dt_s - SNAP) + 2


def delay_size(dt_s: float, history_s: float) -> int:
    """Size of the flat array of a delay line (:data:`DELAY` and its slots)."""
    return DELAY.size + delay_slots(dt_s, history_s)


def new_delay(dt_s: float, history_s: float) -> np.ndarray:
    """An empty delay line (the first push back-fills it)."""
    n = delay_slots(dt_s, history_s)
    d = np.zeros(DELAY.size + n)
    d[DELAY.n], d[DELAY.empty] = float(n), 1.0
    d[DELAY.inv_dt], d[DELAY.history] = 1.0 / dt_s, history_s
    return d


@njit(cache=True, inline="always")
def delay_push(d: np.ndarray, value: float) -> None:
    """Append the sample of the current step (the first one fills the whole line)."""
    n = int(d[_D.n])
    base = _D.history + 1
    if d[_D.empty] > 0.5:
        for i in range(n):
            d[base + i] = value
        d[_D.empty] = 0.0
    h = int(d[_D.head]) + 1
    if h == n:
        h = 0
    d[base + h] = value
    d[_D.head] = h


@njit(cache=True, inline="always")
def delay_at(d: np.ndarray, delay_s: float) -> float:
    """The signal ``delay_s`` [s] before the newest sample, linearly interpolated (0 <=
    delay_s <= history; unchecked, as ``DelayLine._at``)."""
    n = int(d[_D.n])
    base = _D.history + 1
    k = delay_s * d[_D.inv_dt]
    i = int(k)
    frac = k - i
    if frac > 1.0 - SNAP:
        i, frac = i + 1, 0.0
    j = int(d[_D.head]) - i
    if j < 0:
        j += n
    a = d[base + j]
    if frac < SNAP:
        return a
    jm = j - 1 if j > 0 else n - 1  # the older neighbour, around the ring
    return a + frac * (d[base + jm] - a)


@njit(cache=True, inline="always")
def delay_derivatives(
    d: np.ndarray, delay_s: float, half_width_s: float
) -> tuple[float, float, float]:
    """(value, rate, acceleration) at ``delay_s`` by central differences over
    ``+/- half_width_s`` [s] (``DelayLine._derivatives``; the older sample clamped to the
    history)."""
    mid = delay_at(d, delay_s)
    newer = delay_at(d, delay_s - half_width_s)
    older = delay_at(d, min(delay_s + half_width_s, d[_D.history]))
    return (
        mid,
        (newer - older) / (2.0 * half_width_s),
        (newer - 2.0 * mid + older) / (half_width_s * half_width_s),
    )


@njit(cache=True, inline="always")
def pedal_command(
    headway_gain: float,
    velocity_gain: float,
    headway_time_s: float,
    x_ref_m: float,
    s_m: float,
    v_ref_mps: float,
    speed_mps: float,
) -> float:
    """Eq. 1's undelayed pedal stroke [%] with the virtual lead one desired headway ahead of the
    reference (blocks/reasoning.py): H_D ((x_ref - s) + T_hw (V_ref - V)) + H_V (V_ref - V).

    Args:
        headway_gain: H_D [%/m].
        velocity_gain: H_V [%/(m/s)].
        headway_time_s: T_hw^d [s].
        x_ref_m: reference position (or arc length) [m].
        s_m: the car's position (or arc length) [m].
        v_ref_mps: reference speed [m/s].
        speed_mps: the car's speed [m/s].
    """
    gap_error = x_ref_m - s_m + headway_time_s * (v_ref_mps - speed_mps)
    return headway_gain * gap_error + velocity_gain * (v_ref_mps - speed_mps)


@njit(cache=True, inline="always")
def predicted_offset(
    y_m: float, gaze_s: float, speed_mps: float, beta_rad: float, psi_rad: float
) -> float:
    """Eq. 2's y*, Abe's small-angle form: y + T_p V (beta + psi) [m] (straight road along x)."""
    return y_m + gaze_s * speed_mps * (beta_rad + psi_rad)


@njit(cache=True, inline="always")
def gaze_steering(gain_rad_per_m: float, target_m: float, predicted_m: float) -> float:
    """Eq. 2's undelayed steering-wheel angle h (y_d(t + T_p) - y*) [rad]."""
    return gain_rad_per_m * (target_m - predicted_m)
