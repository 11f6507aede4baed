"""The closed loop (paper Fig. 2): one call of :func:`simulate` is one run.

The loop runs the blocks of the diagram (sim/diagram.py) in its order, each at its rate, and
logs the signals in the diagram's layout. It has no engine branch and no road branch: the
builder (sim/builder.py) chose every implementation. Each outer step (``outer_every`` physics
steps, 20 ms) runs, top to bottom:

1. ``reasoning``: the driver's and the ADS's task reasoning (eqs. 1-2) read the vehicle state;
2. ``reference``: the loads on the car now (a gust at the car's arc length on a road);
3. ``cabin``: the car's motion held as the cabin's for the arm engine;

then each of its physics steps (``simulation.dt_s``, 5 ms):

4. ``ads``: the assist's torque from its observation, through the actuator's limit;
5. ``arm``: planner, controller and arm-wheel plant advance one step (one engine);

and at its end:

6. ``vehicle``: the bicycle model advances over the outer step with the wheel angle averaged
   over it (trapezoidal in each physics step: a left-point hold would delay it by dt/2).

Between outer steps the reasonings' steering references continue along their Taylor expansions
(``TaskReasoning.reference_at``). docs/model.md and docs/performance.md justify the rates.
"""

from __future__ import annotations

import time

import numpy as np

from humads_pin.blocks.arm import output_columns
from humads_pin.blocks.controller import DriverGains
from humads_pin.scenario.conditions import HANDS_OFF_MODE, Condition
from humads_pin.scenario.scenario import Scenario
from humads_pin.sim.builder import Blocks, build
from humads_pin.sim.diagram import OUTER, SIGNAL_BY_NAME, SIGNALS, log_layout
from humads_pin.sim.models import Models
from humads_pin.sim.result import RunResult

__all__ = ["run_blocks", "simulate"]

#: Physics-rate signals the loop itself writes, in the order of its log row (the others of that
#: rate are the arm engine's ``outputs``, blocks/arm.py).
LOOP_SIGNALS = ("steering_angle", "steering_ref_driver_raw", "steering_ref_ads", "ads_torque")
#: Outer-rate signals in the order of the loop's outer row; the diagram's log layout must agree.
OUTER_ROW = ("x", "y", "psi", "yaw_rate", "speed", "y_ref", "speed_ref", "pedal")
if tuple(log_layout(0, OUTER)) != OUTER_ROW:  # pragma: no cover - a diagram edit needs the loop's
    raise ImportError("sim/diagram.py's outer signals and the loop's outer row differ")

#: Column of the column sensor in an arm engine's ``outputs`` row (read by the ADS next step).
SENSOR_COLUMN = output_columns(0)["sensor_torque"].start


def simulate(
    scenario: Scenario,
    cond: Condition,
    gains: DriverGains | None,
    models: Models | None = None,
) -> RunResult:
    """Run one simulation of ``scenario`` in condition ``cond`` with the driver's ``gains``
    (ignored, and may be None, when the hands are off); returns every signal at the physics
    rate. Raises SimulationError (exit 3) on divergence or a failing ADS plug-in."""
    models = models or Models(scenario)
    blocks = build(scenario, cond, gains, models)
    signals, wall = run_blocks(blocks)
    hands_on = cond.driver_on_wheel
    return RunResult(
        cond.name,
        gains.name if hands_on and gains is not None else HANDS_OFF_MODE,
        scenario,
        blocks.arm.plant.arm_joint_names,
        blocks.nominal_torque_nm,
        signals,
        blocks.dt_s,
        sim_time_s=(blocks.n_steps - 1) * blocks.dt_s,
        wall_time_s=wall,
        hands_on=hands_on,
    )


def run_blocks(b: Blocks) -> tuple[dict[str, np.ndarray], float]:
    """Run the built blocks over the whole run; returns the logged signals (sim/diagram.py
    SIGNALS, arrays of one row per physics step) and the loop's wall time [s]."""
    dt, every, n, t0 = b.dt_s, b.every, b.n_steps, b.t0_s
    dt_out = dt * every
    reasonings, reference, cabin, ads, arm, vehicle = (
        b.reasonings, b.reference, b.cabin, b.ads, b.arm, b.vehicle,
    )  # fmt: skip
    driver_reference = reasonings.driver.reference_at
    lateral, speed = reference.lateral, reference.speed
    plant = arm.plant
    q, v = plant.q, plant.v
    na = plant.n_arm
    arm_step, arm_out, ads_torque = arm.step, arm.outputs, ads.torque

    n_outer = (n - 1) // every + 1
    outer_cols = log_layout(na, OUTER)
    outer_log = np.zeros((n_outer, max(s.stop for s in outer_cols.values())))
    loop_log = np.zeros((n, len(LOOP_SIGNALS)))
    arm_log = np.zeros((n, arm_out.shape[0]))
    joint_log = np.zeros((n, na))

    wall0 = time.perf_counter()
    sensor_nm = 0.0
    for j in range(n_outer):
        k0 = j * every
        t_out = t0 + k0 * dt
        delta = q[-1]
        # 1.-3. the outer-rate blocks, from the vehicle state held over this outer step
        vs = vehicle.state.tolist()
        pedal = reasonings.update(t_out, vs)
        f_ext, m_ext = reference.loads()
        a_y = vehicle.lateral_acceleration_mps2(delta, lateral_force_n=f_ext)
        cabin.update(vehicle, delta, pedal, f_ext, m_ext)
        outer_log[j] = (vs[0], vs[1], vs[2], vs[4], vs[5], lateral(t_out), speed(t_out), pedal)
        # 4.-5. the physics-rate blocks
        delta_sum = 0.0
        for k in range(k0, min(k0 + every, n)):
            since = (k - k0) * dt
            delta, rate = q[-1], v[-1]
            joint_log[k] = q[:na]
            d_raw, d_raw_dot, d_raw_ddot = driver_reference(since)
            t_k = k * dt
            t_ads, y_ads_ref = ads_torque(t_k, t0 + t_k, since, delta, rate, sensor_nm, vs, a_y)
            arm_step(d_raw, d_raw_dot, d_raw_ddot, t_ads)
            arm_log[k] = arm_out
            sensor_nm = arm_log[k, SENSOR_COLUMN]
            loop_log[k] = (delta, d_raw, y_ads_ref, t_ads)  # LOOP_SIGNALS
            delta_sum += 0.5 * (delta + q[-1])
        # 6. the vehicle over the outer step (none after the last logged step)
        if k0 + every < n:
            vehicle.step(
                dt_out, delta_sum / every, pedal, lateral_force_n=f_ext, yaw_moment_nm=m_ext
            )
    plant.check_finite()  # the divergence bound on the final state too (the plant checks every 64)
    wall = time.perf_counter() - wall0
    return _signals(n, dt, every, na, outer_log, outer_cols, loop_log, arm_log, joint_log), wall


def _signals(
    n: int,
    dt: float,
    every: int,
    na: int,
    outer_log: np.ndarray,
    outer_cols: dict[str, slice],
    loop_log: np.ndarray,
    arm_log: np.ndarray,
    joint_log: np.ndarray,
) -> dict[str, np.ndarray]:
    """The run's log as named signals (sim/diagram.py SIGNALS), every physics step."""
    out: dict[str, np.ndarray] = {"time": np.arange(n) * dt, "joint_angle": joint_log}
    for name, cols in outer_cols.items():  # held over each outer step
        out[name] = np.repeat(outer_log[:, cols.start], every)[:n]
    for i, name in enumerate(LOOP_SIGNALS):
        out[name] = loop_log[:, i].copy()
    for name, cols in output_columns(na).items():
        block = arm_log[:, cols]
        out[name] = block[:, 0].copy() if SIGNAL_BY_NAME[name].width == 1 else block.copy()
    missing = set(SIGNALS) ^ set(out)
    assert not missing, f"the loop's log and sim/diagram.py SIGNALS differ: {sorted(missing)}"
    return out
