"""The electric power steering (EPS) between hand wheel and tyres: boost curve, friction, and
the step of the lower column coupled to the hand wheel (blocks/steering.py).

Model (docs/model.md "Steering system"). The hand wheel is the arm-wheel plant's wheel joint
(angle delta, rate u). A torsion bar (stiffness K, damping C: the column law of
kernels/column.py, ``COLUMN``, with a moving lower column) joins it to the lower column: pinion,
EPS motor and rack with the road wheels, one rigid inertia J_l reflected to the pinion, angle
theta and rate omega in hand-wheel units (the pinion angle that steers the car; the road-wheel
angle is theta / n). With T_tb = K (delta - theta) + C (u - omega), the torsion-bar torque that
the column torque sensor measures,

    hand wheel:   J_w u'  = ... - T_tb                              (the plant's wheel row)
    lower column: J_l omega' = T_tb + T_a(T_tb, V) + T_ads + T_sa(theta) - T_f(omega) - c_l omega

with the EPS motor's boost T_a (:func:`boost_torque`: dead band, speed-scheduled gain, smooth
saturation), the ADS torque T_ads through the motor (where a real system applies it), the
tyres' self-aligning moment T_sa at the pinion (held by the steering block each outer step as
T_sa0 + S (theta - theta_0)) and a smooth Coulomb friction T_f = F_c tanh(omega / omega_s).

Integration (why): the torsion bar is the stiff spring (K ~ 143 N m/rad on 0.04 and 0.12
kg m^2, and the boost divides the lower column's apparent inertia by 1 + dT_a/dT_tb: a twist
mode of 11-21 Hz), and the tanh friction's slope F_c / omega_s (~36 N m s/rad) would need
dt < 2 J_l omega_s / F_c ~ 6.6 ms explicitly, the physics step itself. So the step is linearly
implicit (one Rosenbrock-Euler step): the torsion bar's spring and damper,
the boost's slope, the friction's slope, the lower damping and the aligning stiffness are taken
at the end of the step, linearised about its start; positions then follow by semi-implicit
Euler, theta+ = theta + dt omega+, as the arms' do. The lower column's one equation is solved
for d omega in terms of the hand wheel's du and substituted into the hand wheel's row (a Schur
complement): that changes only the wheel's diagonal entry of the arm-wheel step matrix, which
stays symmetric positive definite, so the plant's Cholesky solve is unchanged. The backward-
Euler damping this adds to the torsion bar's twist mode (about dt K = 0.7 N m s/rad at 5 ms)
acts on the twist rate only (on the 0.2 Hz weave its RMS is 0.015 rad/s, a torque of ~0.01 N m;
the weave's metrics at 5 ms are within 2.2 % of a 1 ms run); the poorly resolved twist mode is
damped instead of ringing (docs/model.md, docs/validation.md section 7).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from humads_pin.kernels.column import COLUMN, column_torque
from humads_pin.kernels.layout import Layout

#: The EPS parameter vector: the torsion bar first (the column law's fields, ``COLUMN``), then
#: the lower column, friction and boost curve (``blocks/steering.py`` ``SteeringParams`` has
#: each field's unit and source).
EPS = Layout(
    (
        *COLUMN.fields,
        ("lower_inertia_kgm2", 1),
        ("lower_damping_nms_per_rad", 1),
        ("friction_torque_nm", 1),
        ("friction_speed_radps", 1),
        ("boost_deadband_nm", 1),
        ("boost_max_nm", 1),
        ("boost_gain_parking", 1),
        ("boost_gain_high_speed", 1),
        ("boost_speed_mps", 1),
    )
)
_E = EPS.offsets

#: The steering system's state, its held inputs, the step's coefficients and outputs, one flat
#: vector (the plant's ``steer``): lower column angle [rad] and rate [rad/s] (hand-wheel units);
#: held over an outer step by the steering block: the aligning torque at the pinion at theta_0
#: [N m], its slope [N m/rad], theta_0 [rad], the car's speed [m/s]; the step's coefficients
#: (d omega = c0 + c1 du); outputs of the last step: the boost torque [N m], the aligning torque
#: [N m], the friction torque [N m] and the torque the motor applied (boost + ADS) [N m].
STEER = Layout(
    (
        ("theta", 1),
        ("omega", 1),
        ("aligning0", 1),
        ("aligning_slope", 1),
        ("theta0", 1),
        ("speed", 1),
        ("c0", 1),
        ("c1", 1),
        ("assist", 1),
        ("aligning", 1),
        ("friction", 1),
        ("motor", 1),
    )
)
_S = STEER.offsets


@njit(cache=True, inline="always")
def boost_gain(params: np.ndarray, offset: int, speed: float) -> float:
    """Speed-scheduled boost gain k(V) = k_hi + (k_park - k_hi) / (1 + (V / V_0)^2) [1].

    Args:
        params: a vector holding the :data:`EPS` layout from ``offset``.
        offset: where the EPS parameters start.
        speed: the car's speed V [m/s].
    """
    k_park = params[offset + _E.boost_gain_parking]
    k_hi = params[offset + _E.boost_gain_high_speed]
    x = speed / params[offset + _E.boost_speed_mps]
    return k_hi + (k_park - k_hi) / (1.0 + x * x)


@njit(cache=True, inline="always")
def boost_torque(
    params: np.ndarray, offset: int, sensor: float, speed: float
) -> tuple[float, float]:
    """The EPS motor's boost torque at the pinion and its slope d T_a / d T_tb.

    T_a = sign(T) T_max tanh(k(V) max(|T| - T_db, 0) / T_max): no assist inside the dead band
    T_db, then the gain k(V) (:func:`boost_gain`), saturating smoothly at T_max.

    Args:
        params: a vector holding the :data:`EPS` layout from ``offset``.
        offset: where the EPS parameters start.
        sensor: the torsion-bar (sensor) torque T_tb [N m].
        speed: the car's speed [m/s].

    Returns:
        (T_a [N m], dT_a/dT_tb [1], >= 0).
    """
    t_max = params[offset + _E.boost_max_nm]
    x = abs(sensor) - params[offset + _E.boost_deadband_nm]
    if x <= 0.0 or t_max <= 0.0:
        return 0.0, 0.0
    k = boost_gain(params, offset, speed)
    th = math.tanh(k * x / t_max)
    return math.copysign(t_max * th, sensor), k * (1.0 - th * th)


@njit(cache=True, inline="always")
def friction_torque(params: np.ndarray, offset: int, rate: float) -> tuple[float, float]:
    """Smooth Coulomb friction of the lower column T_f = F_c tanh(omega / omega_s) and its slope.

    Args:
        params: a vector holding the :data:`EPS` layout from ``offset``.
        offset: where the EPS parameters start.
        rate: the lower column's rate omega [rad/s].

    Returns:
        (T_f [N m], opposing the motion when subtracted; dT_f/domega [N m s/rad], >= 0).
    """
    fc = params[offset + _E.friction_torque_nm]
    if fc <= 0.0:
        return 0.0, 0.0
    ws = params[offset + _E.friction_speed_radps]
    th = math.tanh(rate / ws)
    return fc * th, fc * (1.0 - th * th) / ws


@njit(cache=True, inline="always")
def eps_prepare(
    params: np.ndarray,
    offset: int,
    st: np.ndarray,
    delta: float,
    rate: float,
    t_ads: float,
    dt: float,
) -> tuple[float, float]:
    """The EPS's part of one linearly implicit step (module docstring), before the solve.

    Eliminates the lower column from the step: returns what the hand wheel's row of the step
    needs and keeps d omega = c0 + c1 du in ``st`` for :func:`eps_finish`.

    Args:
        params: a vector holding the :data:`EPS` layout from ``offset``.
        offset: where the EPS parameters start.
        st: the steering vector (:data:`STEER`), its state and held inputs; c0, c1 and the
            outputs are written.
        delta: hand-wheel angle [rad].
        rate: hand-wheel rate [rad/s].
        t_ads: the ADS torque at the motor [N m].
        dt: the step [s].

    Returns:
        (torque on the hand wheel for the step's right-hand side [N m], the amount to add to
        the wheel's diagonal entry of the step matrix [kg m^2]).
    """
    k = params[offset + _E.stiffness_nm_per_rad]
    c = params[offset + _E.damping_nms_per_rad]
    j_l = params[offset + _E.lower_inertia_kgm2]
    c_l = params[offset + _E.lower_damping_nms_per_rad]
    theta, omega = st[_S.theta], st[_S.omega]
    speed = st[_S.speed]
    # Sensor torque at the start, and its value with the spring at the end of the step at the
    # start's rates (kappa = C + dt K: the implicit spring-damper's weight on the twist rate).
    t0 = -column_torque(params, offset, delta, rate, theta, omega)
    kappa = c + dt * k
    t_hat = t0 + dt * k * (rate - omega)
    t_a, g = boost_torque(params, offset, t0, speed)
    t_f, f_slope = friction_torque(params, offset, omega)
    s = st[_S.aligning_slope]
    t_sa = st[_S.aligning0] + s * (theta - st[_S.theta0])
    # J_l d omega = dt [T_tb+ + T_a(T_tb+) + T_ads + T_sa(theta+) - T_f(omega+) - c_l omega+]
    # with every term linearised about the start: a d omega = beta + dt (1 + g) kappa du.
    a = j_l + dt * (1.0 + g) * kappa - dt * dt * s + dt * f_slope + dt * c_l
    beta = dt * (t_hat + t_a + g * (t_hat - t0) + t_ads + t_sa + dt * s * omega - t_f - c_l * omega)
    c0 = beta / a
    c1 = dt * (1.0 + g) * kappa / a
    st[_S.c0], st[_S.c1] = c0, c1
    st[_S.assist], st[_S.aligning], st[_S.friction] = t_a, t_sa, t_f
    st[_S.motor] = t_a + t_ads
    # Hand wheel: J dv_w + ... = dt (... - T_tb+), T_tb+ = t_hat + kappa (du - c0 - c1 du).
    return -t_hat + kappa * c0, dt * kappa * (1.0 - c1)


@njit(cache=True, inline="always")
def eps_finish(st: np.ndarray, wheel_dv: float, dt: float) -> None:
    """Advance the lower column after the solve: omega+ = omega + c0 + c1 du, theta+ = theta +
    dt omega+ (semi-implicit Euler, as the arms).

    Args:
        st: the steering vector (:data:`STEER`), updated.
        wheel_dv: the hand wheel's velocity increment du of the step [rad/s].
        dt: the step [s].
    """
    st[_S.omega] += st[_S.c0] + st[_S.c1] * wheel_dv
    st[_S.theta] += dt * st[_S.omega]


@njit(cache=True, inline="always")
def eps_energy(params: np.ndarray, offset: int, st: np.ndarray, delta: float) -> float:
    """Energy stored in the EPS but the hand wheel's [J]: the torsion bar's spring and the
    lower column's kinetic energy, 0.5 K (delta - theta)^2 + 0.5 J_l omega^2.

    Args:
        params: a vector holding the :data:`EPS` layout from ``offset``.
        offset: where the EPS parameters start.
        st: the steering vector (:data:`STEER`).
        delta: hand-wheel angle [rad].
    """
    tw = delta - st[_S.theta]
    om = st[_S.omega]
    return (
        0.5 * params[offset + _E.stiffness_nm_per_rad] * tw * tw
        + 0.5 * params[offset + _E.lower_inertia_kgm2] * om * om
    )


#: Step of the finite difference giving the front force's slope in the pinion angle [rad].
#: Exact for the linear tyre; 1 mrad of hand wheel is 0.06 mrad of road wheel.
ALIGNING_STEP_RAD = 1.0e-3


@njit(cache=True, inline="always")
def brush_trail_factor(slip_angle_rad: float, sliding_slip_angle_rad: float) -> float:
    """Pneumatic trail over its zero-slip value in the brush model, (1 - s)^3 / (1 - s + s^2/3)
    with s = |tan alpha| / tan alpha_sl, 0 at and beyond full sliding [1] (BACKGROUND:
    Pacejka, Tire and Vehicle Dynamics, ch. 3, the brush model with a parabolic pressure).

    Args:
        slip_angle_rad: the tyre's slip angle [rad].
        sliding_slip_angle_rad: alpha_sl [rad].
    """
    s = abs(math.tan(slip_angle_rad)) / math.tan(sliding_slip_angle_rad)
    if s >= 1.0:
        return 0.0
    return (1.0 - s) * (1.0 - s) * (1.0 - s) / (1.0 - s + s * s / 3.0)


@njit(cache=True, inline="always")
def aligning_load(
    fy0: float,
    fy1: float,
    slip_angle_rad: float,
    inv_ratio: float,
    mechanical_trail_m: float,
    pneumatic_trail_m: float,
    sliding_slip_angle_rad: float,
) -> tuple[float, float]:
    """The tyres' self-aligning torque at the pinion and its slope in the pinion angle, the
    steering block's held load (blocks/steering.py ``EpsSteering``):
    T_sa = -(t_m + t_p f(alpha_f)) F_yf / n, the slope by a forward difference.

    Args:
        fy0: both front tyres' lateral force at the pinion angle theta_0 [N].
        fy1: that force at theta_0 + :data:`ALIGNING_STEP_RAD` [N].
        slip_angle_rad: the front slip angle at theta_0 [rad].
        inv_ratio: 1 / n, the steering ratio's inverse [1].
        mechanical_trail_m: t_m [m].
        pneumatic_trail_m: t_p at zero slip [m].
        sliding_slip_angle_rad: alpha_sl of :func:`brush_trail_factor` [rad].

    Returns:
        (T_sa at theta_0 [N m], dT_sa/dtheta [N m/rad]).
    """
    trail = mechanical_trail_m + pneumatic_trail_m * brush_trail_factor(
        slip_angle_rad, sliding_slip_angle_rad
    )
    k = -trail * inv_ratio
    return k * fy0, k * (fy1 - fy0) / ALIGNING_STEP_RAD
