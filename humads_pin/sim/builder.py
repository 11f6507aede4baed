"""The one builder of a run's blocks: it reads the scenario once and hands each block of the
diagram (sim/diagram.py) its parameters and its implementation.

No block sees the :class:`~humads_pin.scenario.scenario.Scenario`; the choices between
implementations live here, each in a registry or a single expression:

- reference: :data:`REFERENCES` (the time-based trace, or the road);
- reasoning: the driver's, and the ADS's own or the same object when it would compute exactly the
  driver's references (:class:`Reasonings`);
- cabin: :class:`CabinBlock` or :class:`NoCabin`;
- ADS: :class:`~humads_pin.blocks.ads.block.NoAssist`, ``PaperAssist`` or ``PluginAssist``;
- arm: :data:`~humads_pin.blocks.arm.ARM_ENGINES` by ``simulation.engine`` with the hands on,
  :class:`~humads_pin.blocks.arm.HandsOffArm` with them off;
- vehicle: :class:`~humads_pin.blocks.vehicle.Vehicle` (compiled RK4 unless the reference engine).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from humads_pin.blocks.ads.actuator import SteeringActuator
from humads_pin.blocks.ads.block import AdsBlock, NoAssist, PaperAssist, PluginAssist
from humads_pin.blocks.ads.paper import PaperAds
from humads_pin.blocks.ads.protocol import MAX_PREVIEW_S, SteeringAssist, reset_assist
from humads_pin.blocks.ads.registry import describe, make_assist
from humads_pin.blocks.arm import ARM_ENGINES, ArmEngine, HandsOffArm
from humads_pin.blocks.cabin import CabinLoads, CabinParams, motion_from_vehicle
from humads_pin.blocks.controller import DriverGains
from humads_pin.blocks.plant import ArmWheelPlant
from humads_pin.blocks.reasoning import TaskReasoning
from humads_pin.blocks.reference import RunReference
from humads_pin.blocks.road_reference import RoadReference, RoadRunReference
from humads_pin.blocks.vehicle import Vehicle
from humads_pin.core.errors import InputError
from humads_pin.scenario.conditions import Condition
from humads_pin.scenario.scenario import Scenario
from humads_pin.sim.models import Models

__all__ = ["REFERENCES", "Blocks", "CabinBlock", "NoCabin", "Reasonings", "build", "build_ads"]


def _trace_reference(scenario: Scenario, dt_out_s: float, t_end_s: float) -> RunReference:
    trace = scenario.reference_trace()
    assert not isinstance(trace, RoadReference)  # chosen only without [road] kind
    return RunReference(trace, scenario.timing.sim_start_s, dt_out_s, t_end_s)


def _road_reference(scenario: Scenario, dt_out_s: float, t_end_s: float) -> RunReference:
    road = scenario.road_reference()
    assert road is not None  # chosen only when [road] kind is set
    return RoadRunReference(road, dt_out_s, t_end_s)


#: Reference blocks: ``"road"`` when ``[road] kind`` is set, else ``"trace"`` (the paper's).
REFERENCES: dict[str, Callable[[Scenario, float, float], RunReference]] = {
    "trace": _trace_reference,
    "road": _road_reference,
}


class Reasonings:
    """The driver's and the ADS's task reasoning, updated together at the outer rate.

    The pedal that drives the car is the driver's, or the ADS's when the hands are off. When the
    ADS would compute exactly the driver's references (same parameters and path, not frozen),
    one object serves both (``ads is driver``), so the arithmetic is not done twice.
    """

    def __init__(self, driver: TaskReasoning, ads: TaskReasoning, ads_drives_pedal: bool):
        self.driver, self.ads = driver, ads
        shared = ads is driver
        #: Whether the ADS's reasoning needs an update of its own.
        self._ads_update = None if shared else ads.update
        self._ads_drives = ads_drives_pedal and not shared

    def update(self, t_s: float, vs: Sequence[float]) -> float:
        """Update both at reference time ``t_s`` from the vehicle state ``vs`` (x, y, psi, beta,
        r, V); returns the pedal [%] that drives the car."""
        pedal = self.driver.update(t_s, vs[0], vs[1], vs[2], vs[3], vs[5])[0]
        if self._ads_update is not None:
            ads_pedal = self._ads_update(t_s, vs[0], vs[1], vs[2], vs[3], vs[5])[0]
            if self._ads_drives:
                pedal = ads_pedal
        return pedal


class NoCabin:
    """Cabin loads off (the paper): the car's motion does not reach the arms."""

    def update(
        self, vehicle: Vehicle, delta_rad: float, pedal_pct: float, f_n: float, m_nm: float
    ) -> None:
        """Nothing to hold."""


class CabinBlock:
    """The car's motion at the outer step, held as the cabin's motion for the arm engine.

    Args:
        loads: the cabin-load evaluator the arm engine reads each physics step.
        params: the ``[cabin]`` parameters.
    """

    def __init__(self, loads: CabinLoads, params: CabinParams) -> None:
        self.loads, self.params = loads, params

    def update(
        self, vehicle: Vehicle, delta_rad: float, pedal_pct: float, f_n: float, m_nm: float
    ) -> None:
        """Hold the cabin's motion over the next outer step (docs/model.md)."""
        motion = motion_from_vehicle(
            vehicle, delta_rad, pedal_pct, self.params, lateral_force_n=f_n, yaw_moment_nm=m_nm
        )
        self.loads.set_motion(motion)


def build_assist(scenario: Scenario) -> SteeringActuator:
    """The scenario's assist (``[ads] controller``), built, reset, behind the actuator's limit."""
    ads = scenario.ads
    if ads.controller == "paper":
        assist: SteeringAssist = PaperAds(ads.gain_nm_per_rad)
    else:
        assist = make_assist(ads.controller, ads.params, scenario.base_dir)
    label = describe(ads.controller)
    reset_assist(assist, scenario, label)  # the plug-in protocol hands a user's assist the scenario
    return SteeringActuator(assist, ads.torque_limit_nm, label)


def build_ads(
    scenario: Scenario,
    cond: Condition,
    reasoning: TaskReasoning,
    path_m_of_t: Callable[[float], float],
    path_end_s: float,
) -> tuple[AdsBlock, SteeringActuator | None]:
    """The ADS block of ``cond`` and its actuator (None when the ADS is off)."""
    if not cond.ads_active:
        return NoAssist(), None
    actuator = build_assist(scenario)
    if actuator.paper_gain is not None:
        return PaperAssist(actuator, reasoning), actuator
    return PluginAssist(actuator, reasoning, path_m_of_t, path_end_s), actuator


@dataclass
class Blocks:
    """Every block of one run, built (the diagram's implementations), and the run's timing."""

    reference: RunReference
    reasonings: Reasonings
    cabin: NoCabin | CabinBlock
    ads: AdsBlock
    actuator: SteeringActuator | None
    arm: ArmEngine
    vehicle: Vehicle
    #: Physics step [s], physics steps per outer step, number of physics steps logged.
    dt_s: float
    every: int
    n_steps: int
    #: Reference time of the first step [s].
    t0_s: float
    #: Gravity torques of the nominal posture [N m] (the metrics' zero of workload).
    nominal_torque_nm: np.ndarray


def build(scenario: Scenario, cond: Condition, gains: DriverGains | None, models: Models) -> Blocks:
    """Every block of one run of ``scenario`` in ``cond`` with the driver's ``gains``."""
    hands_on = cond.driver_on_wheel
    if hands_on and gains is None:
        raise InputError(f"condition {cond.name!r} has the driver on the wheel: give a mode")
    sim = scenario.simulation
    dt, every = sim.dt_s, sim.outer_every
    dt_out = dt * every
    t0 = scenario.timing.sim_start_s
    n = round(scenario.timing.duration_s / dt) + 1
    t_end = t0 + scenario.timing.duration_s + dt_out

    # reference
    reference = REFERENCES["road" if scenario.road.kind else "trace"](scenario, dt_out, t_end)
    lat, pos, spd = reference.lateral, reference.position, reference.speed

    # reasoning: the driver's, and the ADS's own unless it equals the driver's
    hw = sim.reference_derivative_half_width_s
    frozen = 0.0 if reference.driver_distracted else None
    driver = TaskReasoning(
        scenario.driver,
        dt_out,
        lat,
        pos,
        spd,
        derivative_half_width_s=hw,
        path=reference.driver_path(),
        frozen_steering_rad=frozen,
    )
    y_lane = float(reference.schedule.lateral(t0))
    ads_lateral: Callable[[float], float] = (lambda _t: y_lane) if cond.ads_keeps_lane else lat
    ads_params = cond.ads_reasoning(scenario)
    shared = ads_params == scenario.driver and not cond.ads_keeps_lane and frozen is None
    ads_reasoning = (
        driver
        if shared
        else TaskReasoning(
            ads_params,
            dt_out,
            ads_lateral,
            pos,
            spd,
            derivative_half_width_s=hw,
            path=reference.ads_path(cond.ads_keeps_lane),
        )
    )
    reasonings = Reasonings(driver, ads_reasoning, ads_drives_pedal=not hands_on)

    # ADS
    t_path = min(reference.t_end_s, t_end + MAX_PREVIEW_S)
    ads, actuator = build_ads(scenario, cond, ads_reasoning, ads_lateral, t_path)

    # arm and cabin
    table = models.table
    plant = ArmWheelPlant(
        models.model, scenario.grip, scenario.column, dt, grip_scheme=sim.grip_scheme,
        hands_on=hands_on,
    )  # fmt: skip
    plant.set_state(np.r_[table.q_nominal, 0.0])
    loads = models.cabin_loads() if scenario.cabin.inertial_loads and hands_on else None
    cabin: NoCabin | CabinBlock = NoCabin() if loads is None else CabinBlock(loads, scenario.cabin)
    arm: ArmEngine = (
        ARM_ENGINES[sim.engine](plant, table, gains, loads)
        if hands_on
        else HandsOffArm(plant, table, models.nominal_torque_nm)
    )

    # vehicle: the same RK4, compiled unless the reference engine
    vehicle = Vehicle(
        scenario.vehicle, **reference.initial_state(), compiled=sim.engine != "reference"
    )
    return Blocks(
        reference, reasonings, cabin, ads, actuator, arm, vehicle, dt, every, n, t0,
        models.nominal_torque_nm,
    )  # fmt: skip
