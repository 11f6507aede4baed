"""Impedance validation: the fit is exact on eq. 8 data; the arms behave as the gains predict."""

from __future__ import annotations

import numpy as np
import pytest

from humads_pin.experiments.impedance import (
    ArmImpedance,
    DisturbanceParams,
    fit_impedance,
    load_validation_spec,
    nrmse,
    random_torque,
    run_mode,
)


@pytest.fixture(scope="module")
def results(validation_model, validation_table):
    from humads_pin.blocks.plant import FREE_COLUMN, ArmWheelPlant

    plant = ArmWheelPlant(validation_model, column=FREE_COLUMN)
    spec = load_validation_spec()
    return {m: run_mode(m, spec, plant=plant, table=validation_table) for m in ("relaxed", "tense")}


def test_fit_recovers_known_impedance():
    true = ArmImpedance(0.1, 1.2, 9.0)
    t, u = random_torque(DisturbanceParams(random_duration_s=20.0), 1e-3)
    fitted, vaf = fit_impedance(t, u, true.response(t, u), extra_inertia_kgm2=0.0)
    assert fitted.inertia_kgm2 == pytest.approx(0.1, rel=1e-3)
    assert fitted.damping_nms_per_rad == pytest.approx(1.2, rel=1e-3)
    assert fitted.stiffness_nm_per_rad == pytest.approx(9.0, rel=1e-3)
    assert vaf > 0.9999


def test_response_matches_analytic_step():
    """Static gain 1/K and the second-order step response of eq. 8."""
    z = ArmImpedance(0.12, 1.0, 8.0)
    t = np.arange(20000) * 1e-3
    y = z.response(t, np.ones_like(t))
    assert y[-1] == pytest.approx(1 / 8.0, rel=1e-6)
    wn = np.sqrt(8.0 / 0.12)
    zeta = z.damping_ratio
    wd = wn * np.sqrt(1 - zeta**2)
    exact = (1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t))) / 8
    assert np.abs(y - exact).max() < 2e-3 * y.max()


def test_random_torque_is_band_limited_with_requested_rms():
    d = DisturbanceParams()
    t, u = random_torque(d, 1e-3)
    assert np.sqrt(np.mean(u**2)) == pytest.approx(d.random_rms_nm)
    spec = np.abs(np.fft.rfft(u[t >= 0.5])) ** 2
    f = np.fft.rfftfreq(u[t >= 0.5].size, 1e-3)
    outside = spec[(f > 1.2 * d.random_band_hz[1])].sum() / spec.sum()
    assert outside < 0.01


def test_relaxed_k_over_b_matches_pd_gains(results):
    """Feedback-linearised PD: wheel impedance J (s^2 + K_D s + K_P), so K/B = K_P/K_D."""
    r = results["relaxed"]
    kb = r.fitted.stiffness_nm_per_rad / r.fitted.damping_nms_per_rad
    assert kb == pytest.approx(r.gains.kp_per_s2 / r.gains.kd_per_s, rel=0.15)
    assert r.fit_vaf > 0.98


def test_tense_is_stiffer_than_relaxed(results):
    assert (
        results["tense"].fitted.stiffness_nm_per_rad
        > 3 * results["relaxed"].fitted.stiffness_nm_per_rad
    )
    assert (
        results["tense"].fitted.natural_frequency_hz
        > results["relaxed"].fitted.natural_frequency_hz
    )


def test_reflected_inertia_is_anthropometric(results):
    """Both hands' tangential effective mass of 1-5 kg at a 0.19 m rim: 0.036-0.18 kg m^2."""
    assert 0.036 < results["relaxed"].fitted.inertia_kgm2 < 0.18


def test_nrmse_definition():
    x = np.sin(np.linspace(0, 10, 100))
    assert nrmse(x, x) == 0.0
    assert nrmse(2 * x, x) == pytest.approx(1.0)


def test_fit_matches_operational_space_prediction(results, validation_model, validation_table):
    """Rigid grips + feedback-linearised PD predict the wheel impedance from Pinocchio alone:
    J_refl = sum_hands r^2 t^T Lambda t (Lambda = (J M^-1 J^T)^-1, the hand's operational-space
    inertia), K = K_P J_refl, B = K_D J_refl. The fit must agree, the grips being stiff."""
    from humads_pin.blocks.plant import FREE_COLUMN, ArmWheelPlant

    plant = ArmWheelPlant(validation_model, column=FREE_COLUMN)
    plant.set_state(np.r_[validation_table.q_nominal, 0.0])
    plant.compute()
    m_inv = np.linalg.inv(plant.mass_matrix[:8, :8])
    j_refl = 0.0
    for rows in (slice(0, 3), slice(3, 6)):
        jh = plant.hand_jacobians_arm[rows]
        u = plant.rim_jacobians[rows, plant.wheel_idx]  # r t
        j_refl += u @ np.linalg.solve(jh @ m_inv @ jh.T, u)
    r = results["relaxed"]
    assert r.fitted.stiffness_nm_per_rad == pytest.approx(r.gains.kp_per_s2 * j_refl, rel=0.05)
    assert r.fitted.damping_nms_per_rad == pytest.approx(r.gains.kd_per_s * j_refl, rel=0.05)
    assert r.fitted.inertia_kgm2 == pytest.approx(j_refl, rel=0.10)


def test_compiled_hold_matches_the_reference(validation_model, validation_table):
    """The validation's hold runs on the compiled core by default: same response to 1e-9."""
    from humads_pin.blocks.controller import TENSE
    from humads_pin.blocks.plant import FREE_COLUMN, ArmWheelPlant
    from humads_pin.experiments.impedance import simulate_hold

    rng = np.random.default_rng(11)
    torque = np.convolve(rng.normal(size=3000), np.ones(50) / 50, mode="same")
    plant = ArmWheelPlant(validation_model, column=FREE_COLUMN)
    fast = simulate_hold(plant, validation_table, TENSE, torque)
    ref = simulate_hold(plant, validation_table, TENSE, torque, engine="reference")
    for key in ("angle_rad", "rate_radps", "hand_force_right_world_n", "joint_torque_nm"):
        np.testing.assert_allclose(getattr(fast, key), getattr(ref, key), rtol=0, atol=1e-9)
