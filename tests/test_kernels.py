"""The physics kernels (humads_pin.kernels), one test per stage.

Each kernel against an independent closed form or finite difference, and, for every stage, the
reference engine's result (ArmWheelPlant, PostureTable, MotionController, Vehicle) against the
compiled engine's (CompiledCore, the compiled RK4) on the same seeded random inputs.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from humads_pin.blocks.compiled import OUTPUT, PAR, WORK, CompiledCore
from humads_pin.blocks.controller import RELAXED, TENSE, MotionController
from humads_pin.blocks.plant import GRIP_SCHEMES, ArmWheelPlant, ColumnParams
from humads_pin.blocks.vehicle import Vehicle
from humads_pin.core.errors import InputError
from humads_pin.kernels import bicycle, column, controller, grip, integrator, planner
from humads_pin.kernels.layout import Layout

TOL = 1e-9
SEEDS = range(5)

#: Both hands holding the rim (grip activation 1, the paper's grips).
_HELD = np.ones(2)


def _random_state(rng, table, nv):
    """A state near the driving posture, the wheel and the rates random [rad, rad/s]."""
    q = np.r_[table.q_nominal + 0.05 * rng.standard_normal(nv - 1), rng.uniform(-0.6, 0.6)]
    return q, 0.5 * rng.standard_normal(nv)


def _random_input(rng):
    """Driver reference, its rate and acceleration, wheel torque; sometimes beyond reach."""
    return (
        rng.uniform(-2.0, 2.0),
        rng.standard_normal(),
        3.0 * rng.standard_normal(),
        3.0 * rng.standard_normal(),
    )


def _engines_from(model, table, gains, q, v, scheme="imex", cabin=None):
    """A reference (plant, controller) and a compiled core, both at (q, v)."""
    plants = [ArmWheelPlant(model, dt_s=5e-3, grip_scheme=scheme) for _ in range(2)]
    for p in plants:
        p.set_state(q, v)
        if cabin is not None:
            p.cabin_loads = True
            p.cabin_gen_force[:] = cabin
    return (
        plants[0],
        MotionController(gains, plants[0].n_arm),
        CompiledCore(plants[1], table, gains),
    )


def _reference_step(plant, ctrl, table, r0, r1, r2, tw):
    """One step of the reference engine as the closed loop makes it; its start-of-step outputs."""
    terms = plant.compute()
    d = table.plan(r0, r1, r2, plant.q[-1], plant.v[-1])
    q_d, v_d, a_d = table.desired(*d)
    tau = ctrl.torque(terms, q_d, v_d, a_d, d[0])
    out = {
        "plan": np.array(d),
        "q_d": q_d.copy(),
        "tau": tau.copy(),
        "force": plant.hand_force_world.copy(),
        "jh": plant.hand_jacobians.copy(),
        "jr": plant.rim_jacobians.copy(),
        "thm": plant.hand_torque_on_wheel_nm,
        "col": plant.column_torque_nm,
    }
    plant.advance(tau, tw)
    out.update(q=plant.q.copy(), v=plant.v.copy(), sensor=plant.sensor_torque_nm)
    out["thm_step"] = plant.hand_torque_step_nm
    return out


def _compiled_step(core, r0, r1, r2, tw):
    core.step(r0, r1, r2, tw)
    w = core._w
    return {
        "plan": np.array([core.planned_rad, *core.planned_rates]),
        "q_d": core.q_d.copy(),
        "tau": core.tau.copy(),
        "force": core.hand_force.copy(),
        "jh": w[WORK.span("jh")].reshape(6, -1).copy(),
        "jr": w[WORK.span("jr")].reshape(6, -1).copy(),
        "thm": core.hand_torque_nm,
        "col": core.column_torque_nm,
        "q": core.plant.q.copy(),
        "v": core.plant.v.copy(),
        "sensor": core.sensor_torque_nm,
        "thm_step": core.hand_torque_step_nm,
    }


@pytest.fixture(scope="module")
def engine_pairs(driver_model, posture_table):
    """Reference and compiled results of one step from seeded random states, every scheme and
    both driver modes, with and without cabin loads."""
    pairs = []
    for seed in SEEDS:
        rng = np.random.default_rng(seed)
        nv = driver_model.nv
        q, v = _random_state(rng, posture_table, nv)
        inp = _random_input(rng)
        cabin = 0.5 * rng.standard_normal(nv) if seed % 2 else None
        for scheme in GRIP_SCHEMES:
            for gains in (TENSE, RELAXED):
                plant, ctrl, core = _engines_from(
                    driver_model, posture_table, gains, q, v, scheme, cabin
                )
                ref = _reference_step(plant, ctrl, posture_table, *inp)
                fast = _compiled_step(core, *inp)
                pairs.append((ref, fast))
    return pairs


def _assert_engines_agree(engine_pairs, keys):
    for ref, fast in engine_pairs:
        for key in keys:
            np.testing.assert_allclose(fast[key], ref[key], rtol=0, atol=TOL, err_msg=key)


# -- layout ------------------------------------------------------------------------------------
def test_layout_offsets_are_consecutive():
    lay = Layout((("a", 1), ("b", 3), ("c", 0), ("d", 2)))
    assert (lay.a, lay.b, lay.c, lay.d, lay.size) == (0, 1, 4, 4, 6)
    assert lay.span("b") == slice(1, 4) and lay.length("d") == 2
    assert lay.offsets.d == 4 and lay.offsets.size == 6
    for bad in ((("a", 1), ("a", 2)), (("size", 1),), (("x", -1),), (("not valid", 1),)):
        with pytest.raises(InputError):
            Layout(bad)
    # The core's vectors: every field inside, none overlapping, in storage order.
    for layout in (PAR, WORK):
        ends = [layout.span(n) for n, _ in layout.fields]
        assert ends[0].start == 0 and ends[-1].stop == layout.size
        assert all(a.stop == b.start for a, b in zip(ends, ends[1:], strict=False))
    # The outputs row is the start of the work vector, its fields named as the diagram's signals.
    assert WORK.fields[: len(OUTPUT.fields)] == OUTPUT.fields
    from humads_pin.sim.diagram import SIGNAL_BY_NAME

    for name in ("driver_torque", "column_torque", "sensor_torque", "joint_torque"):
        assert name in SIGNAL_BY_NAME and OUTPUT.span(name).stop <= OUTPUT.size


# -- column (eq. 7; the EPS's torsion bar) ------------------------------------------------------
def test_column_torque(engine_pairs):
    rng = np.random.default_rng(1)
    for _ in range(20):
        k, c, d, dd = rng.uniform(0, 10), rng.uniform(0, 2), rng.normal(), rng.normal()
        p = ColumnParams(k, c).vector()
        # The paper's column: the lower column fixed at 0, eq. 7 exactly (x - 0.0 is x).
        assert column.column_torque(p, 0, d, dd, 0.0, 0.0) == -(k * d + c * dd)
        # A moving lower column: the torsion bar's law on the twist and its rate.
        th, om = rng.normal(), rng.normal()
        assert column.column_torque(p, 0, d, dd, th, om) == pytest.approx(
            -k * (d - th) - c * (dd - om), rel=1e-12, abs=1e-12
        )
        # The law reads its vector from an offset (the compiled core's parameter vector).
        padded = np.r_[np.full(3, np.nan), p]
        assert column.column_torque(padded, 3, d, dd, th, om) == column.column_torque(
            p, 0, d, dd, th, om
        )
    # Restoring: the torque opposes the angle (rate 0) and the rate (angle 0).
    p = ColumnParams().vector()
    assert column.column_torque(p, 0, 0.2, 0.0, 0.0, 0.0) < 0
    assert column.column_torque(p, 0, 0, -1, 0.0, 0.0) > 0
    # The column's stored energy: its rate of change is minus the spring part's power.
    p = ColumnParams(7.5, 0.0).vector()
    d, h, th = 0.3, 1e-6, 0.1
    for lower in (0.0, th):
        de = (
            column.column_energy(p, 0, d + h, lower) - column.column_energy(p, 0, d - h, lower)
        ) / (2 * h)
        assert de == pytest.approx(-column.column_torque(p, 0, d, 0.0, lower, 0.0), rel=1e-8)
    # The vector is laid out by ColumnParams' field names.
    assert [n for n, _ in column.COLUMN.fields] == [
        f.name for f in dataclasses.fields(ColumnParams)
    ]
    _assert_engines_agree(engine_pairs, ["col"])


# -- grip kinematics ---------------------------------------------------------------------------
def test_grip_kinematics_match_pinocchio(driver_model, posture_table, engine_pairs):
    """The compiled grip kinematics (from data.oMi and data.J) against Pinocchio's frame
    placements and LOCAL_WORLD_ALIGNED frame Jacobians, at random configurations."""
    plant = ArmWheelPlant(driver_model)
    core = CompiledCore(plant, posture_table, TENSE)
    par = core._par
    model, data = plant.model, plant.data
    np.random.seed(0)  # pin.randomConfiguration draws from NumPy's global generator
    nv = plant.nv
    dp, jh, jr = np.zeros(6), np.zeros((6, nv)), np.zeros((6, nv))
    for _ in range(5):
        q = pin.randomConfiguration(model)
        pin.crba(model, data, q, pin.Convention.WORLD)
        omi = np.array(
            [np.r_[data.oMi[i].rotation.ravel(order="F"), data.oMi[i].translation]
             for i in range(model.njoints)]
        )  # fmt: skip
        grip.grip_kinematics(
            omi,
            np.asfortranarray(data.J),
            par[PAR.span("frame_joint")],
            par[PAR.span("frame_offset")].reshape(4, 3),
            par[PAR.span("frame_support")].reshape(4, nv),
            dp,
            jh,
            jr,
        )
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        pin.computeJointJacobians(model, data, q)
        lwa = pin.LOCAL_WORLD_ALIGNED
        for h, (hf, rf) in enumerate(zip(plant.hand_fids, plant.rim_fids, strict=True)):
            rows = slice(3 * h, 3 * h + 3)
            want = data.oMf[hf].translation - data.oMf[rf].translation
            np.testing.assert_allclose(dp[rows], want, atol=1e-12)
            np.testing.assert_allclose(
                jh[rows], pin.getFrameJacobian(model, data, hf, lwa)[:3], atol=1e-12
            )
            np.testing.assert_allclose(
                jr[rows], pin.getFrameJacobian(model, data, rf, lwa)[:3], atol=1e-12
            )
    _assert_engines_agree(engine_pairs, ["jh", "jr"])


# -- grip force law, hands' torque on the wheel ------------------------------------------------
def _grip_energy(plant, q):
    """Spring energy of both grips at q, 0.5 k sum |p_hand - p_rim|^2 [J] (Pinocchio)."""
    m, d = plant.model, plant.data
    pin.forwardKinematics(m, d, q)
    pin.updateFramePlacements(m, d)
    e = 0.0
    for hf, rf in zip(plant.hand_fids, plant.rim_fids, strict=True):
        x = d.oMf[hf].translation - d.oMf[rf].translation
        e += 0.5 * plant.grip.stiffness_n_per_m * float(x @ x)
    return e


def test_grip_force_is_minus_the_spring_gradient(driver_model, posture_table, engine_pairs):
    plant = ArmWheelPlant(driver_model)
    rng = np.random.default_rng(3)
    k, c = plant.grip.stiffness_n_per_m, plant.grip.damping_ns_per_m
    nv = plant.nv
    for _ in range(3):
        q, v = _random_state(rng, posture_table, nv)
        plant.set_state(q, v)
        plant.compute()
        jh, jr = plant.hand_jacobians, plant.rim_jacobians
        g = plant.gs
        dp = (g.hand_pos_world - g.rim_pos_world).ravel()
        jrel, force, gen = np.zeros((6, nv)), np.zeros(6), np.zeros(nv)
        # Spring only (v = 0): J_rel^T f = -dE/dq, by central differences.
        grip.grip_force(dp, jh, jr, np.zeros(nv), k, c, _HELD, jrel, force)
        grip.generalized_grip_force(force, jrel, gen)
        h = 1e-6
        grad = np.array(
            [(_grip_energy(plant, q + h * e) - _grip_energy(plant, q - h * e)) / (2 * h)
             for e in np.eye(nv)]
        )  # fmt: skip
        np.testing.assert_allclose(gen, -grad, rtol=1e-6, atol=1e-6)
        # Damper only (dp = 0): -c J_rel v.
        grip.grip_force(np.zeros(6), jh, jr, v, k, c, _HELD, jrel, force)
        np.testing.assert_allclose(force, -c * (jh - jr) @ v, atol=1e-12)
        np.testing.assert_allclose(jrel, jh - jr, atol=0)
        # T_hm: minus the virtual work of the hands' force on the rim points per radian of
        # wheel, -f . d p_rim / d delta, by central differences of the rim positions.
        grip.grip_force(dp, jh, jr, v, k, c, _HELD, jrel, force)
        m, d = plant.model, plant.data
        e_w = np.eye(nv)[-1]
        rims = []
        for s in (1, -1):
            pin.forwardKinematics(m, d, q + s * h * e_w)
            pin.updateFramePlacements(m, d)
            rims.append(np.concatenate([d.oMf[f].translation for f in plant.rim_fids]))
        want = -float(force @ ((rims[0] - rims[1]) / (2 * h)))
        assert grip.hand_torque_on_wheel(jr, force, nv - 1) == pytest.approx(want, rel=1e-6)
    _assert_engines_agree(engine_pairs, ["force", "thm"])


def test_step_grip_force_and_sensor(engine_pairs):
    rng = np.random.default_rng(4)
    nv = 9
    jrel, dv, v, f0 = (
        rng.normal(size=(6, nv)),
        rng.normal(size=nv),
        rng.normal(size=nv),
        rng.normal(size=6),
    )
    out = np.zeros(6)
    for c, kdt in ((100.0, 0.0), (100.0, 25.0), (0.0, 0.0)):
        grip.step_grip_force(jrel, dv, v, f0, c, kdt, _HELD, out)
        np.testing.assert_allclose(out, f0 - c * jrel @ dv - kdt * jrel @ v, atol=1e-12)
    t_hm, jw, dvw, dt, fc = 2.0, 0.05, 0.01, 5e-3, -0.3
    assert grip.sensor_torque(t_hm, jw, dvw, dt, fc) == pytest.approx(t_hm - jw * dvw / dt + fc)
    _assert_engines_agree(engine_pairs, ["thm_step", "sensor"])


# -- integrator --------------------------------------------------------------------------------
def test_step_solve_and_update(engine_pairs):
    rng = np.random.default_rng(5)
    nv, na = 9, 8
    for _ in range(10):
        b = rng.normal(size=(nv, nv))
        m_full = b @ b.T + nv * np.eye(nv)
        m_up = np.asfortranarray(np.triu(m_full) + np.tril(rng.normal(size=(nv, nv)), -1))
        nle, jrel, force = rng.normal(size=nv), rng.normal(size=(6, nv)), rng.normal(size=6)
        tau, v, fcab = rng.normal(size=na), rng.normal(size=nv), rng.normal(size=nv)
        tw, dt, wg, kdt = rng.normal(), 5e-3, 0.5 + 0.1 * rng.random(), 25.0 * rng.random()
        a_mat, rhs, dv = np.zeros((nv, nv)), np.zeros(nv), np.zeros(nv)
        for cab in (False, True):
            integrator.step_system(
                m_up, nle, jrel, force, tau, tw, fcab, cab, v, dt, wg, kdt, _HELD, a_mat, rhs
            )
            jtj = jrel.T @ jrel
            a_want = m_full + wg * jtj
            r_want = jrel.T @ force - nle + np.r_[tau, tw] + (fcab if cab else 0.0) - kdt * jtj @ v
            np.testing.assert_allclose(np.triu(a_mat), np.triu(a_want), atol=1e-12)
            np.testing.assert_allclose(rhs, dt * r_want, atol=1e-12)
            assert integrator.cholesky_solve(a_mat, rhs, dv) == 0
            np.testing.assert_allclose(dv, np.linalg.solve(a_want, rhs), rtol=1e-12, atol=1e-14)
            np.testing.assert_allclose(np.tril(a_mat), np.linalg.cholesky(a_want), atol=1e-12)
    # Not positive definite: LAPACK's info, the order of the failing minor.
    a = np.diag([1.0, 2.0, -1.0, 4.0])
    assert integrator.cholesky_solve(a, np.ones(4), np.zeros(4)) == 3
    q, v, dv = rng.normal(size=4), rng.normal(size=4), rng.normal(size=4)
    q_want, v_want = q + 0.01 * (v + dv), v + dv
    integrator.semi_implicit_update(q, v, dv, 0.01)
    np.testing.assert_allclose(v, v_want, atol=0)
    np.testing.assert_allclose(q, q_want, atol=1e-15)
    assert integrator.state_within_bounds(q, v, 100.0)
    assert not integrator.state_within_bounds(q, v * 1e4, 100.0)
    assert not integrator.state_within_bounds(np.r_[q[:-1], np.nan], v, 100.0)
    _assert_engines_agree(engine_pairs, ["q", "v"])


# -- planner -----------------------------------------------------------------------------------
def test_soft_saturate_continuity_and_derivatives():
    a, lim = 0.8, 1.1
    # Continuous with its first two derivatives at the knee (rate 1: d1 = f', d2 = f'').
    eps = 1e-9
    inside, outside = (
        planner.soft_saturate(a - eps, 1.0, 0.0, a, lim),
        planner.soft_saturate(a + eps, 1.0, 0.0, a, lim),
    )
    np.testing.assert_allclose(inside, outside, atol=1e-7)
    # Time derivatives along a trajectory x(t), by central differences.
    h = 1e-5
    for x0, w, acc in ((1.0, 0.7, -0.4), (-1.3, 0.3, 0.9), (0.5, 2.0, 1.0), (3.0, -1.0, 0.2)):

        def x_of(t, x0=x0, w=w, acc=acc):
            return x0 + w * t + 0.5 * acc * t * t

        y, yd, ydd = planner.soft_saturate(x0, w, acc, a, lim)
        yp = planner.soft_saturate(x_of(h), w + acc * h, acc, a, lim)
        ym = planner.soft_saturate(x_of(-h), w - acc * h, acc, a, lim)
        assert yd == pytest.approx((yp[0] - ym[0]) / (2 * h), rel=1e-6, abs=1e-9)
        assert ydd == pytest.approx((yp[1] - ym[1]) / (2 * h), rel=1e-5, abs=1e-7)
        assert abs(y) < lim


def test_plan_and_spline(posture_table, engine_pairs):
    t = posture_table
    # plan_reach is PostureTable.plan (the reference engine calls it).
    rng = np.random.default_rng(6)
    for _ in range(50):
        args = (
            rng.uniform(-3, 3),
            rng.normal(),
            rng.normal(),
            rng.uniform(-1.5, 1.5),
            rng.normal(),
        )
        got = planner.plan_reach(*args, *t.error_reach, *t.reach)
        assert got == t.plan(*args)
        assert abs(got[0]) < t.reach[1] and abs(got[0] - args[3]) <= t.error_reach[1] + t.reach[1]
    # The spline against SciPy's natural cubic spline on the same grid, with the chain rule.
    ref = CubicSpline(t.grid_rad, t.q_table, axis=0, bc_type="natural")
    coef = t.spline_coefficients
    x0, h, n = t.spline_grid
    y, yd, ydd = np.zeros(t.n_arm), np.zeros(t.n_arm), np.zeros(t.n_arm)
    for x in (*rng.uniform(t.grid_rad[0], t.grid_rad[-1], 30), t.grid_rad[0], t.grid_rad[-1]):
        w, acc = rng.normal(), rng.normal()
        i, xl = planner.spline_interval(x, x0, h, n)
        assert 0 <= i < n and 0.0 <= xl <= h * (1 + 1e-12)
        planner.spline_rates(coef, i, xl, w, acc, y, yd, ydd)
        d1, d2 = ref(x, 1), ref(x, 2)
        np.testing.assert_allclose(y, ref(x), atol=1e-12)
        np.testing.assert_allclose(yd, d1 * w, atol=1e-10)
        np.testing.assert_allclose(ydd, d2 * w * w + d1 * acc, atol=1e-8)
        np.testing.assert_array_equal(t.desired(x, w, acc), np.array([y, yd, ydd]))
    for out in (t.grid_rad[0] - 1e-6, t.grid_rad[-1] + 1e-6, math.nan):
        assert planner.spline_interval(out, x0, h, n)[0] == -1
    _assert_engines_agree(engine_pairs, ["plan", "q_d"])


# -- controller --------------------------------------------------------------------------------
def test_controller_law(driver_model, engine_pairs):
    rng = np.random.default_rng(7)
    plant = ArmWheelPlant(driver_model)
    na, nv = plant.n_arm, plant.nv
    q, v = rng.normal(size=nv), rng.normal(size=nv)
    q_d, v_d, a_d = rng.normal(size=na), rng.normal(size=na), rng.normal(size=na)
    acc = np.zeros(na)
    controller.motion_acceleration(q, v, q_d, v_d, a_d, 225.0, 30.0, acc)
    np.testing.assert_allclose(
        acc, a_d - 30.0 * (v[:na] - v_d) - 225.0 * (q[:na] - q_d), atol=1e-12
    )
    # Force term: -K_F J^T (F_rc - F_rc^d), F_rc = -f, F_rc^d = -K_GS (delta - delta_r) t.
    rim_col, f, jh = rng.normal(size=6), rng.normal(size=6), rng.normal(size=(6, nv))
    r, kf, kgs, d, d_r = 0.19, 0.7, 800.0, 0.2, 0.35
    base = acc.copy()
    err = controller.force_term(acc, kf, kgs, d, d_r, r, rim_col, f, jh, _HELD, np.zeros(6))
    f_rc, f_rc_d = -f, -kgs * (d - d_r) * rim_col / r
    np.testing.assert_allclose(acc, base - kf * jh[:, :na].T @ (f_rc - f_rc_d), atol=1e-9)
    assert err == pytest.approx(kgs * (d - d_r))
    # Eq. 3: M_aa a + b_a is Pinocchio's RNEA with the wheel's acceleration zero.
    np.random.seed(1)
    qp = pin.randomConfiguration(plant.model)
    m_up = pin.crba(plant.model, plant.data, qp, pin.Convention.WORLD).copy()
    nle = pin.nonLinearEffects(plant.model, plant.data, qp, v).copy()
    tau = np.zeros(na)
    controller.inverse_dynamics_arm(m_up, nle, acc, tau)
    want = pin.rnea(plant.model, plant.data, qp, v, np.r_[acc, 0.0])[:na]
    np.testing.assert_allclose(tau, want, atol=1e-10)
    _assert_engines_agree(engine_pairs, ["tau"])


# -- bicycle -----------------------------------------------------------------------------------
def test_bicycle_rates_and_rk4():
    veh = Vehicle(speed_mps=12.0, beta_rad=0.01, yaw_rate_radps=0.05)
    p = veh._p
    rng = np.random.default_rng(8)
    # Rates: the lateral part is the linear state-space model (Abe) at constant speed.
    from humads_pin.blocks.vehicle import state_space

    a_ss, b_ss, _, _ = state_space(veh.params, 12.0)
    beta, r, delta_f = 0.02, 0.1, 0.03
    k = bicycle.rates(0.1, beta, r, 12.0, delta_f, 0.0, 0.0, 0.0, *p)
    np.testing.assert_allclose(k[3:5], a_ss @ [beta, r] + b_ss[:, 0] * delta_f, rtol=1e-12)
    # RK4 against an adaptive integrator over one short step (2 ms: the RK4 local error,
    # O(dt^5), is below the tolerance), and its local error shrinking as dt^5.
    for _ in range(5):
        s0 = (0.0, 0.0, rng.normal(0, 0.1), rng.normal(0, 0.02), rng.normal(0, 0.1), 12.0)
        u = (rng.normal(0, 0.05), rng.normal(0, 500.0), rng.normal(0, 200.0), rng.normal(0, 300.0))

        def f(t, s, u=u):
            return np.array(bicycle.rates(s[2], s[3], s[4], s[5], *u, *p))

        errs = []
        for dt in (0.002, 0.02, 0.01):
            sol = solve_ivp(f, (0.0, dt), np.array(s0), rtol=1e-13, atol=1e-14, method="DOP853")
            got = bicycle.rk4_step(s0, dt, *u, p)
            errs.append(float(np.abs(np.subtract(got, sol.y[:, -1])).max()))
            if dt == 0.002:
                np.testing.assert_allclose(got, sol.y[:, -1], rtol=1e-9, atol=1e-10)
        assert 20.0 < errs[1] / errs[2] < 45.0  # 2^5 = 32
        # The reference path runs the same source in Python: the same numbers.
        assert bicycle.rk4_step.py_func(s0, 0.01, *u, p) == got
    # Reference engine (Python RK4) against the compiled engine, many steps.
    vs = [Vehicle(speed_mps=11.1, compiled=c) for c in (False, True)]
    for k in range(200):
        d, ped = 0.3 * math.sin(0.05 * k), 20.0 * math.cos(0.03 * k)
        for veh in vs:
            veh.step(0.02, d, ped, lateral_force_n=100.0, yaw_moment_nm=-50.0)
    np.testing.assert_allclose(vs[0].state, vs[1].state, rtol=0, atol=TOL)
    ay = [veh.lateral_acceleration_mps2(0.1, lateral_force_n=30.0) for veh in vs]
    assert ay[0] == ay[1]
    fyf, fyr = bicycle.tyre_forces(*vs[0].state[3:6], 0.1 / 16.0, *p[:4])
    assert ay[0] == pytest.approx((fyf + fyr + 30.0) / vs[0].params.mass_kg, rel=1e-15)


# -- ADS (eq. 9) and the actuator's limit ------------------------------------------------------
def test_eq9_and_the_limit():
    from humads_pin.kernels.ads import eq9_torque, saturate

    assert eq9_torque(10.0, 0.3, 0.1) == pytest.approx(-2.0)
    assert eq9_torque(10.0, 0.1, 0.3) == pytest.approx(2.0)  # pulls towards the reference
    assert saturate(2.0, 5.0) == (2.0, False)
    assert saturate(7.0, 5.0) == (5.0, True) and saturate(-7.0, 5.0) == (-5.0, True)
    assert saturate(5.0, 5.0) == (5.0, True)  # at the limit counts as saturated


def test_every_assist_uses_the_one_eq9():
    """The paper's assist, its fast path in the actuator and the yielding assist at full
    authority give the same torque for the same observation."""
    from humads_pin.blocks.ads.actuator import SteeringActuator
    from humads_pin.blocks.ads.paper import PaperAds
    from humads_pin.blocks.ads.protocol import AdsObservation
    from humads_pin.blocks.ads.yielding import YieldingAds

    obs = AdsObservation(0.0, 0.05, 0.0, 0.0, 0, 0, 0, 0, 20.0, 0, 0.02)
    paper = PaperAds(10.0)
    act = SteeringActuator(paper, 5.0)
    y = YieldingAds(gain_nm_per_rad=10.0)
    y.reset(None)
    assert paper.torque(obs) == act.paper_torque(0.05, 0.02) == act.torque(obs) == y.torque(obs)


def test_pedal_map_kernel_closed_form_and_the_block():
    """Linear in the stroke to m a_drive at +100 %, -m a_brake at -100 %, saturating beyond;
    the block's pedal_force_n is the kernel's arithmetic."""
    from humads_pin.blocks.vehicle import VehicleParams, pedal_force_n

    m, a_d, a_b = 1500.0, 3.0, 8.0
    assert bicycle.pedal_force(m, a_d, a_b, 50.0) == pytest.approx(0.5 * m * a_d)
    assert bicycle.pedal_force(m, a_d, a_b, -25.0) == pytest.approx(-0.25 * m * a_b)
    assert bicycle.pedal_force(m, a_d, a_b, 250.0) == m * a_d
    assert bicycle.pedal_force(m, a_d, a_b, -1e9) == -m * a_b
    p = VehicleParams()
    for pct in (-130.0, -40.0, 0.0, 12.5, 100.0):
        got = bicycle.pedal_force(p.mass_kg, p.max_drive_accel_mps2, p.max_brake_accel_mps2, pct)
        assert pedal_force_n(p, pct) == got
