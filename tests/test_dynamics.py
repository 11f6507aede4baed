"""Arm-wheel plant: Pinocchio identities, grip forces by finite differences, energy, convergence."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from humads_pin.blocks.plant import (
    ArmWheelPlant,
    ColumnParams,
    GripParams,
    check_dt,
)
from humads_pin.core.errors import InputError

RNG = np.random.default_rng(7)


def _random_state(model):
    # Every joint is revolute with one coordinate: a uniform draw is a valid configuration, and
    # a seeded one (pin.randomConfiguration draws from an unseeded C++ generator).
    q = RNG.uniform(-0.8, 0.8, model.nq)
    return q, RNG.normal(size=model.nv), RNG.normal(size=model.nv)


def test_rnea_equals_crba_plus_nle(driver_model):
    data = driver_model.createData()
    for _ in range(5):
        q, v, a = _random_state(driver_model)
        tau = pin.rnea(driver_model, data, q, v, a)
        m = pin.crba(driver_model, data, q)
        m = np.triu(m) + np.triu(m, 1).T
        nle = pin.nonLinearEffects(driver_model, data, q, v)
        np.testing.assert_allclose(tau, m @ a + nle, atol=1e-10)
        np.testing.assert_allclose(pin.aba(driver_model, data, q, v, tau), a, atol=1e-9)


def test_plant_terms_match_compute_all_terms(driver_model):
    """The plant's CRBA + NLE + Jacobian passes agree with Pinocchio's computeAllTerms."""
    plant = ArmWheelPlant(driver_model)
    q, v, _ = _random_state(driver_model)
    plant.set_state(q, v)
    plant.compute()
    data = driver_model.createData()
    pin.computeAllTerms(driver_model, data, q, v)
    m = data.M
    np.testing.assert_allclose(plant.mass_matrix, np.triu(m) + np.triu(m, 1).T, atol=1e-12)
    np.testing.assert_allclose(plant.nle, data.nle, atol=1e-12)
    fid = driver_model.getFrameId("r_hand_grip")
    pin.updateFramePlacements(driver_model, data)
    j = pin.getFrameJacobian(driver_model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    np.testing.assert_allclose(plant.hand_jacobians[:3], j, atol=1e-12)
    # Arms and wheel are separate chains: no inertial coupling in joint space.
    np.testing.assert_allclose(plant.mass_matrix[:-1, -1], 0.0, atol=1e-14)


def test_grip_force_is_minus_gradient_of_spring_energy(driver_model):
    plant = ArmWheelPlant(driver_model)
    q, _, _ = _random_state(driver_model)
    plant.set_state(q)
    plant.compute()
    f = plant.grip_gen_force.copy()
    eps = 1e-6
    grad = np.zeros_like(q)
    for i in range(q.size):
        for s in (1, -1):
            qq = q.copy()
            qq[i] += s * eps
            plant.set_state(qq)
            grad[i] += s * plant.energy_j()["grip"] / (2 * eps)
    np.testing.assert_allclose(f, -grad, rtol=1e-6, atol=1e-6)


def test_column_torque_sensor_is_the_wheel_share_of_grip_forces(driver_model):
    plant = ArmWheelPlant(driver_model)
    q, v, _ = _random_state(driver_model)
    plant.set_state(q, v)
    plant.compute()
    assert plant.hand_torque_on_wheel_nm == pytest.approx(plant.grip_gen_force[-1], rel=1e-12)
    col = plant.column
    assert plant.column_torque_nm == pytest.approx(
        -(col.stiffness_nm_per_rad * q[-1] + col.damping_nms_per_rad * v[-1])
    )


def _passive_energy_error(model, q0, dt, duration=4.0):
    """|E(t) - E(0)| worst over each half of the run, and the largest kinetic energy reached."""
    plant = ArmWheelPlant(
        model, grip=GripParams(5000.0, 0.0), column=ColumnParams(7.5, 0.0), dt_s=dt
    )
    plant.set_state(q0)
    e0 = plant.energy_j()["total"]
    worst = [0.0, 0.0]
    ke_max = 0.0
    zero = np.zeros(plant.n_arm)
    n = round(duration / dt)
    for i in range(n):
        plant.compute()
        plant.advance(zero)
        if i % 5 == 0:
            e = plant.energy_j()
            half = 2 * i // n
            worst[half] = max(worst[half], abs(e["total"] - e0))
            ke_max = max(ke_max, e["kinetic"])
    return worst, ke_max


def test_passive_energy_conserved_and_converges(driver_model, posture_table):
    """Controller off, no damping: the arms fall onto the springs; semi-implicit Euler keeps the
    energy error small and O(dt). With M(q) configuration-dependent it also drifts slowly at
    first order (about +0.16 mJ/s at 1 ms, benchmarks/energy_drift.py), far below the
    oscillating error over these 4 s, hence the loose no-growth check.

    Start with the wheel turned 0.05 rad (grip springs stretched ~1 cm) and the arms unsupported,
    so gravity, spring and kinetic energy all exchange (~0.6 J set in motion).
    """
    q0 = np.r_[posture_table.q_nominal, 0.05]
    (first, second), ke_max = _passive_energy_error(driver_model, q0, 1e-3)
    assert ke_max > 0.3  # energy really is set in motion [J]
    # Stated tolerance at 1 ms: 7 % of the kinetic energy reached (the stiff, undamped grip
    # mode at omega dt = 0.12 dominates the error), and no growth over the second half.
    assert max(first, second) < 0.07 * ke_max
    assert second < 1.5 * first
    (f4, s4), _ = _passive_energy_error(driver_model, q0, 2.5e-4)
    assert max(f4, s4) < 0.5 * max(first, second)  # first order: ~4x smaller expected


def test_gravity_compensation_holds_still(driver_model, posture_table):
    plant = ArmWheelPlant(driver_model)
    q0 = np.r_[posture_table.q_nominal, 0.0]
    plant.set_state(q0)
    for _ in range(2000):
        plant.compute()
        plant.advance(plant.nle[: plant.n_arm])
    assert np.abs(plant.q - q0).max() < 1e-6
    assert np.abs(plant.gs.force_on_hand_world).max() < 0.05


def _pulse_angle(model, table, dt):
    plant = ArmWheelPlant(model, dt_s=dt)
    plant.set_state(np.r_[table.q_nominal, 0.0])
    for i in range(round(0.6 / dt)):
        plant.compute()
        plant.advance(plant.nle[: plant.n_arm], 2.0 if i * dt < 0.2 else 0.0)
    return plant.q[-1]


def test_step_convergence(driver_model, posture_table):
    """Halving dt halves the error of the driven, damped system (first order)."""
    ref = _pulse_angle(driver_model, posture_table, 1.25e-4)
    e = [abs(_pulse_angle(driver_model, posture_table, dt) - ref) for dt in (2e-3, 1e-3, 5e-4)]
    assert e[0] > e[1] > e[2]
    assert 1.4 < e[0] / e[1] < 3.0


@pytest.mark.parametrize("bad", [0.0, -1e-3, float("nan"), 1.0])
def test_bad_dt_rejected(bad):
    with pytest.raises(InputError, match="dt="):
        check_dt(bad)


def test_bad_grip_rejected():
    with pytest.raises(InputError, match="stiffness"):
        GripParams(-5.0, 100.0)


def test_divergence_stops_with_time_and_signal(validation_model, validation_table):
    """An explicit grip on the almost massless wheel at 1 ms is unstable (damping rate ~7000 1/s):
    the run must stop with an error naming the time and the joint, not write garbage."""
    from humads_pin.blocks.plant import FREE_COLUMN
    from humads_pin.core.errors import SimulationError

    plant = ArmWheelPlant(validation_model, column=FREE_COLUMN, grip_scheme="explicit")
    plant.set_state(np.r_[validation_table.q_nominal, 0.01])
    with pytest.raises(SimulationError, match=r"diverged at t=0\.\d+ s: joint \w+ velocity"):
        for _ in range(2000):
            plant.compute()
            plant.advance(plant.nle[: plant.n_arm])
    assert plant.t_s < 2.0
