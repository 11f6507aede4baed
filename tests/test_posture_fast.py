"""The compiled posture-table IK (kernels/ik.py) against the Pinocchio solve it replaces: its
kinematics equal Pinocchio's frame placements and Jacobians, its tables equal the full
Pinocchio solve on the extreme bodies of the bundled population's bounds, and a run on either
table gives the same metrics."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from humads_pin.blocks.body import ELBOW_FRAMES, HAND_FRAMES, RIM_FRAMES, BodyParams
from humads_pin.blocks.planner import MarkerIK, PlannerParams, PostureTable, nominal_posture
from humads_pin.blocks.plant import ArmWheelPlant, driver_model
from humads_pin.kernels.ik import marker_points

#: The full solve's own resolution along the arm's redundancy (the elbows' swivel, held only by
#: the weight-1 elbow markers): two LM runs that differ in round-off alone end this far apart
#: (measured 5e-8 to 2.2e-7 rad over 7 bodies from 1.40 to 2.10 m); 1e-6 rad moves a hand
#: under 1e-6 m.
TABLE_TOL_RAD = 1e-6


def _plant(stature_m: float, mass_kg: float, sex: str, default_scenario) -> ArmWheelPlant:
    sc = default_scenario
    body = BodyParams(stature_m=stature_m, mass_kg=mass_kg, sex=sex)
    return ArmWheelPlant(
        driver_model(body), sc.grip, sc.column, sc.simulation.dt_s,
        grip_scheme=sc.simulation.grip_scheme,
    )  # fmt: skip


def test_compiled_marker_kinematics_equal_pinocchio(default_scenario):
    plant = _plant(1.45, 50.0, "female", default_scenario)
    ik = MarkerIK(plant, PlannerParams())
    m, d = plant.model, plant.data
    names = (*HAND_FRAMES, *RIM_FRAMES, *ELBOW_FRAMES)
    ids = [m.getFrameId(n) for n in names]
    rng = np.random.default_rng(3)
    na = plant.n_arm
    for _ in range(5):
        q = pin.neutral(m) + rng.uniform(-1.0, 1.0, m.nq)
        pts, jac = np.empty((6, 3)), np.empty((6, 3, na))
        marker_points(q, *ik.chain[:7], na, pts, jac)
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        for k, f in enumerate(ids):
            assert np.allclose(pts[k], d.oMf[f].translation, rtol=0, atol=1e-12)
            ref = pin.getFrameJacobian(m, d, f, pin.LOCAL_WORLD_ALIGNED)[:3, :na]
            assert np.allclose(jac[k], ref, rtol=0, atol=1e-12)
        r_c, j_c = ik.residual(q)
        r_p, j_p = MarkerIK(plant, PlannerParams(), compiled=False).residual(q)
        assert np.allclose(r_c, r_p, atol=1e-12) and np.allclose(j_c, j_p, atol=1e-12)


@pytest.mark.parametrize(
    ("stature_m", "mass_kg", "sex", "step_deg"),
    [
        # The bundled population's extremes (scenarios/population_example.toml bounds): the
        # shortest woman on the real grid, the tallest man on a 4-degree grid (same march).
        (1.41, 40.0, "female", 1.0),
        (2.00, 150.0, "male", 4.0),
    ],
)
def test_compiled_table_equals_the_full_pinocchio_solve(
    stature_m, mass_kg, sex, step_deg, default_scenario
):
    plant = _plant(stature_m, mass_kg, sex, default_scenario)
    p = PlannerParams(grid_step_rad=np.radians(step_deg))
    full = PostureTable(plant, p, cache=False, compiled_ik=False)
    fast = PostureTable(plant, p, cache=False)
    assert np.array_equal(full.grid_rad, fast.grid_rad)
    assert np.max(np.abs(fast.q_table - full.q_table)) <= TABLE_TOL_RAD
    assert abs(fast.max_hand_error_m - full.max_hand_error_m) <= 1e-9


def test_metrics_on_the_compiled_table_equal_those_on_the_pinocchio_table(default_scenario):
    import dataclasses

    from humads_pin.experiments.run import run_one
    from humads_pin.sim.models import Models

    sc = dataclasses.replace(
        default_scenario,
        body=BodyParams(stature_m=1.62, mass_kg=60.0, sex="female"),
        timing=dataclasses.replace(default_scenario.timing, analysis_s=6.0),
    )
    fast = Models(sc)
    slow = Models(sc)
    slow.table = PostureTable(
        ArmWheelPlant(slow.model, sc.grip, sc.column, sc.simulation.dt_s,
                      grip_scheme=sc.simulation.grip_scheme),
        cache=False, compiled_ik=False,
    )  # fmt: skip
    a = run_one(sc, "conflict1", "tense", fast).metrics
    b = run_one(sc, "conflict1", "tense", slow).metrics
    assert a.keys() == b.keys()
    for k in a:
        assert a[k] == pytest.approx(b[k], rel=1e-5, abs=1e-9), k


def _plain_lm(q0, wheel_idx, wheel_rad, chain, n_arm, hw, ew, targets, iters=200):
    """``kernels.ik.marker_solve`` without its shortcuts (every trial's residual and Jacobian,
    ``J^T J`` formed at every iteration), in the kernel's summation order."""
    from humads_pin.kernels.ik import marker_residual
    from humads_pin.kernels.integrator import cholesky_solve

    q = q0.copy()
    q[wheel_idx] = wheel_rad
    r, j = marker_residual(q, chain, n_arm, hw, ew, targets)
    cost = _dot(r)
    lam = 1e-3
    for _ in range(iters):
        g = np.empty(n_arm)
        a = np.zeros((n_arm, n_arm))
        for c in range(n_arm):
            t = 0.0
            for k in range(12):
                t += j[k, c] * r[k]
            g[c] = -t
            for d in range(c, n_arm):
                t = 0.0
                for k in range(12):
                    t += j[k, c] * j[k, d]
                a[c, d] = t
            a[c, c] = a[c, c] + lam * (a[c, c] + 1e-9)
        step = np.empty(n_arm)
        if cholesky_solve(a, g, step) != 0:
            lam *= 4.0
            if lam > 1e12:
                break
            continue
        trial = q.copy()
        trial[:n_arm] += step
        r_t, j_t = marker_residual(trial, chain, n_arm, hw, ew, targets)
        cost_t = _dot(r_t)
        if cost_t < cost:
            q, r, j, cost = trial, r_t, j_t, cost_t
            lam = max(lam / 3.0, 1e-12)
            if _dot(step) ** 0.5 < 1e-12:
                break
        else:
            lam *= 4.0
            if lam > 1e12:
                break
    return q


def _dot(v):
    t = 0.0
    for x in v:
        t += float(x) * float(x)
    return t


def test_compiled_solve_equals_the_plain_levenberg_marquardt_bit_for_bit(default_scenario):
    """The kernel's shortcuts (J^T J once per point, no residual for a trial that rounds to
    the point, a Jacobian only for an accepted trial) leave every iterate as it was."""
    from humads_pin.kernels.ik import marker_solve

    plant = _plant(2.00, 150.0, "male", default_scenario)
    p = PlannerParams()
    ik = MarkerIK(plant, p)
    q = nominal_posture(plant, p)
    ik.elbow_targets[:] = [(0.1, -0.3, -0.5), (0.1, 0.3, -0.5)]
    for wheel_deg in (0.0, 1.0, 37.0, -80.0):
        args = (plant.wheel_idx, np.radians(wheel_deg), ik.chain, plant.n_arm,
                p.hand_weight, p.elbow_weight, ik.elbow_targets)  # fmt: skip
        fast = marker_solve(q, *args, 200)
        assert np.array_equal(fast, _plain_lm(q, *args)), wheel_deg
        q = fast
