"""Driving task reasoning: transport delay, eqs. 1 and 2, closed loops with the vehicle."""

from __future__ import annotations

import math

import numpy as np
import pytest

from humads_pin.blocks.reasoning import (
    ADS_CONFLICT_II_PARAMS,
    DelayLine,
    ReasoningParams,
    TaskReasoning,
)
from humads_pin.blocks.reference import synthetic_overtake
from humads_pin.blocks.vehicle import Vehicle, VehicleParams, cruise_pedal_pct
from humads_pin.core.errors import InputError, SimulationError

P = ReasoningParams()


def fill(line: DelayLine, f, dt: float, n: int) -> float:
    """Push f(k dt) for k = 0..n-1; return the time of the newest sample."""
    for k in range(n):
        line.push(f(k * dt))
    return (n - 1) * dt


# --- DelayLine ---


@pytest.mark.parametrize("delay", [0.1, 0.25, 0.1234, 0.0037, 0.0])
def test_delay_line_delays_ramp_exactly(delay):
    dt = 0.01
    line = DelayLine(dt, 0.3)
    t = fill(line, lambda s: 2.0 * s + 1.0, dt, 200)
    # Linear interpolation reproduces a ramp exactly.
    assert line.delayed(delay) == pytest.approx(2.0 * (t - delay) + 1.0, abs=1e-12)


@pytest.mark.parametrize("delay", [0.1, 0.1234])
def test_delay_line_delays_sine(delay):
    dt, w = 0.001, 2 * math.pi * 1.5
    line = DelayLine(dt, 0.2)
    t = fill(line, lambda s: math.sin(w * s), dt, 3000)
    # Linear interpolation error is at most dt^2 w^2 / 8 between samples, zero on them.
    assert abs(line.delayed(delay) - math.sin(w * (t - delay))) <= dt**2 * w**2 / 8 + 1e-12


def test_delay_is_transport_not_lag():
    dt, tau = 0.001, 0.1
    line = DelayLine(dt, tau)
    out = []
    for k in range(1000):
        line.push(1.0 if k >= 300 else 0.0)  # step at 0.3 s
        out.append(line.delayed(tau))
    out = np.array(out)
    # The step comes out unchanged, exactly 0.1 s later (a lag would smear it).
    assert np.all(out[:400] == 0.0) and np.all(out[400:] == 1.0)


def test_initial_value_before_history():
    line = DelayLine(0.01, 0.5, initial_value=-3.0)
    line.push(7.0)
    assert line.delayed(0.3) == -3.0 and line.delayed(0.0) == 7.0
    backfilled = DelayLine(0.01, 0.5)
    backfilled.push(7.0)
    assert backfilled.delayed(0.5) == 7.0  # default: the first sample is taken as the past
    with pytest.raises(SimulationError):
        DelayLine(0.01, 0.5).delayed(0.1)


def test_delayed_derivatives_of_sine_and_quadratic():
    dt, w, delay, hw = 0.001, 2 * math.pi * 0.8, 0.1, 0.02
    line = DelayLine(dt, 2 * delay)
    t = fill(line, lambda s: math.sin(w * s), dt, 2000)
    v, d1, d2 = line.delayed_derivatives(delay, hw)
    ts = t - delay
    assert v == pytest.approx(math.sin(w * ts), abs=1e-12)
    # Central-difference truncation bounds: |f'''| hw^2 / 6 and |f''''| hw^2 / 12.
    assert d1 == pytest.approx(w * math.cos(w * ts), abs=w**3 * hw**2 / 6 * 1.01)
    assert d2 == pytest.approx(-w * w * math.sin(w * ts), abs=w**4 * hw**2 / 12 * 1.01)
    quad = DelayLine(dt, 0.3)
    t = fill(quad, lambda s: 3.0 * s * s - s + 2.0, dt, 1000)
    v, d1, d2 = quad.delayed_derivatives(0.15, 0.05)  # whole samples: exact for a quadratic
    ts = t - 0.15
    assert (v, d1, d2) == pytest.approx((3 * ts * ts - ts + 2, 6 * ts - 1, 6.0), rel=1e-9)


def test_delayed_derivatives_non_multiple_delay():
    dt, w = 0.001, 2 * math.pi * 0.5
    line = DelayLine(dt, 0.3)
    t = fill(line, lambda s: math.cos(w * s), dt, 2000)
    hw = 0.0456
    _, d1, d2 = line.delayed_derivatives(0.1234, hw)
    ts = t - 0.1234
    # Truncation bound plus the linear-interpolation error (<= dt^2 w^2 / 8 per sample) amplified by
    # the stencil.
    interp = dt**2 * w**2 / 8
    assert d1 == pytest.approx(-w * math.sin(w * ts), abs=w**3 * hw**2 / 6 + interp / hw)
    assert d2 == pytest.approx(
        -w * w * math.cos(w * ts), abs=w**4 * hw**2 / 12 + 4 * interp / hw**2
    )


def test_delay_line_range_errors():
    line = DelayLine(0.01, 0.2)
    line.push(0.0)
    with pytest.raises(InputError, match="delay_s"):
        line.delayed(0.25)
    with pytest.raises(InputError, match="half_width_s"):
        line.delayed_derivatives(0.05, 0.06)  # would need a future sample
    with pytest.raises(InputError, match="history_s"):
        line.delayed_derivatives(0.15, 0.1)


# --- ReasoningParams and the two laws ---


def test_params_are_table_ii():
    assert (
        P.headway_time_s,
        P.headway_gain_pct_per_m,
        P.velocity_gain_pct_per_mps,
        P.pedal_delay_s,
        P.steering_gain_rad_per_m,
        P.gaze_time_s,
        P.steering_delay_s,
    ) == (0.5, 20.0, 20.0, 0.4, 1.0, 0.5, 0.1)
    assert (
        ADS_CONFLICT_II_PARAMS.steering_gain_rad_per_m,
        ADS_CONFLICT_II_PARAMS.steering_delay_s,
    ) == (1.5, 0.05)


@pytest.mark.parametrize(
    "name, value",
    [
        ("pedal_delay_s", -0.1),
        ("gaze_time_s", float("nan")),
        ("steering_gain_rad_per_m", float("inf")),
    ],
)
def test_bad_params(name, value):
    with pytest.raises(InputError, match=name):
        ReasoningParams(**{name: value})


def run_open_loop(reasoning: TaskReasoning, n: int, state_of_t):
    out = []
    for k in range(n):
        t = k * reasoning.dt_s
        out.append(reasoning.update(t, *state_of_t(t)))
    return np.array(out)


def test_lateral_law_constant_offset_after_delay():
    dt, v, offset, t_on = 0.001, 15.0, 0.4, 0.5
    tr = TaskReasoning(P, dt, lambda t: 0.0, lambda t: v * t, lambda t: v)
    out = run_open_loop(
        tr, 1000, lambda t: (v * t, offset if t >= t_on - 1e-9 else 0.0, 0.0, 0.0, v)
    )
    steer = out[:, 1]
    k_on = round((t_on + P.steering_delay_s) / dt)
    assert np.all(steer[:k_on] == 0.0)
    assert steer[k_on:] == pytest.approx(-P.steering_gain_rad_per_m * offset, abs=1e-15)


def test_forward_gaze_uses_heading_and_preview():
    # On the path but heading 0.02 rad left: y* = T_p V psi = 0.15 m; the path is 0.1 m left at
    # t + T_p, so the driver steers right by h * 0.05 m.
    v = 15.0
    tr = TaskReasoning(P, 0.01, lambda t: 0.1 if t >= 0.5 else 0.0, lambda t: v * t, lambda t: v)
    out = tr.update(0.0, 0.0, 0.0, 0.02, 0.0, v)
    assert out.delta_sw_r_rad == pytest.approx(1.0 * (0.1 - 0.5 * 15.0 * 0.02))


@pytest.mark.parametrize(
    "dx, dv, expected",
    [
        (-1.0, 0.0, 20.0),  # 1 m behind the reference at its speed: H_D * 1 m
        (0.0, -0.5, 15.0),  # 0.5 m/s slow: H_D * T_hw * 0.5 + H_V * 0.5 = 5 + 10
        (0.5, 0.25, -17.5),  # ahead and fast: -(H_D (0.5 + 0.5 * 0.25) + H_V 0.25) = -(12.5 + 5)
        (10.0, 0.0, -100.0),  # 10 m ahead: -200 % clipped
        (-10.0, 0.0, 100.0),
    ],
)
def test_pedal_law_hand_cases(dx, dv, expected):
    dt, v_ref = 0.01, 15.0
    tr = TaskReasoning(P, dt, lambda t: 0.0, lambda t: v_ref * t, lambda t: v_ref)
    t_on = 1.0  # deviation appears at 1 s, the pedal must answer at 1.4 s
    out = run_open_loop(
        tr,
        300,
        lambda t: (
            v_ref * t + (dx if t >= t_on - 1e-9 else 0.0),
            0.0,
            0.0,
            0.0,
            v_ref + (dv if t >= t_on - 1e-9 else 0.0),
        ),
    )
    k_on = round((t_on + P.pedal_delay_s) / dt)
    assert np.all(out[:k_on, 0] == 0.0)
    assert out[k_on:, 0] == pytest.approx(expected, abs=1e-9)


def test_steering_reference_derivatives():
    dt, v, w = 0.001, 12.0, 2 * math.pi * 0.3
    tr = TaskReasoning(P, dt, lambda t: math.sin(w * t), lambda t: v * t, lambda t: v)
    run_open_loop(tr, 2000, lambda t: (v * t, 0.0, 0.0, 0.0, v))
    t = 1999 * dt
    # Car held on y = 0, psi = 0: delta_sw^r(t) = h sin(w (t - tau_sw + T_p)).
    ts = t - P.steering_delay_s + P.gaze_time_s
    hw = 0.05
    d0, d1, d2 = tr.steering_reference_derivatives(hw)
    assert d0 == pytest.approx(math.sin(w * ts), abs=1e-12)
    assert d1 == pytest.approx(w * math.cos(w * ts), abs=w**3 * hw**2 / 6 * 1.01)
    assert d2 == pytest.approx(-w * w * math.sin(w * ts), abs=w**4 * hw**2 / 12 * 1.01)
    with pytest.raises(InputError, match="half_width_s"):
        tr.steering_reference_derivatives(0.2)


def test_update_must_follow_fixed_step():
    tr = TaskReasoning(P, 0.001, lambda t: 0.0, lambda t: 10 * t, lambda t: 10.0)
    tr.update(0.0, 0.0, 0.0, 0.0, 0.0, 10.0)
    with pytest.raises(SimulationError, match="every dt_s"):
        tr.update(0.003, 0.0, 0.0, 0.0, 0.0, 10.0)


# --- closed loop with the vehicle ---


def closed_loop(reasoning: TaskReasoning, veh: Vehicle, t0: float, t_end: float):
    dt = reasoning.dt_s
    log = []
    for k in range(round((t_end - t0) / dt)):
        t = t0 + k * dt
        out = reasoning.update(t, veh.x_m, veh.y_m, veh.psi_rad, veh.beta_rad, veh.speed_mps)
        veh.step(dt, out.delta_sw_r_rad, out.pedal_pct)
        log.append((t + dt, veh.x_m, veh.y_m, veh.speed_mps, veh.yaw_rate_radps, out.pedal_pct))
    return np.array(log).T


def test_car_following_converges_to_reference_speed():
    vp, v_ref, dt = VehicleParams(), 15.0, 0.01
    tr = TaskReasoning(P, dt, lambda t: 0.0, lambda t: v_ref * t, lambda t: v_ref)
    t, x, _, v, _, pedal = closed_loop(tr, Vehicle(vp, speed_mps=12.0), 0.0, 60.0)
    p_ss = cruise_pedal_pct(vp, v_ref)
    assert abs(v[-1] - v_ref) < 1e-3
    assert pedal[-1] == pytest.approx(p_ss, rel=1e-3)
    # Eq. 1 at steady state (V = V_ref): H_D (x_ref - x) = p_ss, no headway term left.
    assert v_ref * t[-1] - x[-1] == pytest.approx(p_ss / P.headway_gain_pct_per_m, rel=1e-2)
    assert v.max() < v_ref + 1.5  # overshoot stays under half the initial 3 m/s deficit


@pytest.mark.parametrize("speed", [11.1, 15.3, 25.0])
def test_forward_gaze_settles_on_lane_offset(speed):
    offset, dt = 0.5, 0.005
    tr = TaskReasoning(P, dt, lambda t: offset, lambda t: speed * t, lambda t: speed)
    t, _, y, _, _, _ = closed_loop(tr, Vehicle(VehicleParams(), speed_mps=speed), 0.0, 20.0)
    outside = np.abs(y - offset) > 0.05
    # Within 5 cm of the new lane position within 10 s, and stays there.
    assert t[outside].max() < 10.0
    assert np.max(y) - offset < 0.5 * offset  # overshoot below half the step
    assert abs(y[-1] - offset) < 1e-3


def test_overtake_tracking_is_bounded():
    ref, dt = synthetic_overtake(), 0.005
    tr = TaskReasoning(P, dt, ref.lateral, ref.position, ref.speed)
    veh = Vehicle(VehicleParams(), speed_mps=ref.speed(13.0), x_m=ref.position(13.0))
    t, _, y, v, r, _ = closed_loop(tr, veh, 13.0, 35.0)
    window = t >= 15.0
    lat_err = np.abs(y - ref.lateral(t))[window]
    # Paper: peak lateral errors 0.25-0.35 m for the driver models; the bare reasoning layer must
    # stay well inside the lane (half a lane width 1.75 m) and far from instability.
    assert lat_err.max() < 0.5
    assert np.abs(v - ref.speed(t))[window].max() < 1.0
    assert np.abs(r).max() < 0.3  # rad/s: a gentle manoeuvre at ~15 m/s
    assert np.abs(y[t >= 34.0]).max() < 0.1  # back in the original lane


def test_non_finite_reference_is_not_clipped_silently():
    tr = TaskReasoning(P, 0.001, lambda t: 0.0, lambda t: math.nan, lambda t: 10.0)
    with pytest.raises(SimulationError, match="non-finite"):
        tr.update(0.0, 0.0, 0.0, 0.0, 0.0, 10.0)


def test_conflict_ii_ads_tracks_tighter_than_driver():
    # Paper: h = 1.5, tau_sw = 0.05 makes the ADS "more sensitive to track the desired trajectory".
    ref, dt = synthetic_overtake(), 0.005
    errors = []
    for params in (P, ADS_CONFLICT_II_PARAMS):
        tr = TaskReasoning(params, dt, ref.lateral, ref.position, ref.speed)
        veh = Vehicle(VehicleParams(), speed_mps=ref.speed(13.0), x_m=ref.position(13.0))
        t, _, y, _, _, _ = closed_loop(tr, veh, 13.0, 35.0)
        errors.append(np.abs(y - ref.lateral(t))[t >= 15.0].max())
    assert errors[1] < errors[0]
