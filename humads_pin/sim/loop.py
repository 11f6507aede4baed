"""The closed loop (paper Fig. 2): one call of :func:`simulate` is one run.

The loop runs the blocks of the diagram (sim/diagram.py ``BLOCKS``) in its order, each at its
rate, and logs the signals in the diagram's layout. It has no engine branch and no road branch:
the builder (sim/builder.py) chose every implementation. Each outer step (``outer_every``
physics steps, 20 ms) runs, top to bottom:

1. ``reference``: where the car should be now (logged);
2. ``reasoning``: the driver's and the ADS's task reasoning (eqs. 1-2) read the vehicle state;
3. ``loads``: the loads on the car at its arc length (a gust on a road);
4. ``cabin``: the car's motion, held by the arm engine as the cabin's over the outer step;
5. ``steering``: the aligning load on the lower column, held by the arm's plant (EPS only);

then each of its physics steps (``simulation.dt_s``, 5 ms):

6. ``ads``: the assist's torque from its observation, through the actuator's limit;
7. ``arm``: planner, controller and arm-wheel plant advance one step (one engine);

and at its end:

8. ``vehicle``: the bicycle model advances over the outer step with the pinion angle (the
   wheel angle with the paper's column) averaged over it (trapezoidal in each physics step: a
   left-point hold would delay it by dt/2).

Between outer steps the reasonings' steering references continue along their Taylor expansions
(``TaskReasoning.reference_at``). docs/model.md and docs/performance.md justify the rates.
"""

from __future__ import annotations

import math
import time

import numpy as np

from humads_pin.blocks.arm import output_columns
from humads_pin.blocks.compiled import warm_up as warm_up_core
from humads_pin.blocks.controller import DriverGains
from humads_pin.blocks.vehicles import warm_up as warm_up_vehicle
from humads_pin.kernels.ik import warm_up as warm_up_ik
from humads_pin.scenario.conditions import HANDS_OFF_MODE, Condition
from humads_pin.scenario.scenario import Scenario
from humads_pin.sim.builder import Blocks, build
from humads_pin.sim.compiled_loop import CompiledPlan, compiled_plan, run_compiled
from humads_pin.sim.compiled_loop import warm_up as warm_up_loop
from humads_pin.sim.diagram import (
    OUTER,
    PHYSICS,
    SIGNAL_BY_NAME,
    SIGNAL_LIST,
    SIGNALS,
    log_layout,
)
from humads_pin.sim.models import Models
from humads_pin.sim.provenance import implementations, plugin_files
from humads_pin.sim.result import RunResult

__all__ = ["OuterLoop", "run_blocks", "run_result", "simulate", "warm_up_compiled"]

#: Physics-rate signals the loop itself logs, one column each: every logged physics-rate
#: signal of the diagram but the arm engine's outputs, the joint angles and the clock.
LOOP_SIGNALS: tuple[str, ...] = tuple(
    s.name
    for s in SIGNAL_LIST
    if s.logged and s.rate == PHYSICS and s.name not in (*output_columns(), "joint_angle", "time")
)
#: The column sensor's column in the arm engine's outputs.
_SENSOR_COL = output_columns()["sensor_torque"].start


def warm_up_compiled(verbose: bool = True) -> None:
    """Compile (or load from numba's on-disk cache) every compiled part of the loop, the
    arm-wheel core, the posture table's IK, the vehicle models' RK4 and the loop compiled end
    to end (sim/compiled_loop.py), once per process: call it before progress output and before
    forking workers, which then inherit the compiled code. Prints one line to stderr
    (``verbose``) only when the cache is cold."""
    warm_up_vehicle()
    warm_up_ik()
    warm_up_core(verbose=verbose)
    warm_up_loop(verbose=verbose)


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
    return run_result(scenario, cond, gains, blocks, signals, wall)


def run_result(
    scenario: Scenario,
    cond: Condition,
    gains: DriverGains | None,
    blocks: Blocks,
    signals: dict[str, np.ndarray],
    wall_s: float,
) -> RunResult:
    """The :class:`RunResult` of a run of ``blocks`` whose log is ``signals`` (no metrics)."""
    hands_on = cond.driver_on_wheel
    return RunResult(
        cond.name,
        gains.name if hands_on and gains is not None else HANDS_OFF_MODE,
        scenario,
        blocks.arm.plant.arm_joint_names,
        blocks.nominal_torque_nm,
        signals,
        blocks.timing.dt_s,
        sim_time_s=(blocks.timing.n_steps - 1) * blocks.timing.dt_s,
        wall_time_s=wall_s,
        hands_on=hands_on,
        blocks=implementations(blocks),
        plugins=plugin_files(blocks),
    )


def run_blocks(b: Blocks) -> tuple[dict[str, np.ndarray], float]:
    """Run the built blocks over the whole run in the diagram's order (sim/diagram.py BLOCKS);
    returns the logged signals (SIGNALS, arrays of one row per physics step) and the loop's
    wall time [s]."""
    loop = OuterLoop(b)
    plan = compiled_plan(b)
    if not isinstance(plan, str):
        warm_up_loop()  # numba's first compile of the loop is not the run's wall time
    wall0 = time.perf_counter()
    # The whole run in one compiled call when every block is a built-in it has; else (or to
    # reproduce a failure with the blocks' own message) the blocks one by one.
    if isinstance(plan, str) or not loop.run_compiled(plan):
        b.loop = (
            f"OuterLoop, block by block ({plan})"
            if isinstance(plan, str)
            else ("OuterLoop, block by block (replaying a failed compiled run)")
        )
        for j in range(loop.n_outer):
            loop.begin(j)
            loop.advance(j)
    else:
        b.loop = "compiled end to end (sim/compiled_loop.py)"
    loop.finish()
    wall = time.perf_counter() - wall0
    return loop.signals(), wall


class OuterLoop:
    """One run's outer steps over built blocks, and its log: the one loop body that
    :func:`run_blocks` and the step-wise session (experiments/session.py) both run.

    Outer step ``j`` is :meth:`begin` (reference, reasoning, loads and cabin at the outer rate,
    reading the vehicle state held over the step) then :meth:`advance` (ADS and arm at the
    physics rate, then the vehicle over the step). A caller may act between the two: the session
    reads the assist's observation there, and sets an external vehicle's state before
    :meth:`begin`.

    Args:
        b: the run's built blocks (sim/builder.py ``build``).
    """

    def __init__(self, b: Blocks) -> None:
        self.blocks = b
        tm = b.timing
        plant = b.arm.plant
        na = plant.n_arm
        #: Outer steps of the run (the last may hold fewer than ``every`` physics steps).
        self.n_outer = (tm.n_steps - 1) // tm.every + 1
        #: Signal -> its column of :attr:`outer_log` (one row per outer step).
        self.outer_cols = {k: s.start for k, s in log_layout(na, OUTER).items()}
        self.outer_log = np.zeros((self.n_outer, len(self.outer_cols)))
        c = {k: i for i, k in enumerate(LOOP_SIGNALS)}
        self._loop_index = (
            c["steering_angle"], c["pinion_angle"], c["steering_ref_driver_raw"],
            c["steering_ref_ads"], c["ads_torque"],
        )  # fmt: skip
        #: The ADS torque's column in :attr:`loop_log`.
        self.ads_torque_col = c["ads_torque"]
        self.loop_log = np.zeros((tm.n_steps, len(LOOP_SIGNALS)))
        self.arm_log = np.zeros((tm.n_steps, b.arm.outputs.shape[0]))
        self.joint_log = np.zeros((tm.n_steps, na))
        #: The column sensor of the last physics step [N m] (the ADS observes it).
        self.sensor_nm = 0.0
        #: Held over the current outer step (set by :meth:`begin`): the vehicle state (x, y,
        #: psi, beta, r, V), the pedal [%], the external lateral force [N] and yaw moment
        #: [N m], the lateral acceleration [m/s^2].
        self.vs: list[float] = []
        self.pedal = self.f_ext = self.m_ext = self.a_y = 0.0
        #: The angle that steers the car (the wheel's with the paper's column, the pinion's with
        #: the EPS, hand-wheel units) averaged over the last advanced outer step (trapezoidal)
        #: [rad]: what the vehicle is stepped with.
        self.delta_mean = math.nan
        # What each step reads, bound once (the blocks and their arrays live for the run; the
        # engines advance q and v in place, q_arm and the road angle are views).
        cols = self.outer_cols
        self._outer_index = tuple(
            cols[k]
            for k in (
                "x", "y", "psi", "yaw_rate", "speed", "lateral_acceleration", "y_ref",
                "speed_ref", "pedal",
            )
        )  # fmt: skip
        self._outer_blocks = (
            tm.dt_s, tm.every, tm.t0_s, plant.road_angle, b.reference, b.reasoning, b.loads,
            b.cabin, b.steering, plant.hold_aligning_load, b.arm, b.vehicle,
        )  # fmt: skip
        self._physics = (
            tm.dt_s, tm.every, tm.n_steps, tm.t0_s, plant.q, plant.v, plant.q[:na],
            plant.road_angle, b.reasoning.driver.reference_at, b.arm.step, b.arm.outputs,
            b.ads.torque, self.loop_log, self.arm_log, self.joint_log,
        )  # fmt: skip

    def run_compiled(self, plan: CompiledPlan) -> bool:
        """The whole run at once, compiled (sim/compiled_loop.py), into this loop's logs;
        False when it failed and the blocks are back at their start (run :meth:`begin` and
        :meth:`advance` then)."""
        return run_compiled(
            self.blocks, plan, self.outer_log, np.array(self._outer_index, dtype=np.int64),
            self.loop_log, np.array(self._loop_index, dtype=np.int64), self.arm_log,
            self.joint_log,
        )  # fmt: skip

    def first_step(self, j: int) -> int:
        """Index of the first physics step of outer step ``j``."""
        return j * self.blocks.timing.every

    def begin(self, j: int) -> None:
        """The outer-rate blocks of outer step ``j``: reference, reasoning, loads, cabin,
        steering."""
        (dt, every, t0, road, reference, reasoning, loads, cabin, steering, hold_aligning, arm,
         vehicle) = self._outer_blocks  # fmt: skip
        x_c, y_c, psi_c, r_c, v_c, ay_c, yref_c, vref_c, pedal_c = self._outer_index
        t_out = t0 + j * every * dt
        delta = road[0]
        vs = vehicle.state.tolist()  # x, y, psi, beta, r, V: held over this outer step
        row = self.outer_log[j]
        # reference -> reasoning -> loads -> cabin, at the outer rate
        row[yref_c], row[vref_c] = reference.lateral(t_out), reference.speed(t_out)
        pedal = reasoning.update(t_out, vs)
        f_ext, m_ext = loads.loads(reasoning.arc_length_m())
        self.a_y = vehicle.lateral_acceleration_mps2(delta, lateral_force_n=f_ext)
        arm.hold_cabin_motion(cabin.motion(vehicle, delta, pedal, f_ext, m_ext))
        hold_aligning(steering.load(vehicle, delta))
        row[x_c], row[y_c], row[psi_c], row[r_c], row[v_c] = vs[0], vs[1], vs[2], vs[4], vs[5]
        row[ay_c], row[pedal_c] = self.a_y, pedal
        self.vs, self.pedal, self.f_ext, self.m_ext = vs, pedal, f_ext, m_ext

    def advance(self, j: int) -> None:
        """The physics-rate blocks of outer step ``j`` (ADS, arm), then the vehicle over it."""
        (dt, every, n, t0, q, v, q_arm, road, driver_reference, arm_step, arm_out, ads_torque,
         loop_log, arm_log, joint_log) = self._physics  # fmt: skip
        steer_c, pin_c, draw_c, yads_c, tads_c = self._loop_index
        sensor_col = _SENSOR_COL
        vs, a_y, sensor_nm = self.vs, self.a_y, self.sensor_nm
        k0 = j * every
        # ads -> arm, at the physics rate
        delta_sum = 0.0
        for k in range(k0, min(k0 + every, n)):
            since = (k - k0) * dt
            delta, rate, steer0 = q[-1], v[-1], road[0]
            joint_log[k] = q_arm
            d_raw, d_raw_dot, d_raw_ddot = driver_reference(since)
            t_k = k * dt
            t_ads, y_ads_ref = ads_torque(t_k, t0 + t_k, since, delta, rate, sensor_nm, vs, a_y)
            arm_step(d_raw, d_raw_dot, d_raw_ddot, t_ads)
            arm_log[k] = arm_out
            sensor_nm = arm_log[k, sensor_col]
            lrow = loop_log[k]
            lrow[steer_c], lrow[draw_c], lrow[yads_c], lrow[tads_c] = delta, d_raw, y_ads_ref, t_ads
            lrow[pin_c] = steer0
            delta_sum += 0.5 * (steer0 + road[0])
        self.sensor_nm = sensor_nm
        self.delta_mean = delta_sum / every
        # vehicle, over the outer step that just ran (none after the last logged step)
        if k0 + every < n:
            self.blocks.vehicle.step(
                dt * every, self.delta_mean, self.pedal, lateral_force_n=self.f_ext,
                yaw_moment_nm=self.m_ext,
            )  # fmt: skip

    def finish(self) -> None:
        """The divergence bound on the final state too (the plant checks every 64 steps)."""
        self.blocks.arm.plant.check_finite()

    def signals(self) -> dict[str, np.ndarray]:
        """The run's log as named signals (sim/diagram.py SIGNALS), every physics step."""
        tm = self.blocks.timing
        return _signals(
            tm.n_steps,
            tm.every,
            self.blocks.arm.plant.n_arm,
            self.outer_log,
            self.loop_log,
            self.arm_log,
            self.joint_log,
            tm.dt_s,
        )


def _signals(
    n: int,
    every: int,
    na: int,
    outer_log: np.ndarray,
    loop_log: np.ndarray,
    arm_log: np.ndarray,
    joint_log: np.ndarray,
    dt: float,
) -> dict[str, np.ndarray]:
    """The run's log as named signals (sim/diagram.py SIGNALS), every physics step."""
    out: dict[str, np.ndarray] = {"time": np.arange(n) * dt, "joint_angle": joint_log}
    for name, cols in log_layout(na, OUTER).items():  # held over each outer step
        out[name] = np.repeat(outer_log[:, cols.start], every)[:n]
    for i, name in enumerate(LOOP_SIGNALS):
        out[name] = loop_log[:, i].copy()
    for name, cols in output_columns().items():
        block = arm_log[:, cols]
        out[name] = block[:, 0].copy() if SIGNAL_BY_NAME[name].width == 1 else block.copy()
    missing = set(SIGNALS) ^ set(out)
    assert not missing, f"the loop's log and sim/diagram.py SIGNALS differ: {sorted(missing)}"
    return out
