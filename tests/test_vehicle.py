"""Vehicle dynamics against Abe's closed-form results and analytic coast-down."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from humads_pin.blocks.vehicle import (
    CAMRY_2004,
    G_MPS2,
    STATE_NAMES,
    Vehicle,
    VehicleParams,
    cruise_pedal_pct,
    pedal_force_n,
    resistance_force_n,
    stability_factor,
    state_space,
    steady_state_yaw_rate_gain,
    understeer_gradient,
)
from humads_pin.core.errors import InputError, SimulationError

P = VehicleParams()


def steady_state(speed: float, delta_sw: float, t_end: float = 5.0, dt: float = 0.002) -> Vehicle:
    """Hold speed with the cruise pedal and integrate a steering step to steady state."""
    veh = Vehicle(P, speed_mps=speed)
    pedal = cruise_pedal_pct(P, speed)
    for _ in range(round(t_end / dt)):
        veh.step(dt, delta_sw, pedal)
    return veh


def test_state_order_documented():
    assert STATE_NAMES == ("x_m", "y_m", "psi_rad", "beta_rad", "yaw_rate_radps", "speed_mps")
    veh = Vehicle(
        P, speed_mps=12.0, x_m=1.0, y_m=2.0, psi_rad=0.1, beta_rad=0.01, yaw_rate_radps=0.2
    )
    assert veh.state.tolist() == [1.0, 2.0, 0.1, 0.01, 0.2, 12.0]


def test_stability_factor_abe_car():
    # Hand calculation: A = -1500 (1.1*55e3 - 1.6*60e3) / (2 * 2.7^2 * 55e3 * 60e3).
    assert stability_factor(P) == pytest.approx(
        1500 * 35_500 / (2 * 2.7**2 * 55e3 * 60e3), rel=1e-12
    )
    assert stability_factor(P) > 0  # the Abe car understeers


@pytest.mark.parametrize("speed", [5.0, 11.0, 20.0, 30.0])
def test_steady_state_yaw_rate_matches_analytic_gain(speed):
    delta_sw = 0.3
    veh = steady_state(speed, delta_sw)
    gain = steady_state_yaw_rate_gain(P, speed)
    assert veh.yaw_rate_radps == pytest.approx(gain * delta_sw / P.steering_ratio, rel=1e-3)
    assert veh.speed_mps == pytest.approx(speed, rel=1e-9)


def test_understeer_gradient_from_simulation():
    # SAE definition: delta_f = l / R + K a_y, with R = V / r and a_y = V r in steady state.
    ay, excess = [], []
    for speed in (10.0, 18.0, 26.0):
        for delta_sw in (0.1, 0.25, 0.4):
            veh = steady_state(speed, delta_sw)
            r, v = veh.yaw_rate_radps, veh.speed_mps
            ay.append(v * r)
            excess.append(delta_sw / P.steering_ratio - P.wheelbase_m * r / v)
    slope = np.polyfit(ay, excess, 1)[0]
    assert slope == pytest.approx(understeer_gradient(P), rel=1e-3)


@pytest.mark.parametrize("speed", [3.0, 10.0, 25.0, 50.0])
def test_state_space_eigenvalues_match_abe_characteristic_equation(speed):
    m, iz, lf, lr = P.mass_kg, P.yaw_inertia_kgm2, P.lf_m, P.lr_m
    kf, kr, wb = (
        P.cornering_stiffness_front_n_per_rad,
        P.cornering_stiffness_rear_n_per_rad,
        P.wheelbase_m,
    )
    # Abe: s^2 + 2 [m (lf^2 Kf + lr^2 Kr) + I (Kf + Kr)] / (m I V) s
    #      + 4 Kf Kr l^2 (1 + A V^2) / (m I V^2) = 0
    a1 = 2 * (m * (lf**2 * kf + lr**2 * kr) + iz * (kf + kr)) / (m * iz * speed)
    a0 = 4 * kf * kr * wb**2 * (1 + stability_factor(P) * speed**2) / (m * iz * speed**2)
    a, b, c, d = state_space(P, speed)
    assert a.shape == (2, 2) and b.shape == (2, 1) and c.shape == (2, 2) and d.shape == (2, 1)
    eig = np.sort_complex(np.linalg.eigvals(a))
    assert np.allclose(eig, np.sort_complex(np.roots([1.0, a1, a0])), rtol=1e-9)
    # DC gain of r equals the steady-state yaw-rate gain.
    dc = -(c @ np.linalg.solve(a, b))[1, 0]
    assert dc == pytest.approx(steady_state_yaw_rate_gain(P, speed), rel=1e-10)


def test_coast_down_matches_analytic_solution():
    # m V' = -(a + b V^2)  =>  V = sqrt(a/b) tan(th0 - k t), x = (m/b) ln(cos(th0 - k t) / cos th0).
    a = P.rolling_resistance_coeff * P.mass_kg * G_MPS2
    b = 0.5 * P.air_density_kg_per_m3 * P.drag_area_m2
    v0, t_end, dt = 30.0, 20.0, 0.01
    th0, k = math.atan(v0 * math.sqrt(b / a)), math.sqrt(a * b) / P.mass_kg
    veh = Vehicle(P, speed_mps=v0)
    for _ in range(round(t_end / dt)):
        veh.step(dt, 0.0, 0.0)
    assert veh.t_s == pytest.approx(t_end)
    assert veh.speed_mps == pytest.approx(math.sqrt(a / b) * math.tan(th0 - k * t_end), rel=1e-9)
    assert veh.x_m == pytest.approx(
        P.mass_kg / b * math.log(math.cos(th0 - k * t_end) / math.cos(th0)), rel=1e-9
    )
    assert veh.y_m == 0.0 and veh.psi_rad == 0.0


def test_pedal_map_limits():
    m = P.mass_kg
    assert pedal_force_n(P, 0.0) == 0.0
    assert pedal_force_n(P, 100.0) == pytest.approx(m * P.max_drive_accel_mps2)
    assert pedal_force_n(P, -100.0) == pytest.approx(-m * P.max_brake_accel_mps2)
    assert pedal_force_n(P, 250.0) == pedal_force_n(P, 100.0)  # saturates
    assert pedal_force_n(P, -250.0) == pedal_force_n(P, -100.0)
    assert pedal_force_n(P, 50.0) == pytest.approx(0.5 * m * P.max_drive_accel_mps2)
    grid = np.linspace(-120, 120, 97)
    assert np.all(np.diff([pedal_force_n(P, p) for p in grid]) >= 0)  # monotone
    assert pedal_force_n(P, cruise_pedal_pct(P, 20.0)) == pytest.approx(resistance_force_n(P, 20.0))


@pytest.mark.parametrize(
    "name, value",
    [
        ("mass_kg", -1.0),
        ("yaw_inertia_kgm2", 0.0),
        ("lf_m", float("nan")),
        ("lr_m", float("inf")),
        ("cornering_stiffness_front_n_per_rad", -5.0),
        ("steering_ratio", 0.0),
        ("max_brake_accel_mps2", -8.0),
        ("rolling_resistance_coeff", -0.01),
        ("drag_area_m2", float("nan")),
    ],
)
def test_bad_parameters_raise_input_error(name, value):
    with pytest.raises(InputError, match=name) as err:
        VehicleParams(**{name: value})
    assert repr(value) in str(err.value) and "allowed" in str(err.value)


def test_zero_resistance_allowed_and_camry_valid():
    VehicleParams(rolling_resistance_coeff=0.0, air_density_kg_per_m3=0.0, drag_area_m2=0.0)
    assert CAMRY_2004.wheelbase_m == pytest.approx(2.72)
    assert stability_factor(CAMRY_2004) > 0


def test_guards_raise_simulation_error():
    veh = Vehicle(P, speed_mps=3.0)
    with pytest.raises(SimulationError, match="speed"):
        for _ in range(1000):
            veh.step(0.001, 0.0, -100.0)  # full brake from 3 m/s stops in 0.375 s
    assert 0.3 < veh.t_s < 0.4
    with pytest.raises(SimulationError, match="non-finite"):
        Vehicle(P, speed_mps=10.0).step(0.001, float("nan"), 0.0)
    with pytest.raises(SimulationError, match="too large"):
        Vehicle(P, speed_mps=1.0).step(0.05, 0.0, 0.0)
    with pytest.raises(InputError, match="speed_mps"):
        Vehicle(P, speed_mps=0.2)


def test_rk4_converges_at_fourth_order():
    state0 = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 15.0])
    delta_sw, pedal, t_end = 0.8, 30.0, 2.0
    veh = Vehicle(P, speed_mps=15.0)
    ref = solve_ivp(
        lambda t, s: veh.derivatives(s, delta_sw, pedal),
        (0.0, t_end),
        state0,
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
    ).y[:, -1]
    errors = []
    for dt in (0.04, 0.02, 0.01):
        v = Vehicle(P, speed_mps=15.0)
        for _ in range(round(t_end / dt)):
            v.step(dt, delta_sw, pedal)
        errors.append(np.max(np.abs(v.state - ref)))
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(12.0 < q < 20.0 for q in ratios), (errors, ratios)  # 2^4 = 16 for a 4th-order method
