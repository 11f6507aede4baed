"""The linear bicycle model's rates and its classical RK4 step (blocks/vehicle.py).

Parameters as the tuple p = (2 K_f, 2 K_r, l_f, l_r, m, I_z, F_rr, k_a): both front / rear
tyres' cornering stiffness [N/rad], CG to axles [m], mass [kg], yaw inertia [kg m^2], rolling
resistance force [N], aerodynamic drag coefficient 0.5 rho C_d A [kg/m].
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, inline="always")
def pedal_force(
    mass_kg: float, max_drive_accel_mps2: float, max_brake_accel_mps2: float, pedal_pct: float
) -> float:
    """Longitudinal force [N] of the pedal stroke [%]: linear in the stroke up to
    ``m * max_drive_accel`` at +100 % and down to ``-m * max_brake_accel`` at -100 %,
    saturating beyond (blocks/vehicle.py ``pedal_force_n`` says why: ESTIMATE).

    Args:
        mass_kg: m [kg].
        max_drive_accel_mps2: the drive's acceleration at full accelerator [m/s^2].
        max_brake_accel_mps2: the brake's deceleration at full brake [m/s^2].
        pedal_pct: the stroke, positive accelerator, negative brake [%].
    """
    p = min(100.0, max(-100.0, pedal_pct))
    accel = max_drive_accel_mps2 if p >= 0.0 else max_brake_accel_mps2
    return mass_kg * accel * p / 100.0


@njit(cache=True, inline="always")
def tyre_forces(
    beta: float, r: float, v: float, delta_f: float, kf2: float, kr2: float, lf: float, lr: float
) -> tuple[float, float]:
    """Lateral forces of both front and both rear tyres, linear in the slip angles.

    Args:
        beta: side-slip angle at the CG [rad].
        r: yaw rate [rad/s].
        v: speed [m/s], > 0.
        delta_f: front wheel angle [rad].
        kf2: 2 K_f [N/rad].
        kr2: 2 K_r [N/rad].
        lf: CG to front axle [m].
        lr: CG to rear axle [m].

    Returns:
        (F_yf, F_yr) [N].
    """
    inv_v = 1.0 / v
    fyf = -kf2 * (beta + lf * r * inv_v - delta_f)
    fyr = -kr2 * (beta - lr * r * inv_v)
    return fyf, fyr


@njit(cache=True)
def rates(
    psi: float,
    beta: float,
    r: float,
    v: float,
    delta_f: float,
    f_pedal: float,
    f_ext: float,
    m_ext: float,
    kf2: float,
    kr2: float,
    lf: float,
    lr: float,
    m: float,
    iz: float,
    f_rr: float,
    k_a: float,
) -> tuple[float, float, float, float, float, float]:
    """d/dt of (x, y, psi, beta, r, v) [m/s, m/s, rad/s, rad/s, rad/s^2, m/s^2].

    Args:
        psi: heading [rad].
        beta: side slip [rad].
        r: yaw rate [rad/s].
        v: speed [m/s], > 0.
        delta_f: front wheel angle [rad].
        f_pedal: pedal force [N].
        f_ext: external lateral force at the CG [N].
        m_ext: external yaw moment [N m].
        kf2: 2 K_f [N/rad].
        kr2: 2 K_r [N/rad].
        lf: CG to front axle [m].
        lr: CG to rear axle [m].
        m: mass [kg].
        iz: yaw inertia [kg m^2].
        f_rr: rolling resistance [N].
        k_a: 0.5 rho C_d A [kg/m].
    """
    inv_v = 1.0 / v
    fyf, fyr = tyre_forces(beta, r, v, delta_f, kf2, kr2, lf, lr)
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
def rk4_step(
    state: tuple[float, float, float, float, float, float],
    dt: float,
    delta_f: float,
    f_pedal: float,
    f_ext: float,
    m_ext: float,
    p: tuple[float, float, float, float, float, float, float, float],
) -> tuple[float, float, float, float, float, float]:
    """One classical RK4 step of the bicycle model, inputs held over the step.

    Args:
        state: (x, y, psi, beta, r, v) [m, m, rad, rad, rad/s, m/s].
        dt: step [s].
        delta_f: front wheel angle [rad].
        f_pedal: pedal force [N].
        f_ext: external lateral force [N].
        m_ext: external yaw moment [N m].
        p: (2 K_f, 2 K_r, l_f, l_r, m, I_z, rolling resistance force, 0.5 rho C_d A).

    Returns:
        The new state, same order.
    """
    x, y, psi, beta, r, v = state
    kf2, kr2, lf, lr, m, iz, f_rr, k_a = p
    h = 0.5 * dt
    k1 = rates(psi, beta, r, v, delta_f, f_pedal, f_ext, m_ext, kf2, kr2, lf, lr, m, iz, f_rr, k_a)
    k2 = rates(
        psi + h * k1[2], beta + h * k1[3], r + h * k1[4], v + h * k1[5],
        delta_f, f_pedal, f_ext, m_ext, kf2, kr2, lf, lr, m, iz, f_rr, k_a,
    )  # fmt: skip
    k3 = rates(
        psi + h * k2[2], beta + h * k2[3], r + h * k2[4], v + h * k2[5],
        delta_f, f_pedal, f_ext, m_ext, kf2, kr2, lf, lr, m, iz, f_rr, k_a,
    )  # fmt: skip
    k4 = rates(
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
