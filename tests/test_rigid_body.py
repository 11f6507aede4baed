"""The rigid-body kernels (kernels/rigid_body.py) against Pinocchio and against physics.

Pinocchio: joint placements, world Jacobian and M of ``crba`` WORLD, ``nonLinearEffects``,
``rnea``, the free-flyer twin's RNEA with a moving base and ``CabinLoads.generalized_force``,
on the bundled body, the bundled population's two extreme bodies and a small random tree with
every joint kind. Physics, without Pinocchio: M symmetric positive definite, kinetic energy
from the bodies' own velocities, g(q) = dU/dq, v^T (C v) = v^T M_dot v / 2, RNEA = M a + nle,
and a uniform cabin acceleration as changed gravity.

Agreement is stated relative to the largest entry of the reference (entries near zero carry the
rounding of the large ones): measured <= 8e-15 over 200 samples per model, asserted at 1e-12.
The kernels sum in world axes, Pinocchio in joint frames, so they agree to rounding, not bit for
bit.
"""

from __future__ import annotations

import copy

import numpy as np
import pinocchio as pin
import pytest
from numba import njit

from humads_pin.blocks.body import BodyParams
from humads_pin.blocks.cabin import CabinLoads, CabinMotion
from humads_pin.blocks.plant import driver_model, driver_urdf_xml
from humads_pin.blocks.rigid_tree import RigidTree, tree_vector
from humads_pin.core.errors import InputError
from humads_pin.kernels import rigid_body as rb

REL = 1e-12

#: The bundled body and the bundled population's extremes (scenarios/population_example.toml
#: bounds: the shortest, lightest woman and the tallest, heaviest man).
BODIES = {
    "bundled": None,
    "short_light_female": BodyParams(stature_m=1.41, mass_kg=40.0, sex="female"),
    "tall_heavy_male": BodyParams(stature_m=2.00, mass_kg=150.0, sex="male"),
}


def _rel(got: np.ndarray, ref: np.ndarray) -> float:
    return float(np.max(np.abs(got - ref)) / max(np.max(np.abs(ref)), 1e-300))


@pytest.fixture(scope="module", params=list(BODIES))
def body(request):
    b = BODIES[request.param]
    model = driver_model(b)
    return model, driver_urdf_xml(b), RigidTree(model)


def _random_tree_model(seed: int = 5) -> pin.Model:
    """A 7-joint tree of every kind the kernels take (RX, RY, RZ, unaligned), random
    placements, inertias and gravity."""
    rng = np.random.default_rng(seed)
    m = pin.Model()
    m.gravity = pin.Motion(rng.normal(size=3) * 5.0, np.zeros(3))
    tilted = rng.normal(size=3)
    kinds = [
        pin.JointModelRX(),
        pin.JointModelRY(),
        pin.JointModelRZ(),
        pin.JointModelRevoluteUnaligned(*(tilted / np.linalg.norm(tilted))),
        pin.JointModelRY(),
        pin.JointModelRX(),
        pin.JointModelRevoluteUnaligned(0.0, 0.6, 0.8),
    ]
    parents = [0, 1, 1, 0, 4, 5, 0]  # depth first, as Pinocchio orders a parsed model
    for j, (kind, par) in enumerate(zip(kinds, parents, strict=True)):
        place = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3) * 0.3)
        jid = m.addJoint(par, kind, place, f"j{j}")
        a = rng.uniform(0.5, 2.0, 3)  # principal moments b + c, a + c, a + b: a real body's
        principal = np.diag([a[1] + a[2], a[0] + a[2], a[0] + a[1]]) * 0.01
        rot = pin.exp3(rng.normal(size=3))
        inertia = pin.Inertia(
            rng.uniform(0.5, 3.0), rng.normal(size=3) * 0.2, rot @ principal @ rot.T
        )
        m.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
    return m


def _omi_ref(model, data) -> np.ndarray:
    return np.array(
        [
            np.r_[data.oMi[j].rotation.ravel(order="F"), data.oMi[j].translation]
            for j in range(model.njoints)
        ]
    )


def _check_against_pinocchio(model, t: RigidTree, n: int, seed: int) -> float:
    data = model.createData()
    rng = np.random.default_rng(seed)
    nv = model.nv
    tau = np.zeros(nv)
    worst = 0.0
    for _ in range(n):
        q = rng.uniform(-np.pi, np.pi, nv)
        v = rng.uniform(-4.0, 4.0, nv)
        a = rng.uniform(-20.0, 20.0, nv)
        rb.dynamics(t.tree, q, v, t.omi, t.jac, t.yo, t.ycrb, t.m_mat, t.nle, t.work)
        pin.crba(model, data, q, pin.Convention.WORLD)
        errs = [
            _rel(t.omi, _omi_ref(model, data)),
            _rel(t.jac, data.J),
            _rel(np.triu(t.m_mat), np.triu(data.M)),
        ]
        errs.append(_rel(t.nle, pin.nonLinearEffects(model, data, q, v)))
        rb.rnea(t.tree, t.jac, t.yo, v, a, np.zeros(6), np.zeros(6), tau, t.work)
        errs.append(_rel(tau, pin.rnea(model, data, q, v, a)))
        worst = max(worst, *errs)
        assert max(errs) <= REL, errs
    return worst


def test_kernels_equal_pinocchio_on_the_bodies(body):
    model, _, t = body
    _check_against_pinocchio(model, t, 60, seed=11)


def test_kernels_equal_pinocchio_on_a_tree_of_every_joint_kind():
    model = _random_tree_model()
    kinds = {model.joints[j].shortname() for j in range(1, model.njoints)}
    assert kinds == {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
    _check_against_pinocchio(model, RigidTree(model), 60, seed=12)


def test_cabin_force_equals_cabin_loads(body):
    model, xml, t = body
    loads = CabinLoads(xml, model)
    rng = np.random.default_rng(21)
    out = np.zeros(model.nv)
    for _ in range(40):
        q = rng.uniform(-np.pi, np.pi, model.nv)
        v = rng.uniform(-4.0, 4.0, model.nv)
        motion = CabinMotion(
            tuple(rng.normal(size=3) * 5.0),
            tuple(rng.normal(size=3)),
            tuple(rng.normal(size=3) * 3.0),
        )
        loads.set_motion(motion)
        ref = loads.generalized_force(q, v)
        rb.dynamics(t.tree, q, v, t.omi, t.jac, t.yo, t.ycrb, t.m_mat, t.nle, t.work)
        base_v = np.r_[0.0, 0.0, 0.0, motion.omega_radps]
        base_a = np.r_[motion.accel_mps2, motion.alpha_radps2]
        rb.cabin_force(t.tree, t.jac, t.yo, v, t.nle, base_v, base_a, out, t.work)
        assert _rel(out, ref) <= REL


def test_rnea_on_a_moving_base_equals_the_free_flyer_twin(body):
    """Any base velocity (also a linear one, which the cabin never has) and acceleration."""
    model, xml, t = body
    ff = CabinLoads.twin(xml)
    ff.gravity = model.gravity
    fd = ff.createData()
    iv = np.array([ff.idx_vs[ff.getJointId(model.names[j])] for j in range(1, model.njoints)])
    order = np.array([model.idx_vs[j] for j in range(1, model.njoints)])
    rng = np.random.default_rng(31)
    tau = np.zeros(model.nv)
    for _ in range(30):
        q = rng.uniform(-np.pi, np.pi, model.nv)
        v = rng.uniform(-4.0, 4.0, model.nv)
        a = rng.uniform(-20.0, 20.0, model.nv)
        base_v, base_a = rng.normal(size=6) * 2.0, rng.normal(size=6) * 5.0
        q_ff, v_ff, a_ff = pin.neutral(ff), np.zeros(ff.nv), np.zeros(ff.nv)
        q_ff[iv + 1] = q[order]  # the root's q has 7 coordinates, its v 6
        v_ff[iv], a_ff[iv] = v[order], a[order]
        v_ff[:6], a_ff[:6] = base_v, base_a
        ref = pin.rnea(ff, fd, q_ff, v_ff, a_ff)[iv]
        rb.kinematics(t.tree, q, t.omi, t.jac)
        rb.world_inertias(t.tree, t.omi, t.yo)
        rb.rnea(t.tree, t.jac, t.yo, v, a, base_v, base_a, tau, t.work)
        assert _rel(tau[order], ref) <= REL


# --- physics, without Pinocchio -------------------------------------------------------------


def _parents(tree: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    nj = int(tree[rb.HEAD.njoints])
    rec = tree[rb.HEAD.size :].reshape(nj, rb.JOINT.size)
    return rec[:, rb.JOINT.parent].astype(int), rec[:, rb.JOINT.idx_v].astype(int)


def _bodies(tree: np.ndarray):
    nj = int(tree[rb.HEAD.njoints])
    rec = tree[rb.HEAD.size :].reshape(nj, rb.JOINT.size)
    mass = rec[:, rb.JOINT.mass]
    com = rec[:, rb.JOINT.span("com")]
    inertia = rec[:, rb.JOINT.span("inertia")].reshape(nj, 3, 3)
    return mass, com, inertia


def _potential(t: RigidTree, q: np.ndarray) -> float:
    """U = -sum m_i g . c_i [J] from the kernels' own joint placements."""
    rb.kinematics(t.tree, q, t.omi, t.jac)
    mass, com, _ = _bodies(t.tree)
    g = t.tree[rb.HEAD.span("gravity")]
    u = 0.0
    for j in range(1, len(mass)):
        rot = t.omi[j, :9].reshape(3, 3, order="F")
        u -= mass[j] * g @ (rot @ com[j] + t.omi[j, 9:])
    return u


def _at(t: RigidTree, q: np.ndarray, v: np.ndarray) -> None:
    rb.dynamics(t.tree, q, v, t.omi, t.jac, t.yo, t.ycrb, t.m_mat, t.nle, t.work)


@pytest.fixture(scope="module", params=["bundled", "tall_heavy_male", "random_tree"])
def any_tree(request):
    if request.param == "random_tree":
        return RigidTree(_random_tree_model())
    return RigidTree(driver_model(BODIES[request.param]))


def test_mass_matrix_is_symmetric_positive_definite(any_tree):
    t = any_tree
    rng = np.random.default_rng(41)
    nv = t.jac.shape[1]
    for _ in range(20):
        _at(t, rng.uniform(-np.pi, np.pi, nv), np.zeros(nv))
        assert np.array_equal(t.m_mat, t.m_mat.T)
        assert np.min(np.linalg.eigvalsh(t.m_mat)) > 0.0


def test_kinetic_energy_equals_the_sum_over_bodies(any_tree):
    t = any_tree
    parents, idx_v = _parents(t.tree)
    mass, com, inertia = _bodies(t.tree)
    rng = np.random.default_rng(42)
    nv = t.jac.shape[1]
    for _ in range(20):
        q, v = rng.uniform(-np.pi, np.pi, nv), rng.uniform(-4.0, 4.0, nv)
        _at(t, q, v)
        e_body = 0.0
        for j in range(1, len(parents)):
            twist = np.zeros(6)  # world axes at the origin: sum of the ancestors' columns
            k = j
            while k > 0:
                twist += t.jac[:, idx_v[k]] * v[idx_v[k]]
                k = parents[k]
            rot = t.omi[j, :9].reshape(3, 3, order="F")
            c = rot @ com[j] + t.omi[j, 9:]
            w = twist[3:]
            v_com = twist[:3] + np.cross(w, c)
            e_body += 0.5 * (mass[j] * v_com @ v_com + w @ (rot @ inertia[j] @ rot.T) @ w)
        e_m = 0.5 * v @ t.m_mat @ v
        assert abs(e_m - e_body) <= REL * e_body


def test_gravity_torque_is_the_gradient_of_the_potential(any_tree):
    """nle(q, 0) = dU/dq, central differences (h = 1e-5 rad: truncation and rounding both
    ~1e-11 of the torque)."""
    t = any_tree
    rng = np.random.default_rng(43)
    nv = t.jac.shape[1]
    h = 1e-5
    for _ in range(8):
        q = rng.uniform(-np.pi, np.pi, nv)
        _at(t, q, np.zeros(nv))
        g = t.nle.copy()
        du = np.array(
            [(_potential(t, q + h * e) - _potential(t, q - h * e)) / (2 * h) for e in np.eye(nv)]
        )
        assert np.max(np.abs(du - g)) <= 1e-8 * np.max(np.abs(g))


def test_coriolis_power_is_half_the_mass_matrix_rate(any_tree):
    """v^T (nle(q, v) - g(q)) = v^T M_dot v / 2 (Christoffel form: M_dot - 2 C is skew), with
    M_dot = dM/dq . v by central differences along v."""
    t = any_tree
    rng = np.random.default_rng(44)
    nv = t.jac.shape[1]
    z = np.zeros(nv)
    h = 1e-5
    for _ in range(8):
        q, v = rng.uniform(-np.pi, np.pi, nv), rng.uniform(-4.0, 4.0, nv)
        _at(t, q + h * v, z)
        m_plus = t.m_mat.copy()
        _at(t, q - h * v, z)
        m_dot = (m_plus - t.m_mat) / (2 * h)
        _at(t, q, z)
        g = t.nle.copy()
        _at(t, q, v)
        power = v @ (t.nle - g)
        ref = 0.5 * v @ m_dot @ v
        assert abs(power - ref) <= 1e-7 * abs(v) @ np.abs(m_dot) @ abs(v)


def test_rnea_is_mass_matrix_times_acceleration_plus_nle(any_tree):
    t = any_tree
    rng = np.random.default_rng(45)
    nv = t.jac.shape[1]
    tau = np.zeros(nv)
    for _ in range(20):
        q, v, a = (rng.uniform(-s, s, nv) for s in (np.pi, 4.0, 20.0))
        base_v, base_a = rng.normal(size=6), rng.normal(size=6)
        _at(t, q, v)
        rb.rnea(t.tree, t.jac, t.yo, v, a, base_v, base_a, tau, t.work)
        tau_a = tau.copy()
        rb.rnea(t.tree, t.jac, t.yo, v, np.zeros(nv), base_v, base_a, tau, t.work)
        ref = t.m_mat @ a
        assert np.max(np.abs(tau_a - tau - ref)) <= REL * np.max(np.abs(tau_a))


def test_uniform_cabin_acceleration_is_a_change_of_gravity(any_tree):
    """f_cabin(a_O, no rotation) = g(q; gravity) - g(q; gravity - a_O), at any v."""
    t = any_tree
    rng = np.random.default_rng(46)
    nv = t.jac.shape[1]
    out = np.zeros(nv)
    other = copy.deepcopy(t)  # its own tree vector (another gravity) and arrays
    for _ in range(10):
        q, v, acc = rng.uniform(-np.pi, np.pi, nv), rng.uniform(-4.0, 4.0, nv), rng.normal(size=3)
        _at(t, q, v)
        rb.cabin_force(t.tree, t.jac, t.yo, v, t.nle, np.zeros(6), np.r_[acc, 0, 0, 0], out, t.work)
        _at(t, q, np.zeros(nv))
        other.tree[rb.HEAD.span("gravity")] = t.tree[rb.HEAD.span("gravity")] - acc
        _at(other, q, np.zeros(nv))
        ref = t.nle - other.nle
        assert np.max(np.abs(out - ref)) <= REL * max(np.max(np.abs(t.nle)), 1.0)


# --- the extraction and the no-allocation promise -------------------------------------------


@pytest.mark.parametrize(
    "joint",
    [
        pin.JointModelPX(),
        pin.JointModelSpherical(),
        pin.JointModelRUBZ(),
        pin.JointModelFreeFlyer(),
    ],
)
def test_extraction_refuses_non_revolute_joints(joint):
    m = pin.Model()
    j1 = m.addJoint(0, pin.JointModelRX(), pin.SE3.Identity(), "hinge")
    m.addJoint(j1, joint, pin.SE3.Identity(), "odd_one")
    with pytest.raises(InputError, match=f"'odd_one' is a {joint.shortname()}") as exc:
        tree_vector(m)
    assert "\n" not in str(exc.value)


def test_extraction_lays_out_the_model():
    model = driver_model()
    tree = tree_vector(model)
    assert tree.shape == (rb.tree_size(model.njoints),)
    parents, idx_v = _parents(tree)
    assert list(parents[1:]) == list(model.parents[1:])
    assert list(idx_v[1:]) == list(model.idx_vs[1:])
    assert tree[rb.HEAD.nv] == model.nv
    assert np.array_equal(tree[rb.HEAD.span("gravity")], model.gravity.linear)


@njit(_nrt=False)
def _no_nrt_caller(tree, q, v, omi, jac, yo, ycrb, m_mat, nle, base_v, base_a, tau, work):
    rb.dynamics(tree, q, v, omi, jac, yo, ycrb, m_mat, nle, work)
    rb.rnea(tree, jac, yo, v, v, base_v, base_a, tau, work)
    rb.cabin_force(tree, jac, yo, v, nle, base_v, base_a, tau, work)
    return tau[0]


def test_kernels_compile_into_a_caller_without_reference_counting():
    """numba refuses to compile an allocation without NRT: the kernels allocate nothing."""
    t = RigidTree(driver_model())
    nv = t.jac.shape[1]
    rng = np.random.default_rng(51)
    q, v, bv, ba = rng.normal(size=nv), rng.normal(size=nv), rng.normal(size=6), rng.normal(size=6)
    tau = np.zeros(nv)
    got = _no_nrt_caller(
        t.tree, q, v, t.omi, t.jac, t.yo, t.ycrb, t.m_mat, t.nle, bv, ba, tau, t.work
    )
    ref = np.zeros(nv)
    _at(t, q, v)
    rb.cabin_force(t.tree, t.jac, t.yo, v, t.nle, bv, ba, ref, t.work)
    assert got == ref[0]
