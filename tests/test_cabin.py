"""Cabin inertial loads: f_cabin against the closed-form loads of rigid bodies in a moving frame."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from humads_pin.blocks.cabin import CabinLoads, CabinMotion, vehicle_cabin_motion
from humads_pin.blocks.plant import driver_model, driver_urdf_xml

G = np.array([0.0, 0.0, -9.81])  # Pinocchio's default gravity [m/s^2]


@pytest.fixture(scope="module")
def loads():
    return CabinLoads(driver_urdf_xml(), driver_model())


def _held_posture(model, seed=3):
    rng = np.random.default_rng(seed)
    return pin.neutral(model) + rng.uniform(-0.6, 0.6, model.nq) + np.r_[[0.4, 0, 0, 1.0] * 2, 0]


def _closed_form(model, q, a, omega, alpha):
    """sum over bodies and joints of axis_j . ((c_i - p_j) x F_i + M_i), at rest (v = 0):
    F_i = -m_i (a + alpha x c_i + omega x (omega x c_i)), M_i = -I_i alpha - omega x (I_i omega),
    with I_i the body's inertia about its CoM in cabin axes (rigid bodies at rest in the frame)."""
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    f = np.zeros(model.nv)
    for i in range(1, model.njoints):
        inert = model.inertias[i]
        c = data.oMi[i].act(inert.lever)
        rot = data.oMi[i].rotation
        i_world = rot @ inert.inertia @ rot.T
        force = -inert.mass * (a + np.cross(alpha, c) + np.cross(omega, np.cross(omega, c)))
        moment = -i_world @ alpha - np.cross(omega, i_world @ omega)
        j = i
        while j > 0:  # every joint that supports body i
            axis_local = _axis(model, j)
            axis = data.oMi[j].rotation @ axis_local
            p = data.oMi[j].translation
            f[model.idx_vs[j]] += axis @ (np.cross(c - p, force) + moment)
            j = model.parents[j]
    return f


def _axis(model, j):
    """Unit rotation axis of revolute joint j in its own frame (from its motion subspace)."""
    data = model.createData()
    q = pin.neutral(model)
    v = np.zeros(model.nv)
    v[model.idx_vs[j]] = 1.0
    pin.forwardKinematics(model, data, q, v)
    return data.v[j].angular  # joint j's own velocity for a unit rate of j alone (local frame)


def test_steady_lateral_acceleration_is_the_held_posture_torque_under_g_eff(loads):
    """a_y = 3 m/s^2, no rotation: f_cabin = G_g(q) - G_{g - a}(q), the change of the static
    joint torque of the held posture when gravity becomes g_eff = g - a."""
    model = loads.model
    q = _held_posture(model)
    a = np.array([0.0, 3.0, 0.0])
    loads.set_motion(CabinMotion(tuple(a), (0, 0, 0), (0, 0, 0)))
    f = loads.generalized_force(q, np.zeros(model.nv))
    np.testing.assert_allclose(f, _closed_form(model, q, a, np.zeros(3), np.zeros(3)), atol=1e-10)
    m_eff = model.copy()
    m_eff.gravity = pin.Motion(np.r_[G - a, 0, 0, 0])
    g_eff = pin.computeGeneralizedGravity(m_eff, m_eff.createData(), q)
    g_0 = pin.computeGeneralizedGravity(model, model.createData(), q)
    np.testing.assert_allclose(f, g_0 - g_eff, atol=1e-10)
    # The right shoulder flexion holds the arm against a leftward push: a moment about -y of
    # the lateral force is zero, but the abduction joint feels it (nonzero).
    assert abs(f[1]) > 0.1


def test_yaw_rate_and_yaw_acceleration_at_rest_match_the_closed_form(loads):
    model = loads.model
    q = _held_posture(model, seed=5)
    a, w, al = np.array([1.2, -2.0, 0.0]), np.array([0.0, 0.0, 0.8]), np.array([0.0, 0.0, -1.5])
    loads.set_motion(CabinMotion(tuple(a), tuple(w), tuple(al)))
    f = loads.generalized_force(q, np.zeros(model.nv))
    np.testing.assert_allclose(f, _closed_form(model, q, a, w, al), atol=1e-10)


def test_velocity_terms_are_gyroscopic(loads):
    """The terms linear in omega and the joint rates (Coriolis) do no work: v . df = 0."""
    model = loads.model
    q = _held_posture(model, seed=7)
    v = np.random.default_rng(1).standard_normal(model.nv)
    loads.set_motion(CabinMotion((0, 0, 0), (0, 0, 0.6), (0, 0, 0)))
    df = loads.generalized_force(q, v) - loads.generalized_force(q, np.zeros(model.nv))
    assert abs(v @ df) < 1e-10 * (1 + np.abs(df).sum())
    assert np.abs(df).max() > 1e-3
    loads.set_motion(CabinMotion())
    np.testing.assert_allclose(loads.generalized_force(q, v), 0.0, atol=1e-12)


def test_vehicle_cabin_motion_on_a_steady_circle():
    """Steady turn at the CG (no slip, beta = 0): a = (0, V r); at a point p from the CG the
    centripetal term adds omega x (omega x p) = -r^2 (p_x, p_y, 0)."""
    v, r = 15.0, 0.2
    m = vehicle_cabin_motion(0.0, r, 0.0, 0.0, v * r, (0.5, 0.4, 0.3))
    np.testing.assert_allclose(m.accel_mps2, (-(r**2) * 0.5, v * r - r**2 * 0.4, 0.0))
    assert m.omega_radps == (0.0, 0.0, r)


def test_engines_agree_with_cabin_loads_on(default_scenario):
    """Both engines add the same f_cabin to the same step (1e-9), and the loads change the run."""
    import dataclasses

    from humads_pin.blocks.cabin import CabinParams
    from humads_pin.blocks.controller import DRIVER_MODES
    from humads_pin.scenario.conditions import CONDITIONS
    from humads_pin.sim.loop import simulate
    from humads_pin.sim.models import Models

    on = dataclasses.replace(default_scenario, cabin=CabinParams(inertial_loads=True))
    models = Models(on)
    runs = {}
    for engine in ("compiled", "reference"):
        sc = dataclasses.replace(on, simulation=dataclasses.replace(on.simulation, engine=engine))
        runs[engine] = simulate(sc, CONDITIONS["conflict2"], DRIVER_MODES["tense"], models)
    off = simulate(default_scenario, CONDITIONS["conflict2"], DRIVER_MODES["tense"], models)
    for key in ("joint_torque", "steering_angle", "right_hand_force_world", "sensor_torque"):
        a, b = runs["compiled"].signals[key], runs["reference"].signals[key]
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
    # The column sensor reads the shaft torque in the moving cabin: for the rigid column it is
    # still exactly -(T_ADS + T_column), in both engines (the cabin's torque on the wheel
    # enters the sensor as it enters the wheel's equation).
    for r in runs.values():
        s = r.signals
        resid = s["sensor_torque"] + s["ads_torque"] + s["column_torque"]
        assert np.abs(resid).max() < 1e-9 * max(1.0, np.abs(s["sensor_torque"]).max())
    change = np.abs(runs["compiled"].signals["joint_torque"] - off.signals["joint_torque"]).max()
    assert change > 0.05  # N m: the car's motion reaches the arms


def test_cabin_table_in_a_scenario(tmp_path):
    from humads_pin.core.errors import InputError
    from humads_pin.scenario.scenario import load_scenario

    f = tmp_path / "s.toml"
    f.write_text("[cabin]\ninertial_loads = true\n")
    assert load_scenario(f).cabin.inertial_loads
    assert not load_scenario().cabin.inertial_loads  # the paper's scenario keeps them off
    f.write_text('[cabin]\ninertial_loads = "yes"\n')
    with pytest.raises(InputError, match="cabin.inertial_loads"):
        load_scenario(f)


def test_cabin_motion_sees_the_crosswind():
    """A lateral force on the car accelerates the cabin too: a_y includes F / m."""
    from humads_pin.blocks.cabin import CabinParams, motion_from_vehicle
    from humads_pin.blocks.vehicle import Vehicle

    car = Vehicle(speed_mps=20.0, beta_rad=0.01, yaw_rate_radps=0.1)
    calm = motion_from_vehicle(car, 0.05, 10.0, CabinParams())
    gust = motion_from_vehicle(car, 0.05, 10.0, CabinParams(), lateral_force_n=600.0)
    a_calm = car.lateral_acceleration_mps2(0.05)
    a_gust = car.lateral_acceleration_mps2(0.05, lateral_force_n=600.0)
    assert a_gust - a_calm == pytest.approx(600.0 / car.params.mass_kg, rel=1e-12)
    # A force at the CG changes neither yaw rate nor yaw acceleration, so the cabin's
    # acceleration changes by exactly F / m (normal to the velocity) at every point of it.
    diff = np.subtract(gust.accel_mps2, calm.accel_mps2)
    assert np.linalg.norm(diff) == pytest.approx(600.0 / car.params.mass_kg, rel=1e-9)
    assert gust.alpha_radps2 == calm.alpha_radps2
