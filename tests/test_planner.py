"""Motion planner: IK puts the hands on the rim; splines give consistent derivatives."""

from __future__ import annotations

import math

import numpy as np
import pytest

from humads_pin.blocks.planner import MarkerIK, PlannerParams
from humads_pin.blocks.plant import ArmWheelPlant


def test_grid_and_interpolated_postures_put_hands_on_rim(driver_model, posture_table):
    plant = ArmWheelPlant(driver_model)
    ik = MarkerIK(plant, PlannerParams())
    # Off-grid points (between nodes) test the interpolation, not just the IK.
    angles = np.linspace(posture_table.grid_rad[0] + 1e-3, posture_table.grid_rad[-1] - 1e-3, 157)
    worst = max(ik.hand_errors_m(np.r_[posture_table.evaluate(a)[0], a]).max() for a in angles)
    # Stated tolerance: 1 mm (a 5 N standing grip force at 5 kN/m).
    assert worst < 1e-3
    assert posture_table.max_hand_error_m < 1e-3


def test_derivatives_match_finite_differences(posture_table):
    h = 1e-6
    for a in (-1.2, -0.3, 0.0123, 0.7):
        q, dq, ddq = posture_table.evaluate(a)
        qp, dqp, _ = posture_table.evaluate(a + h)
        qm, dqm, _ = posture_table.evaluate(a - h)
        np.testing.assert_allclose(dq, (qp - qm) / (2 * h), atol=1e-6)
        np.testing.assert_allclose(ddq, (dqp - dqm) / (2 * h), atol=1e-4)


def test_chain_rule(posture_table):
    q, dq, ddq = posture_table.evaluate(0.2)
    qd, vd, ad = posture_table.desired(0.2, 0.5, -1.0)
    np.testing.assert_allclose(qd, q)
    np.testing.assert_allclose(vd, 0.5 * dq)
    np.testing.assert_allclose(ad, 0.25 * ddq - dq)


def test_mirror_symmetry(posture_table, driver_model):
    """The body is left-right symmetric: right arm at +delta = left arm at -delta."""
    plant = ArmWheelPlant(driver_model)
    names = plant.arm_joint_names
    for a in (0.0, 0.4, 1.0):
        qp, qm = posture_table.evaluate(a)[0], posture_table.evaluate(-a)[0]
        for i, n in enumerate(names):
            if n.startswith("r_"):
                j = names.index("l_" + n[2:])
                assert qp[i] == pytest.approx(qm[j], abs=1e-6)


def test_postures_within_joint_limits(driver_model, posture_table):
    lo = driver_model.lowerPositionLimit[:-1]
    hi = driver_model.upperPositionLimit[:-1]
    assert (posture_table.q_table >= lo).all() and (posture_table.q_table <= hi).all()


def test_nominal_posture_is_a_driving_posture(driver_model, posture_table):
    """Elbow included angle near 120 deg, shoulders flexed forward (ergonomics surveys)."""
    plant = ArmWheelPlant(driver_model)
    q = dict(zip(plant.arm_joint_names, posture_table.q_nominal, strict=True))
    assert 100 < 180 - math.degrees(q["r_elbow_flexion"]) < 140
    assert 15 < math.degrees(q["r_shoulder_flexion"]) < 60


def test_soft_saturation_is_smooth_and_bounded():
    """Identity inside, never beyond the limit, C2: derivatives by finite differences."""
    from humads_pin.blocks.planner import soft_saturate

    a, lim = 1.0, 1.4
    assert soft_saturate(0.5, 0.3, -0.2, a, lim) == (0.5, 0.3, -0.2)
    xs = np.linspace(-6.0, 6.0, 2001)
    ys = np.array([soft_saturate(x, 1.0, 0.0, a, lim)[0] for x in xs])
    assert np.abs(ys).max() < lim and np.all(np.diff(ys) > 0)
    h = 1e-6
    for x in (a - 1e-3, a + 1e-4, a + 0.2, -a - 0.3, 2.5):
        y, d1, d2 = soft_saturate(x, 1.0, 0.0, a, lim)  # rate 1 -> d1 = f', d2 = f''
        yp, d1p, _ = soft_saturate(x + h, 1.0, 0.0, a, lim)
        ym, d1m, _ = soft_saturate(x - h, 1.0, 0.0, a, lim)
        assert d1 == pytest.approx((yp - ym) / (2 * h), abs=1e-6)
        assert d2 == pytest.approx((d1p - d1m) / (2 * h), abs=1e-4)
    x, w, acc = a + 0.1, 0.7, -0.4
    _, d1, d2 = soft_saturate(x, 1.0, 0.0, a, lim)
    _, v, ac = soft_saturate(x, w, acc, a, lim)
    assert v == pytest.approx(d1 * w) and ac == pytest.approx(d2 * w * w + d1 * acc)


def test_plan_limits_error_and_reach(posture_table):
    """Normal references pass unchanged; far ones are planned at most error_reach ahead of the
    wheel and never beyond the absolute reach, inside the posture table."""
    a_err, lim_err = posture_table.error_reach
    assert posture_table.plan(0.3, 0.1, 0.0, 0.1, 0.05) == (0.3, 0.1, 0.0)
    d_p, _, _ = posture_table.plan(3.0, 0.0, 0.0, 0.2, 0.0)  # 170 deg ahead of the wheel
    assert a_err < d_p - 0.2 < lim_err
    d_p, _, _ = posture_table.plan(-5.0, 0.0, 0.0, -1.4, 0.0)  # beyond the absolute reach
    assert -posture_table.reach[1] < d_p < -posture_table.reach[0]
    assert posture_table.grid_rad[0] < d_p


def test_static_push_grows_up_to_the_reach(driver_model, posture_table):
    """Why the error reach is where it is: with the wheel held near zero (stiff column), a
    relaxed driver planning for delta_r pushes the rim harder as delta_r grows, past the error
    reach (60 deg) to 80 deg; a joint-space PD towards postures ~90 deg or more away from the
    current one pushes the wrong way, so the planner never plans that far ahead."""
    from humads_pin.blocks.controller import RELAXED, MotionController
    from humads_pin.blocks.plant import ColumnParams

    pushes = []
    for deg in (20.0, 40.0, math.degrees(posture_table.error_reach[1]), 80.0):
        plant = ArmWheelPlant(driver_model, column=ColumnParams(300.0, 10.0), dt_s=1e-3)
        plant.set_state(np.r_[posture_table.q_nominal, 0.0])
        ctrl = MotionController(RELAXED, plant.n_arm)
        q_d, v_d, a_d = posture_table.desired(math.radians(deg), 0.0, 0.0)
        for _ in range(3000):
            plant.compute()
            plant.advance(ctrl.torque(plant.terms, q_d, v_d, a_d, math.radians(deg)))
        pushes.append(plant.hand_torque_on_wheel_nm)
    assert all(b > a > 0 for a, b in zip(pushes, pushes[1:], strict=False))
