"""Motion controller: eq. 3-6 against Pinocchio's own forward dynamics."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from humads_pin.blocks.controller import DRIVER_MODES, RELAXED, TENSE, MotionController, driver_mode
from humads_pin.blocks.plant import ArmWheelPlant
from humads_pin.core.errors import InputError


def test_feedback_linearisation_identity(driver_model, posture_table):
    """ABA of (tau + grip forces) = a_q + M^-1 J^T F: eq. 3 cancels everything but the grips."""
    plant = ArmWheelPlant(driver_model)
    rng = np.random.default_rng(3)
    n = plant.n_arm
    for gains in (RELAXED, TENSE):
        q = np.r_[posture_table.q_nominal + 0.05 * rng.normal(size=n), 0.1]
        v = rng.normal(size=plant.nv)
        plant.set_state(q, v)
        plant.compute()
        ctrl = MotionController(gains, plant.n_arm)
        tau = ctrl.torque(plant.terms, posture_table.q_nominal, np.zeros(n), np.zeros(n), 0.0)
        full = np.r_[tau, plant.column_torque_nm] + plant.grip_gen_force
        acc = pin.aba(driver_model, driver_model.createData(), q, v, full)
        expected = ctrl.a_q + np.linalg.solve(plant.mass_matrix[:n, :n], plant.grip_gen_force[:n])
        np.testing.assert_allclose(acc[:n], expected, atol=1e-8)


def test_desired_rim_force_pushes_towards_reference(driver_model, posture_table):
    plant = ArmWheelPlant(driver_model)
    plant.set_state(np.r_[posture_table.q_nominal, 0.1])
    plant.compute()
    ctrl = MotionController(TENSE, plant.n_arm)
    ctrl.torque(plant.terms, posture_table.q_nominal, np.zeros(8), np.zeros(8), 0.0)
    for h in range(2):
        fd = ctrl.rim_force_desired_world(plant.terms)[h]
        t = plant.gs.rim_tangent_world[h]
        assert float(fd @ t) == pytest.approx(-TENSE.kgs_n_per_rad * 0.1)


@pytest.mark.parametrize("gains", [RELAXED, TENSE])
def test_driver_turns_free_wheel_to_the_reference(validation_model, validation_table, gains):
    """Closed loop on the free validation wheel: with q_d planned for delta_r = 0.1 rad the
    driver turns the wheel there; the hands first push it (T_hm > 0), later brake it."""
    from humads_pin.blocks.plant import FREE_COLUMN

    plant = ArmWheelPlant(validation_model, column=FREE_COLUMN)
    plant.set_state(np.r_[validation_table.q_nominal, 0.0])
    ctrl = MotionController(gains, plant.n_arm)
    q_d, v_d, a_d = validation_table.desired(0.1, 0.0, 0.0)
    t_hm = []
    for _ in range(4000):  # 4 s
        plant.compute()
        t_hm.append(plant.hand_torque_on_wheel_nm)
        plant.advance(ctrl.torque(plant.terms, q_d, v_d, a_d, 0.1))
    assert plant.q[-1] == pytest.approx(0.1, abs=0.005)
    assert min(t_hm[1:30]) > 0.0  # the first 30 ms: accelerating the wheel towards +0.1 rad


def test_tense_force_loop_pulls_towards_the_reference(validation_model, validation_table):
    """Posture held at zero, reference at 0.1 rad: only the force loop (eq. 6) wants to turn,
    so the tense wheel settles strictly between; the relaxed wheel does not move."""
    from humads_pin.blocks.plant import FREE_COLUMN

    final = {}
    for gains in (RELAXED, TENSE):
        plant = ArmWheelPlant(validation_model, column=FREE_COLUMN)
        plant.set_state(np.r_[validation_table.q_nominal, 0.0])
        ctrl = MotionController(gains, plant.n_arm)
        zero = np.zeros(8)
        for _ in range(3000):
            plant.compute()
            plant.advance(ctrl.torque(plant.terms, validation_table.q_nominal, zero, zero, 0.1))
        final[gains.name] = plant.q[-1]
    assert abs(final["relaxed"]) < 1e-6
    assert 0.005 < final["tense"] < 0.1


def test_relaxed_has_no_force_feedback():
    assert RELAXED.kf == 0 and RELAXED.kgs_n_per_rad == 0  # PAPER Table I


def test_mode_registry():
    assert set(DRIVER_MODES) == {"tense", "relaxed"}
    with pytest.raises(InputError, match="allowed values are tense, relaxed"):
        driver_mode("sleepy")
