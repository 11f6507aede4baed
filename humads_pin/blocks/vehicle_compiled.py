"""The bicycle model's RK4 step compiled with numba: the same arithmetic, in the same order, as
:meth:`humads_pin.blocks.vehicle.Vehicle.step` (the readable reference), for the closed loop's
compiled engine. ``tests/test_vehicle.py`` checks the two agree to rounding."""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def _rates(psi, beta, r, v, delta_f, f_pedal, f_ext, m_ext, kf2, kr2, lf, lr, m, iz, f_rr, k_a):
    inv_v = 1.0 / v
    fyf = -kf2 * (beta + lf * r * inv_v - delta_f)
    fyr = -kr2 * (beta - lr * r * inv_v)
    course = psi + beta
    return (
        v * math.cos(course),
        v * math.sin(course),
        r,
        (fyf + fyr + f_ext) * inv_v / m - r,
        (lf * fyf - lr * fyr + m_ext) / iz,
        (f_pedal - f_rr - k_a * v * v) / m,
    )


@njit(cache=True)
def rk4_step(state, dt, delta_f, f_pedal, f_ext, m_ext, p):  # pragma: no cover - compiled
    """One classical RK4 step of the bicycle model.

    Args:
        state: (x, y, psi, beta, r, v) [m, m, rad, rad, rad/s, m/s].
        dt: step [s]; delta_f: front wheel angle [rad]; f_pedal: pedal force [N];
            f_ext, m_ext: external lateral force [N] and yaw moment [N m].
        p: (2 K_f, 2 K_r, l_f, l_r, m, I_z, rolling resistance force, 0.5 rho C_d A).

    Returns:
        The new state, same order.
    """
    x, y, psi, beta, r, v = state
    kf2, kr2, lf, lr, m, iz, f_rr, k_a = p
    h = 0.5 * dt
    k1 = _rates(psi, beta, r, v, delta_f, f_pedal, f_ext, m_ext, kf2, kr2, lf, lr, m, iz, f_rr, k_a)
    k2 = _rates(
        psi + h * k1[2], beta + h * k1[3], r + h * k1[4], v + h * k1[5],
        delta_f, f_pedal, f_ext, m_ext, kf2, kr2, lf, lr, m, iz, f_rr, k_a,
    )  # fmt: skip
    k3 = _rates(
        psi + h * k2[2], beta + h * k2[3], r + h * k2[4], v + h * k2[5],
        delta_f, f_pedal, f_ext, m_ext, kf2, kr2, lf, lr, m, iz, f_rr, k_a,
    )  # fmt: skip
    k4 = _rates(
        psi + dt * k3[2], beta + dt * k3[3], r + dt * k3[4], v + dt * k3[5],
        delta_f, f_pedal, f_ext, m_ext, kf2, kr2, lf, lr, m, iz, f_rr, k_a,
    )  # fmt: skip
    w = dt / 6.0
    return (
        x + w * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]),
        y + w * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
        psi + w * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]),
        beta + w * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3]),
        r + w * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4]),
        v + w * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5]),
    )


def warm_up() -> None:
    """Compile (or load from numba's cache) the RK4 step for float arguments, once."""
    rk4_step((0.0, 0.0, 0.0, 0.0, 0.0, 10.0), 0.02, 0.0, 0.0, 0.0, 0.0, (1.0,) * 8)
