"""The HuMADS closed loop (paper Fig. 2): one call of :func:`simulate` is one run.

One physics step (``simulation.dt_s``, 5 ms), top to bottom:

1. **reasoning** (every ``outer_every`` steps, 20 ms): the driver's and the ADS's task reasoning
   (eqs. 1-2) read the vehicle state; between updates their steering references continue along
   their Taylor expansions (``TaskReasoning.reference_at``);
2. **planner**: the angle the hands can plan for (reach) and the desired arm posture, rates and
   accelerations (``PostureTable.plan``, ``.desired``);
3. **controller**: the arm joint torques (eqs. 3-6) from the plant's terms of this step;
4. **ADS**: the steering assist's torque from its observation, through the actuator's limit;
5. **plant**: arms and wheel advance one step under those torques and the column (eq. 7);
6. **vehicle** (every ``outer_every`` steps): the bicycle model advances over the outer step with
   the wheel angle averaged over it.

Each block takes its inputs as arguments and returns its outputs. One exception, said here: the
plant's ``compute()`` returns its terms as the plant's own arrays (refreshed in place every step),
which the controller reads; nothing else is shared. Hands off (``Condition.driver_on_wheel`` is
the one source of truth) the arms rest and only the wheel is integrated. docs/model.md and
docs/performance.md justify the rates.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from humads_pin.blocks.ads.actuator import SteeringActuator
from humads_pin.blocks.ads.protocol import MAX_PREVIEW_S, AdsObservation
from humads_pin.blocks.cabin import CabinLoads, motion_from_vehicle
from humads_pin.blocks.compiled import (
    OUT_COLUMN_TORQUE,
    OUT_HAND_TORQUE,
    OUT_PLANNED,
    OUT_SENSOR,
    OUT_TAU,
    output_size,
)
from humads_pin.blocks.controller import DriverGains, MotionController
from humads_pin.blocks.planner import PostureTable
from humads_pin.blocks.plant import ArmWheelPlant, driver_model, driver_urdf_xml
from humads_pin.blocks.reasoning import TaskReasoning
from humads_pin.blocks.road_reference import RoadReference
from humads_pin.blocks.vehicle import Vehicle
from humads_pin.core.errors import InputError
from humads_pin.scenario.conditions import HANDS_OFF_MODE, Condition
from humads_pin.scenario.scenario import ENGINES, Scenario
from humads_pin.sim.result import OUTER_SIGNALS, SIGNALS, RunResult

__all__ = ["GridSampled", "Models", "simulate", "warm_up_compiled"]


class GridSampled:
    """A function of time tabulated on the outer-loop grid t0 + i dt; exact on grid points.

    The reasoning layers ask for the reference only at grid times (and T_p ahead, a whole number
    of outer steps for the shipped parameters), so one vectorised spline evaluation replaces
    thousands of scalar ones. Off-grid times fall back to the function itself.
    """

    __slots__ = ("_f", "_inv_dt", "_t0", "_values")

    def __init__(self, f: Callable[[Any], Any], t0_s: float, dt_s: float, t1_s: float) -> None:
        n = int(math.floor((t1_s - t0_s) / dt_s + 1e-9)) + 1
        self._values = np.asarray(f(t0_s + dt_s * np.arange(n)), dtype=float).tolist()
        self._f, self._t0, self._inv_dt = f, t0_s, 1.0 / dt_s

    def __call__(self, t: float) -> float:
        """The function's value at time ``t`` [s] (tabulated on grid points)."""
        u = (t - self._t0) * self._inv_dt
        i = round(u)
        if abs(u - i) < 1e-6 and 0 <= i < len(self._values):
            return self._values[i]
        return float(self._f(t))


class Models:
    """The expensive, reusable parts of a run: the Pinocchio model and the posture table."""

    @staticmethod
    def cache_key(scenario: Scenario) -> str:
        """Equal for scenarios that give the same Models (what __init__ reads)."""
        import json

        from humads_pin.core.files import to_jsonable

        return json.dumps(
            to_jsonable([scenario.grip, scenario.column, scenario.simulation, scenario.body]),
            sort_keys=True,
        )

    def __init__(self, scenario: Scenario) -> None:
        self.model = driver_model(scenario.body)  # the bundled URDF, or a scaled body
        sim = scenario.simulation
        plant = ArmWheelPlant(
            self.model, scenario.grip, scenario.column, sim.dt_s, grip_scheme=sim.grip_scheme
        )
        self.table = PostureTable(plant)
        plant.set_state(np.r_[self.table.q_nominal, 0.0])
        try:
            plant.check_step_stable()
        except InputError as exc:
            raise InputError(f"{scenario.source}: simulation.dt_s: {exc}") from None
        #: Gravity torques of the nominal posture (zero steering, at rest, hands unloaded) [N m].
        self.nominal_torque_nm = nominal_torque(plant, self.table)
        self._body = scenario.body
        self._cabin_twin: Any = None

    def cabin_loads(self) -> CabinLoads:
        """A new cabin-load evaluator of this body (plant/cabin.py; own state per run), sharing
        the free-flyer twin model, built on first use."""
        xml = driver_urdf_xml(self._body)
        if self._cabin_twin is None:
            self._cabin_twin = CabinLoads.twin(xml)
        return CabinLoads(xml, self.model, self._cabin_twin)


def warm_up_compiled(verbose: bool = True) -> None:
    """Compile (or load from numba's on-disk cache) every compiled part of the loop, the
    arm-wheel core and the vehicle's RK4, once per process: call it before progress output and
    before forking workers, which then inherit the compiled code. Prints one line to stderr
    (``verbose``) only when the cache is cold."""
    from humads_pin.blocks.compiled import warm_up
    from humads_pin.blocks.vehicle_compiled import warm_up as warm_up_vehicle

    warm_up_vehicle()
    warm_up(verbose=verbose)


def nominal_torque(plant: ArmWheelPlant, table: PostureTable) -> np.ndarray:
    """Gravity torques of the nominal posture (zero steering, at rest, hands unloaded) [N m]."""
    import pinocchio as pin

    q = np.r_[table.q_nominal, 0.0]
    return pin.computeGeneralizedGravity(plant.model, plant.model.createData(), q)[: plant.n_arm]


#: Scalar signals the loop itself logs every physics step, the columns of ``_Log.loop``.
LOOP_SCALARS = ("steering_angle", "steering_ref_driver_raw", "steering_ref_ads", "ads_torque")
#: Signals of the arm-wheel engine, at these indices of its ``outputs`` row (plant/compiled.py).
ENGINE_SCALARS = {
    "driver_torque": OUT_HAND_TORQUE,
    "column_torque": OUT_COLUMN_TORQUE,
    "steering_ref_driver": OUT_PLANNED,
    "sensor_torque": OUT_SENSOR,
}


class _Log:
    """Preallocated signal arrays: one row per physics step of the loop's scalars
    (:data:`LOOP_SCALARS`) and of the engine's outputs (layout OUT_*), joint angles; outer-loop
    signals once per outer step, held."""

    def __init__(self, n: int, every: int, n_arm: int) -> None:
        self.n, self.every, self.n_arm = n, every, n_arm
        self.loop = np.zeros((n, len(LOOP_SCALARS)))
        self.engine = np.zeros((n, output_size(n_arm)))
        self.joint_angle = np.zeros((n, n_arm))
        self.outer = {k: np.zeros((n - 1) // every + 1) for k in OUTER_SIGNALS}

    def signals(self, dt_s: float) -> dict[str, np.ndarray]:
        na, e = self.n_arm, self.engine
        out: dict[str, np.ndarray] = {k: self.loop[:, i].copy() for i, k in enumerate(LOOP_SCALARS)}
        out.update({k: e[:, i].copy() for k, i in ENGINE_SCALARS.items()})
        out["time"] = np.arange(self.n) * dt_s
        for key, arr in self.outer.items():
            out[key] = np.repeat(arr, self.every)[: self.n]
        out["joint_angle"] = self.joint_angle
        out["joint_torque"] = e[:, OUT_TAU : OUT_TAU + na].copy()
        out["joint_angle_desired"] = e[:, OUT_TAU + na : OUT_TAU + 2 * na].copy()
        out["right_hand_force_world"] = e[:, OUT_TAU + 2 * na : OUT_TAU + 2 * na + 3].copy()
        out["left_hand_force_world"] = e[:, OUT_TAU + 2 * na + 3 : OUT_TAU + 2 * na + 6].copy()
        assert set(out) == set(SIGNALS), set(SIGNALS) ^ set(out)
        return out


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
    hands_on = cond.driver_on_wheel
    if hands_on and gains is None:
        raise InputError(f"condition {cond.name!r} has the driver on the wheel: give a mode")
    sim = scenario.simulation
    dt, every = sim.dt_s, sim.outer_every
    dt_out = dt * every
    t0 = scenario.timing.sim_start_s
    n = round(scenario.timing.duration_s / dt) + 1
    trace = scenario.reference_trace()

    # --- the blocks -------------------------------------------------------------------------
    table = models.table
    plant = ArmWheelPlant(
        models.model,
        scenario.grip,
        scenario.column,
        dt,
        grip_scheme=sim.grip_scheme,
        hands_on=hands_on,
    )
    plant.set_state(np.r_[table.q_nominal, 0.0])
    # --- cabin inertial loads (issue 12, [cabin]; off in the paper's scenario) ---
    cabin = models.cabin_loads() if scenario.cabin.inertial_loads and hands_on else None
    plant.cabin_loads = cabin is not None
    # --- end cabin ---
    controller = MotionController(gains, plant.n_arm) if gains is not None else None
    # --- road scenarios (issue 11, study/road_reference.py): a path instead of the time-based
    # trace; None on the overtaking study, whose lines below are unchanged ------------------
    road = trace if isinstance(trace, RoadReference) else None
    road_driver = road.driver_follower() if road is not None else None
    road_ads = road.ads_follower(cond.ads_keeps_lane) if road is not None else None
    frozen = 0.0 if road is not None and road.params.driver_distracted else None
    loads = road is not None and road.has_loads()
    f_ext = m_ext = 0.0
    start = road.initial_state() if road is not None else None
    # --- end road scenarios -----------------------------------------------------------------
    compiled_vehicle = sim.engine != "reference"  # the same RK4, compiled unless "reference"
    vehicle = (
        Vehicle(scenario.vehicle, **start, compiled=compiled_vehicle)
        if start is not None
        else Vehicle(
            scenario.vehicle,
            speed_mps=float(trace.speed(t0)),
            x_m=float(trace.position(t0)),
            y_m=float(trace.lateral(t0)),
            compiled=compiled_vehicle,
        )
    )
    t_end = t0 + scenario.timing.duration_s + dt_out
    t_path = min(trace.t_end_s, t_end + MAX_PREVIEW_S)
    lat, pos, spd = (
        GridSampled(f, t0, dt_out, min(trace.t_end_s, t_end + 1.0))
        for f in (trace.lateral, trace.position, trace.speed)
    )
    hw = sim.reference_derivative_half_width_s
    driver = TaskReasoning(
        scenario.driver,
        dt_out,
        lat,
        pos,
        spd,
        derivative_half_width_s=hw,
        path=road_driver,
        frozen_steering_rad=frozen,
    )
    y_lane = float(trace.lateral(t0))
    ads_path = (lambda _t: y_lane) if cond.ads_keeps_lane else lat
    ads_params = cond.ads_reasoning(scenario)
    # An ADS with the driver's reasoning and path computes exactly the driver's references:
    # share the object instead of running the same arithmetic twice.
    shared = ads_params == scenario.driver and not cond.ads_keeps_lane and frozen is None
    ads_reason = (
        driver
        if shared
        else TaskReasoning(
            ads_params, dt_out, ads_path, pos, spd, derivative_half_width_s=hw, path=road_ads
        )
    )
    ads_on = cond.ads_active
    actuator = SteeringActuator.from_scenario(scenario) if ads_on else None

    def ads_path_clamped(t: float) -> float:  # an assist's preview never leaves the reference
        return ads_path(min(t, t_path))

    nominal = models.nominal_torque_nm
    log = _Log(n, every, plant.n_arm)
    loop_log, engine_log, lo = log.loop, log.engine, log.outer
    na = plant.n_arm
    tau_cols = slice(OUT_TAU, OUT_TAU + na)
    q_d_cols = slice(OUT_TAU + na, OUT_TAU + 2 * na)
    force_cols = slice(OUT_TAU + 2 * na, OUT_TAU + 2 * na + 6)
    wall0 = time.perf_counter()
    delta_sum = 0.0
    pedal = y_ads_ref = 0.0
    a_y = sensor_nm = 0.0
    k_out = 0
    vs: list[float] = []
    # A fused planner-controller-plant core (the registry ENGINES), or None: the reference blocks.
    factory = ENGINES[sim.engine]
    core = factory(plant, table, gains) if hands_on and factory is not None else None
    for k in range(n):
        t = t0 + k * dt
        delta, rate = plant.q[-1], plant.v[-1]
        log.joint_angle[k] = plant.q[:na]
        # 1. reasoning, at the outer rate ----------------------------------------------------
        if k % every == 0:
            vs = vehicle.state.tolist()  # held until the next outer step
            pedal, _ = driver.update(t, vs[0], vs[1], vs[2], vs[3], vs[5])
            if ads_on and not shared:
                ads_pedal, _ = ads_reason.update(t, vs[0], vs[1], vs[2], vs[3], vs[5])
                if not hands_on:
                    pedal = ads_pedal
            if loads:  # road scenario with a gust: loads at the CG's arc length
                f_ext, m_ext = road.loads(road_driver.s_m)  # type: ignore[union-attr]
            a_y = vehicle.lateral_acceleration_mps2(delta, lateral_force_n=f_ext)
            if cabin is not None:  # cabin motion held over the outer step (docs/model.md)
                motion = motion_from_vehicle(
                    vehicle, delta, pedal, scenario.cabin, lateral_force_n=f_ext,
                    yaw_moment_nm=m_ext,
                )  # fmt: skip
                cabin.set_motion(motion)
            k_out = k
            j = k // every
            lo["x"][j], lo["y"][j], lo["y_ref"][j], lo["speed"][j] = vs[0], vs[1], lat(t), vs[5]
            lo["speed_ref"][j], lo["psi"][j], lo["yaw_rate"][j] = spd(t), vs[2], vs[4]
            lo["pedal"][j] = pedal
        since = (k - k_out) * dt
        d_raw, d_raw_dot, d_raw_ddot = driver.reference_at(since)
        # 2. planner and 3. controller (the driver), from the plant's terms of this step; the
        # compiled engine does both inside its plant step (5.) -------------------------------
        if core is None:
            terms = plant.compute()
            if hands_on:
                d_plan = table.plan(d_raw, d_raw_dot, d_raw_ddot, delta, rate)
                q_d, v_d, a_d = table.desired(*d_plan)
                tau = controller.torque(terms, q_d, v_d, a_d, d_plan[0])  # type: ignore[union-attr]
                d_r = d_plan[0]
            else:  # hands off: the arms rest, holding the nominal posture against gravity
                q_d, tau, d_r = table.q_nominal, nominal, d_raw
        # 4. ADS -----------------------------------------------------------------------------
        if actuator is None:
            t_ads, y_ads_ref = 0.0, math.nan
        else:
            y_ads_ref = ads_reason.reference_at(since)[0]
            if actuator.paper_gain is not None:
                # eq. 9 needs only the wheel angle and the ADS reference (SteeringActuator)
                t_ads = actuator.paper_torque(delta, y_ads_ref)
            else:
                obs = AdsObservation(
                    k * dt, delta, rate, sensor_nm,
                    vs[0], vs[1], vs[2], vs[4], vs[5], a_y, y_ads_ref, ads_path_clamped, t,
                )  # fmt: skip
                t_ads = actuator.torque(obs)
        # 5. plant: arms and wheel advance one step ------------------------------------------
        if cabin is not None:  # f_cabin at this step's (q, v), read by both engines
            cabin.generalized_force(plant.q, plant.v, out=plant.cabin_gen_force)
        row = engine_log[k]
        if core is None:  # log the step's start before advance refreshes the plant's arrays
            row[OUT_HAND_TORQUE], row[OUT_COLUMN_TORQUE] = (
                terms.hand_torque_nm,
                plant.column_torque_nm,
            )
            row[OUT_PLANNED], row[tau_cols], row[q_d_cols] = d_r, tau, q_d
            row[force_cols] = terms.hand_force
            plant.advance(tau, t_ads)
            row[OUT_SENSOR] = sensor_nm = plant.sensor_torque_nm
        else:  # planner, controller and plant in one compiled call (plant/compiled.py)
            core.step(d_raw, d_raw_dot, d_raw_ddot, t_ads)
            row[:] = core.outputs
            sensor_nm = row[OUT_SENSOR]
        loop_log[k] = (delta, d_raw, y_ads_ref, t_ads)  # LOOP_SCALARS
        # 6. vehicle, at the outer rate, with the wheel angle averaged over its step
        # (trapezoidal in each physics step: a left-point hold would delay it by dt/2) -------
        delta_sum += 0.5 * (delta + plant.q[-1])
        if (k + 1) % every == 0 and k < n - 1:
            # f_ext, m_ext stay 0 without a gust (the same arithmetic as no loads)
            vehicle.step(
                dt_out, delta_sum / every, pedal, lateral_force_n=f_ext, yaw_moment_nm=m_ext
            )
            delta_sum = 0.0
    plant.check_finite()  # the divergence bound on the final state too (the plant checks every 64)
    wall = time.perf_counter() - wall0
    return RunResult(
        cond.name,
        gains.name if hands_on and gains is not None else HANDS_OFF_MODE,
        scenario,
        plant.arm_joint_names,
        nominal,
        log.signals(dt),
        dt,
        sim_time_s=(n - 1) * dt,
        wall_time_s=wall,
        hands_on=hands_on,
    )
