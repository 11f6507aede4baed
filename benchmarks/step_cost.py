"""Per-step cost of the arm-wheel core (plant + controller + planner) in microseconds.

python benchmarks/step_cost.py [--steps N] [--repeats N]

Two engines, interleaved (one run of each per repeat): the reference (NumPy/Pinocchio calls,
as the closed loop makes them) and the compiled core (humads_pin.blocks.compiled, one numba
function around two Pinocchio calls).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np
from _common import header

from humads_pin.blocks.compiled import CompiledCore, warm_up
from humads_pin.blocks.controller import RELAXED, TENSE, DriverGains, MotionController
from humads_pin.blocks.planner import PostureTable
from humads_pin.blocks.plant import ArmWheelPlant, load_model
from humads_pin.blocks.rigid_tree import RigidTree
from humads_pin.kernels.rigid_body import dynamics


def _plant(model, table: PostureTable) -> ArmWheelPlant:
    plant = ArmWheelPlant(model)
    plant.set_state(np.r_[table.q_nominal, 0.0])
    return plant


def reference_step_us(model, table: PostureTable, gains: DriverGains, steps: int) -> float:
    plant = _plant(model, table)
    ctrl = MotionController(gains, plant.n_arm)
    t0 = time.perf_counter()
    for k in range(steps):
        d_r = 0.3 * math.sin(k * 1e-3)
        q_d, v_d, a_d = table.desired(d_r, 0.3, -0.1)
        plant.compute()
        tau = ctrl.torque(plant.terms, q_d, v_d, a_d, d_r)
        plant.advance(tau, 1.0)
    return (time.perf_counter() - t0) / steps * 1e6


def compiled_step_us(model, table: PostureTable, gains: DriverGains, steps: int) -> float:
    core = CompiledCore(_plant(model, table), table, gains)
    step = core.step
    t0 = time.perf_counter()
    for k in range(steps):
        step(0.3 * math.sin(k * 1e-3), 0.3, -0.1, 1.0)
    return (time.perf_counter() - t0) / steps * 1e6


def rigid_body_us(model, steps: int) -> tuple[float, float]:
    """us per call from Python: kernels/rigid_body.py ``dynamics`` (placements, J, M, nle)
    against the two Pinocchio calls it replaces (``crba`` WORLD, ``nonLinearEffects``)."""
    import pinocchio as pin

    t, d = RigidTree(model), model.createData()
    q, v = np.full(model.nq, 0.3), np.full(model.nv, 0.5)
    args = (t.tree, q, v, t.omi, t.jac, t.yo, t.ycrb, t.m_mat, t.nle, t.work)
    dynamics(*args)
    t0 = time.perf_counter()
    for _ in range(steps):
        dynamics(*args)
    t1 = time.perf_counter()
    for _ in range(steps):
        pin.crba(model, d, q, pin.Convention.WORLD)
        pin.nonLinearEffects(model, d, q, v)
    t2 = time.perf_counter()
    return (t1 - t0) / steps * 1e6, (t2 - t1) / steps * 1e6


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    header("arm-wheel core: planner + controller + plant step")
    t_warm = warm_up()
    print(f"# compiled core warm-up (numba cache load or compile): {t_warm:.2f} s")
    model = load_model()
    table = PostureTable(ArmWheelPlant(model))
    print(f"{'mode':8s} {'engine':9s} {'us/step median':>15s} {'min':>8s} {'max':>8s}")
    for g in (RELAXED, TENSE):
        runs: dict[str, list[float]] = {"reference": [], "compiled": []}
        for _ in range(args.repeats):
            runs["reference"].append(reference_step_us(model, table, g, args.steps))
            runs["compiled"].append(compiled_step_us(model, table, g, args.steps))
        for name, r in runs.items():
            print(f"{g.name:8s} {name:9s} {statistics.median(r):15.2f} {min(r):8.2f} {max(r):8.2f}")
    k_us, p_us = rigid_body_us(model, args.steps)
    print(
        f"# rigid-body kernels (J, M, nle) {k_us:.2f} us/call vs Pinocchio crba+nle {p_us:.2f} us"
    )


if __name__ == "__main__":
    main()
