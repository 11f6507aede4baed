"""The planner's stages: the smooth reach saturation and the posture spline with its chain rule.

The posture table stores, per grid interval i of width h from x0, a (4 x n) block of cubic
coefficients (x^3, x^2, x, 1) in the local coordinate x = delta - (x0 + i h) (SciPy's PPoly
layout, intervals first).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def soft_saturate(
    x: float, x_dot: float, x_ddot: float, a: float, limit: float
) -> tuple[float, float, float]:
    """Identity within +/- a, then sign(x) (a + w tanh((|x| - a)/w)), w = limit - a.

    C2 at +/- a, approaching +/- limit.

    Args:
        x: the value (any unit, here [rad]).
        x_dot: its first time derivative [unit/s].
        x_ddot: its second time derivative [unit/s^2].
        a: start of the saturation [unit], > 0.
        limit: the asymptote [unit], > a.

    Returns:
        The saturated value and its first two time derivatives (chain rule).
    """
    if -a <= x <= a:
        return x, x_dot, x_ddot
    w = limit - a
    sgn = 1.0 if x > 0.0 else -1.0
    th = math.tanh((abs(x) - a) / w)
    sech2 = 1.0 - th * th
    d2 = -2.0 * sech2 * th / w * sgn
    return sgn * (a + w * th), sech2 * x_dot, d2 * x_dot * x_dot + sech2 * x_ddot


@njit(cache=True, inline="always")
def plan_reach(
    d_raw: float,
    d_raw_dot: float,
    d_raw_ddot: float,
    delta: float,
    delta_dot: float,
    error_start: float,
    error_limit: float,
    reach_start: float,
    reach_limit: float,
) -> tuple[float, float, float]:
    """The angle the planner plans for: the driver's reference, reach-saturated.

    Within reach it is the reference itself. Otherwise the error to the current wheel angle
    saturates at ``error_*`` and the result at ``reach_*``; the wheel's acceleration, unknown to
    the planner, is taken as zero.

    Args:
        d_raw: the driver's reference [rad].
        d_raw_dot: its rate [rad/s].
        d_raw_ddot: its acceleration [rad/s^2].
        delta: the wheel angle [rad].
        delta_dot: its rate [rad/s].
        error_start: start of the error saturation [rad].
        error_limit: its asymptote [rad].
        reach_start: start of the absolute saturation [rad].
        reach_limit: its asymptote [rad].

    Returns:
        The planned angle [rad], rate [rad/s] and acceleration [rad/s^2].
    """
    e = d_raw - delta
    if -error_start <= e <= error_start and -reach_start <= d_raw <= reach_start:
        return d_raw, d_raw_dot, d_raw_ddot
    e, e_dot, e_ddot = soft_saturate(e, d_raw_dot - delta_dot, d_raw_ddot, error_start, error_limit)
    return soft_saturate(delta + e, delta_dot + e_dot, e_ddot, reach_start, reach_limit)


@njit(cache=True, inline="always")
def spline_interval(x: float, x0: float, h: float, n_intervals: int) -> tuple[int, float]:
    """The grid interval of ``x`` and the local coordinate in it.

    Args:
        x: the abscissa [rad].
        x0: the first knot [rad].
        h: the knot spacing [rad].
        n_intervals: number of intervals.

    Returns:
        (i, x - (x0 + i h)) [-, rad]; i = -1 when x is outside [x0, x0 + n h] (or NaN).
    """
    u = (x - x0) / h
    if not (0.0 <= u <= n_intervals):
        return -1, 0.0
    i = min(int(u), n_intervals - 1)
    return i, x - (x0 + i * h)


@njit(cache=True, inline="always")
def spline_rates(
    coef: np.ndarray,
    i: int,
    x: float,
    x_dot: float,
    x_ddot: float,
    y: np.ndarray,
    y_dot: np.ndarray,
    y_ddot: np.ndarray,
) -> None:
    """The spline's value and time derivatives by the chain rule.

    y_dot = y' x_dot, y_ddot = y'' x_dot^2 + y' x_ddot, on interval i.

    Args:
        coef: cubic coefficients (n_intervals, 4, n), rows (x^3, x^2, x, 1).
        i: the interval (spline_interval).
        x: local coordinate in the interval [rad].
        x_dot: rate of the abscissa [rad/s].
        x_ddot: its acceleration [rad/s^2].
        y: out, the values (n,) [rad].
        y_dot: out, their rates (n,) [rad/s].
        y_ddot: out, their accelerations (n,) [rad/s^2].
    """
    x2 = x * x
    wv, av = x_dot, x_ddot
    d10, d11 = 3.0 * x2, 2.0 * x
    b00, b01, b02 = x2 * x, x2, x
    b10, b11, b12 = d10 * wv, d11 * wv, wv
    b20, b21, b22 = 6.0 * x * wv * wv + d10 * av, 2.0 * wv * wv + d11 * av, av
    for j in range(y.shape[0]):
        c0, c1, c2, c3 = coef[i, 0, j], coef[i, 1, j], coef[i, 2, j], coef[i, 3, j]
        y[j] = b00 * c0 + b01 * c1 + b02 * c2 + c3
        y_dot[j] = b10 * c0 + b11 * c1 + b12 * c2
        y_ddot[j] = b20 * c0 + b21 * c1 + b22 * c2
