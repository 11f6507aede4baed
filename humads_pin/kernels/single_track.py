"""The nonlinear single-track vehicle's rates and RK4 step (blocks/single_track.py).

Body equations: CommonRoad's single-track drift model (``vehicle_dynamics_std``; Althoff &
Wuersching 2020) with the longitudinal tyre forces given (a drive/brake split of the pedal
force, no wheel-spin states), plus the road's resistance along the velocity and the external
lateral force / yaw moment at the CG of the linear model (blocks/vehicle.py)::

    V'    = (-F_yf sin(d - b) + F_yr sin b + F_xr cos b + F_xf cos(d - b) + F_ext sin b - F_res) / m
    r'    = (F_yf cos d l_f - F_yr l_r + F_xf sin d l_f + M_ext) / I_z
    b'    = -r + (F_yf cos(d - b) + F_yr cos b - F_xr sin b + F_xf sin(d - b) + F_ext cos b) / (m V)
    x' = V cos(psi + b),  y' = V sin(psi + b),  psi' = r

with d the road-wheel angle, b the side slip, F_res = F_rr + k_a V^2. The axle forces come
from :mod:`humads_pin.kernels.tyre` (each tyre on its friction circle with the
drive/brake force it carries) at the lagged slip angles (states 7 and 8, relaxation
length sigma; sigma = 0 uses the kinematic slip directly and leaves the states unused), the
axle loads from a_x (longitudinal transfer) and the lateral transfer from a_y ~ V r (the
steady-state lateral acceleration: using the exact V (b' + r) would make the loads depend on
the forces they produce; the two agree in steady cornering, where the limit is reached).

Parameters p = (m, I_z, l_f, l_r, h, g, t_f, t_r, chi_f, sigma_f, sigma_r, F_rr, k_a, C_f, C_r):
mass [kg], yaw inertia [kg m^2], CG to axles [m], CG height [m], gravity [m/s^2], tracks [m],
front share of the roll stiffness [-], relaxation lengths [m], rolling resistance [N],
0.5 rho C_d A [kg/m], Fiala cornering stiffness per tyre front / rear [N/rad]; tp the tyre
tuple of :func:`humads_pin.kernels.tyre.tyre_lateral`.
"""

from __future__ import annotations

import math

from numba import njit

from humads_pin.kernels.tyre import axle_combined_forces, axle_loads

State = tuple[float, float, float, float, float, float, float, float]


@njit(cache=True, inline="always")
def kinematic_slips(
    beta: float, r: float, v: float, delta: float, lf: float, lr: float
) -> tuple[float, float]:
    """Front and rear slip angles [rad], OUR sign (``delta - atan(v_y / v_x)`` at each axle;
    CommonRoad's exact form, the negative of its ``alpha``)."""
    vx = v * math.cos(beta)
    vy = v * math.sin(beta)
    return delta - math.atan((vy + lf * r) / vx), -math.atan((vy - lr * r) / vx)


@njit(cache=True, inline="always")
def axle_forces(
    beta: float,
    r: float,
    v: float,
    delta: float,
    alpha_f_lag: float,
    alpha_r_lag: float,
    fxf: float,
    fxr: float,
    a_x: float,
    p: tuple[float, ...],
    tp: tuple[float, ...],
    kind: int,
) -> tuple[float, float, float, float, float, float]:
    """(F_yf, F_yr, F_xf, F_xr [N], alpha_f, alpha_r [rad]): the axles' lateral forces, the
    longitudinal forces they can carry of those asked (``fxf``, ``fxr``, friction circle) and
    the slip angles they see (the lagged states, or the kinematic slips where sigma = 0)."""
    m, _, lf, lr, h, g, tf, tr, chi_f, sig_f, sig_r, _, _, c_f, c_r = p
    af_k, ar_k = kinematic_slips(beta, r, v, delta, lf, lr)
    af = alpha_f_lag if sig_f > 0.0 else af_k
    ar = alpha_r_lag if sig_r > 0.0 else ar_k
    fzf, fzr = axle_loads(m, g, lf, lr, h, a_x)
    a_y = v * r
    fyf, fxf_c = axle_combined_forces(kind, af, fxf, fzf, m, a_y, h, chi_f, tf, tp, c_f)
    fyr, fxr_c = axle_combined_forces(kind, ar, fxr, fzr, m, a_y, h, 1.0 - chi_f, tr, tp, c_r)
    return fyf, fyr, fxf_c, fxr_c, af, ar


@njit(cache=True)
def rates(
    state: State,
    delta: float,
    fxf: float,
    fxr: float,
    f_ext: float,
    m_ext: float,
    a_x: float,
    p: tuple[float, ...],
    tp: tuple[float, ...],
    kind: int,
) -> State:
    """d/dt of (x, y, psi, beta, r, V, alpha_f, alpha_r) [m/s, m/s, rad/s, rad/s, rad/s^2,
    m/s^2, rad/s, rad/s].

    Args:
        state: (x, y, psi, beta, r, V, lagged front slip, lagged rear slip) [m, m, rad, rad,
            rad/s, m/s, rad, rad].
        delta: road-wheel angle [rad].
        fxf: front longitudinal tyre force asked [N] (along the wheel; capped by friction).
        fxr: rear longitudinal tyre force asked [N].
        f_ext: external lateral force at the CG [N] (body y).
        m_ext: external yaw moment [N m].
        a_x: longitudinal acceleration of the load transfer [m/s^2].
        p: vehicle parameters (module docstring).
        tp: tyre tuple.
        kind: tyre model id.
    """
    _, _, psi, beta, r, v, alf, alr = state
    m, iz, lf, lr = p[0], p[1], p[2], p[3]
    sig_f, sig_r, f_rr, k_a = p[9], p[10], p[11], p[12]
    fyf, fyr, fxf, fxr, _, _ = axle_forces(beta, r, v, delta, alf, alr, fxf, fxr, a_x, p, tp, kind)
    af_k, ar_k = kinematic_slips(beta, r, v, delta, lf, lr)
    sdb, cdb = math.sin(delta - beta), math.cos(delta - beta)
    sb, cb = math.sin(beta), math.cos(beta)
    f_res = f_rr + k_a * v * v
    dv = (-fyf * sdb + fyr * sb + fxr * cb + fxf * cdb + f_ext * sb - f_res) / m
    dr = (fyf * math.cos(delta) * lf - fyr * lr + fxf * math.sin(delta) * lf + m_ext) / iz
    db = -r + (fyf * cdb + fyr * cb - fxr * sb + fxf * sdb + f_ext * cb) / (m * v)
    daf = v * (af_k - alf) / sig_f if sig_f > 0.0 else 0.0
    dar = v * (ar_k - alr) / sig_r if sig_r > 0.0 else 0.0
    course = psi + beta
    return (v * math.cos(course), v * math.sin(course), r, db, dr, dv, daf, dar)


@njit(cache=True, inline="always")
def acceleration_x(v: float, fxf: float, fxr: float, p: tuple[float, ...]) -> float:
    """The load transfer's a_x [m/s^2]: the drive and resistance forces over the mass
    (CommonRoad uses its commanded acceleration the same way), not the tyres' lateral
    components.

    Args:
        v: speed [m/s].
        fxf: front longitudinal force asked [N].
        fxr: rear longitudinal force asked [N].
        p: vehicle parameters (module docstring).
    """
    return (fxf + fxr - p[11] - p[12] * v * v) / p[0]


@njit(cache=True, inline="always")
def axle_drive_forces(
    f_pedal: float, drive_front_share: float, brake_front_share: float
) -> tuple[float, float]:
    """The pedal's longitudinal force split between the axles, as drive or brake force along
    the wheels (blocks/single_track.py).

    Args:
        f_pedal: the pedal's force [N], > 0 drive, < 0 brake.
        drive_front_share: the front axle's share of a drive force [1].
        brake_front_share: its share of a brake force [1].

    Returns:
        (F_xf, F_xr) asked of the axles [N].
    """
    share = drive_front_share if f_pedal >= 0.0 else brake_front_share
    return share * f_pedal, (1.0 - share) * f_pedal


@njit(cache=True, inline="always")
def substeps(dt_s: float, lam_per_v: float, v: float, inv_sigma: float, limit: float) -> int:
    """RK4 sub-steps of a step ``dt_s`` [s] where one would be unstable: the lateral modes at
    low speed (|lambda| ~ ``lam_per_v`` / V) and the tyres' lag at high speed (V / sigma),
    each sub-step within the RK4 stability ``limit`` (|lambda| h <= limit)."""
    lam = max(lam_per_v / v, v * inv_sigma)
    return max(1, int(math.ceil(dt_s * lam / limit)))


@njit(cache=True)
def rk4_step(
    state: State,
    dt: float,
    delta: float,
    fxf: float,
    fxr: float,
    f_ext: float,
    m_ext: float,
    p: tuple[float, ...],
    tp: tuple[float, ...],
    kind: int,
) -> State:
    """One classical RK4 step, inputs held over the step (arguments as :func:`rates`; a_x from
    the forces at each stage). Returns the new state, same order."""
    x0, y0, psi0, b0, r0, v0, af0, ar0 = state
    h = 0.5 * dt
    k1 = rates(state, delta, fxf, fxr, f_ext, m_ext, acceleration_x(v0, fxf, fxr, p), p, tp, kind)
    s2 = (
        x0 + h * k1[0], y0 + h * k1[1], psi0 + h * k1[2], b0 + h * k1[3], r0 + h * k1[4],
        v0 + h * k1[5], af0 + h * k1[6], ar0 + h * k1[7],
    )  # fmt: skip
    k2 = rates(s2, delta, fxf, fxr, f_ext, m_ext, acceleration_x(s2[5], fxf, fxr, p), p, tp, kind)
    s3 = (
        x0 + h * k2[0], y0 + h * k2[1], psi0 + h * k2[2], b0 + h * k2[3], r0 + h * k2[4],
        v0 + h * k2[5], af0 + h * k2[6], ar0 + h * k2[7],
    )  # fmt: skip
    k3 = rates(s3, delta, fxf, fxr, f_ext, m_ext, acceleration_x(s3[5], fxf, fxr, p), p, tp, kind)
    s4 = (
        x0 + dt * k3[0], y0 + dt * k3[1], psi0 + dt * k3[2], b0 + dt * k3[3], r0 + dt * k3[4],
        v0 + dt * k3[5], af0 + dt * k3[6], ar0 + dt * k3[7],
    )  # fmt: skip
    k4 = rates(s4, delta, fxf, fxr, f_ext, m_ext, acceleration_x(s4[5], fxf, fxr, p), p, tp, kind)
    w = dt / 6.0
    return (
        x0 + w * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]),
        y0 + w * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
        psi0 + w * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]),
        b0 + w * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3]),
        r0 + w * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4]),
        v0 + w * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5]),
        af0 + w * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6]),
        ar0 + w * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7]),
    )
