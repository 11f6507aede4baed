"""The one builder of a run's blocks: it reads the scenario once and hands each block of the
diagram (sim/diagram.py) its parameters and its implementation.

No block sees the :class:`~humads_pin.scenario.scenario.Scenario`; the choices between
implementations live here, one builder per block of the diagram in :data:`BUILDERS`, run in
the diagram's order:

- reference: :data:`REFERENCES` (the time-based trace, or the road);
- reasoning: the driver's, and the ADS's own or the same object when it would compute exactly the
  driver's references (:class:`Reasonings`);
- loads: ``NoLoads`` or a road's gust (``GustAlongPath``, blocks/crosswind.py);
- cabin: :class:`CabinBlock` or :class:`NoCabin`;
- steering: :data:`~humads_pin.blocks.steering.STEERING_MODELS` by ``[steering] model`` (the
  paper's column, or the EPS: the arm's plant then gets its parameters);
- ADS: :class:`~humads_pin.blocks.ads.block.NoAssist`, ``PaperAssist`` or ``PluginAssist``;
- arm: :data:`~humads_pin.blocks.arm.ARM_ENGINES` by ``simulation.engine`` with the hands on,
  :class:`~humads_pin.blocks.arm.HandsOffArm` with them off;
- vehicle: ``[vehicle] model`` of blocks/vehicles.py VEHICLE_MODELS, the linear
  :class:`~humads_pin.blocks.vehicle.Vehicle` by default (compiled RK4 unless the reference engine).

A step-wise session (experiments/session.py) may name blocks the caller drives (``external``,
:data:`EXTERNAL_BLOCKS`): then the vehicle is an ``ExternalVehicle`` and the ADS a
``HeldTorque`` assist behind the scenario's actuator (blocks/external.py).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from humads_pin.blocks.ads.actuator import SteeringActuator
from humads_pin.blocks.ads.block import AdsBlock, NoAssist, PaperAssist, PluginAssist
from humads_pin.blocks.ads.paper import PaperAds
from humads_pin.blocks.ads.protocol import MAX_PREVIEW_S, SteeringAssist, reset_assist
from humads_pin.blocks.ads.registry import BUILTIN_ASSISTS, make_assist
from humads_pin.blocks.arm import ARM_ENGINES, ArmEngine, HandsOffArm
from humads_pin.blocks.cabin import CabinMotion, CabinParams, motion_from_vehicle
from humads_pin.blocks.controller import DriverGains
from humads_pin.blocks.crosswind import GustAlongPath, NoLoads
from humads_pin.blocks.driver.registry import make_law
from humads_pin.blocks.external import ExternalVehicle, HeldTorque
from humads_pin.blocks.plant import ArmWheelPlant
from humads_pin.blocks.reasoning import TaskReasoning
from humads_pin.blocks.reference import RunReference
from humads_pin.blocks.road_reference import RoadReference, RoadRunReference
from humads_pin.blocks.single_track import SingleTrackVehicle
from humads_pin.blocks.steering import STEERING_MODELS, SteeringBlock
from humads_pin.blocks.vehicle import Vehicle, VehicleParams, stability_factor
from humads_pin.blocks.vehicles import make_vehicle
from humads_pin.core.config import unknown_key
from humads_pin.core.errors import InputError
from humads_pin.core.plugins import describe
from humads_pin.scenario.conditions import Condition
from humads_pin.scenario.scenario import Scenario
from humads_pin.sim.diagram import BLOCKS
from humads_pin.sim.models import Models

__all__ = [
    "BUILDERS",
    "EXTERNAL_BLOCKS",
    "REFERENCES",
    "Blocks",
    "BuildContext",
    "CabinBlock",
    "NoCabin",
    "Reasonings",
    "RunTiming",
    "build",
    "build_ads",
]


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
    one object serves both (``ads is driver``), so the arithmetic is not done twice; with the
    ADS off its reasoning is not updated at all.

    Args:
        driver: the driver's task reasoning.
        ads: the ADS's (``driver`` itself when shared).
        ads_active: whether the ADS acts in this condition.
        ads_drives_pedal: whether the ADS's pedal drives the car (hands off).
        ads_lateral: the ADS's desired lateral position [m] against reference time [s].
        driver_path: the driver's path follower (road scenarios; its arc length ``s_m``), or
            None.
    """

    def __init__(
        self,
        driver: TaskReasoning,
        ads: TaskReasoning,
        *,
        ads_active: bool,
        ads_drives_pedal: bool,
        ads_lateral: Callable[[float], float],
        driver_path: Any = None,
    ) -> None:
        self.driver, self.ads, self.ads_lateral = driver, ads, ads_lateral
        self._driver_path: Any = driver_path
        own = ads_active and ads is not driver
        #: The ADS's own update, or None (shared with the driver, or the ADS off).
        self._ads_update = ads.update if own else None
        self._ads_drives = ads_drives_pedal and own

    def update(self, t_s: float, vs: Sequence[float]) -> float:
        """Update both at reference time ``t_s`` from the vehicle state ``vs`` (x, y, psi, beta,
        r, V); returns the pedal [%] that drives the car."""
        pedal = self.driver.update(t_s, vs[0], vs[1], vs[2], vs[3], vs[5], vs[4])[0]
        if self._ads_update is not None:
            ads_pedal = self._ads_update(t_s, vs[0], vs[1], vs[2], vs[3], vs[5], vs[4])[0]
            if self._ads_drives:
                pedal = ads_pedal
        return pedal

    @property
    def ads_drives_pedal(self) -> bool:
        """Whether the ADS's own pedal drives the car (hands off, its own reasoning)."""
        return self._ads_drives

    def arc_length_m(self) -> float:
        """The car's arc length along the driver's path at the last update [m] (NaN without a
        path: the time-based reference)."""
        path = self._driver_path
        return math.nan if path is None else float(path.s_m)


class NoCabin:
    """Cabin loads off (the paper): the car's motion does not reach the arms."""

    def motion(
        self,
        vehicle: Vehicle | SingleTrackVehicle | ExternalVehicle,
        delta_rad: float,
        pedal_pct: float,
        f_n: float,
        m_nm: float,
    ) -> None:
        """No cabin motion (the diagram's ``cabin_motion``: none)."""
        return None


class CabinBlock:
    """The car's motion at the outer step (the diagram's ``cabin_motion``), which the arm
    engine holds over the outer step as the cabin's (docs/model.md).

    Args:
        params: the ``[cabin]`` parameters.
    """

    def __init__(self, params: CabinParams) -> None:
        self.params = params

    def motion(
        self,
        vehicle: Vehicle | SingleTrackVehicle | ExternalVehicle,
        delta_rad: float,
        pedal_pct: float,
        f_n: float,
        m_nm: float,
    ) -> CabinMotion:
        """The cabin's motion from the car's state and the inputs it holds over its next step
        (wheel angle [rad], pedal [%], external lateral force [N] and yaw moment [N m])."""
        # The builder refuses cabin loads with an external vehicle (build_cabin); the cabin's
        # motion is the bicycle model's (motion_from_vehicle reads its rates).
        if isinstance(vehicle, SingleTrackVehicle):
            raise InputError(
                "cabin.inertial_loads=true is invalid with vehicle.model='single_track': "
                "allowed: vehicle.model='linear' or cabin.inertial_loads=false"
            )
        assert isinstance(vehicle, Vehicle)
        return motion_from_vehicle(
            vehicle, delta_rad, pedal_pct, self.params, lateral_force_n=f_n, yaw_moment_nm=m_nm
        )


def build_assist(scenario: Scenario) -> SteeringActuator:
    """The scenario's assist (``[ads] controller``), built, reset, behind the actuator's limit."""
    ads = scenario.ads
    if ads.controller == "paper":
        assist: SteeringAssist = PaperAds(ads.gain_nm_per_rad)
    else:
        assist = make_assist(ads.controller, ads.params, scenario.base_dir)
    label = describe(ads.controller)
    # The plug-in protocol hands a user's assist the scenario: a deep copy, so whatever its
    # reset() changes (a dict of modes, a frozen field forced) reaches no later run. The
    # built-in assists' reset() reads none of it (a user's subclass of one is a plug-in):
    # the copy, ~1 ms, would be a tenth of a population's per-run build.
    builtin = type(assist) in BUILTIN_ASSISTS.values()
    reset_assist(assist, scenario if builtin else copy.deepcopy(scenario), label)
    return SteeringActuator(assist, ads.torque_limit_nm, label)


def build_ads(
    scenario: Scenario,
    cond: Condition,
    reasoning: TaskReasoning,
    path_end_s: float,
) -> AdsBlock:
    """The ADS block of ``cond`` (its actuator as ``.actuator``, None when the ADS is off); a
    plug-in observes the road frame of the ADS's ``reasoning`` and its target offset."""
    if not cond.ads_active:
        return NoAssist()
    actuator = build_assist(scenario)
    if actuator.paper_gain is not None:
        return PaperAssist(actuator, reasoning)
    # The assist's target is its reasoning's road-frame target (the same offset function on a
    # time-based trace; the ADS's own path's offset on a road).
    return PluginAssist(actuator, reasoning, None, path_end_s)


@dataclass(frozen=True)
class RunTiming:
    """The run's steps and times, from ``[timing]`` and ``[simulation]``."""

    #: Physics step [s] and physics steps per outer step.
    dt_s: float
    every: int
    #: Number of physics steps logged (the first at t0_s).
    n_steps: int
    #: Reference time of the first step [s] and of the run's end plus one outer step [s].
    t0_s: float
    t_end_s: float

    @property
    def dt_out_s(self) -> float:
        """The outer step [s]."""
        return self.dt_s * self.every


#: Blocks a caller may drive from outside the loop (a step-wise session) -> what it gives.
EXTERNAL_BLOCKS: dict[str, str] = {
    "vehicle": "the vehicle state each outer step; it receives the wheel angle and torques",
    "ads": "the assist's column torque each outer step, through the actuator's limit",
}


@dataclass(frozen=True)
class BuildContext:
    """What every block builder may read: the scenario (only here, never in a block), the
    condition, the driver's gains, the shared models, the run's timing and the blocks the
    caller drives (:data:`EXTERNAL_BLOCKS`)."""

    scenario: Scenario
    cond: Condition
    gains: DriverGains | None
    models: Models
    timing: RunTiming
    external: frozenset[str] = frozenset()


def build_reference(ctx: BuildContext, built: dict[str, Any]) -> RunReference:
    """The reference block: the road's when ``[road] kind`` is set, else the time trace."""
    tm = ctx.timing
    kind = "road" if ctx.scenario.road.kind else "trace"
    return REFERENCES[kind](ctx.scenario, tm.dt_out_s, tm.t_end_s)


def curvature_gain(vehicle: VehicleParams) -> Callable[[float], float]:
    """The vehicle's steady-state path curvature per steering-wheel radian [1/(m rad)] against
    speed [m/s]: r / (V delta_sw) = 1 / (i_s l (1 + A V^2)) (linear bicycle, blocks/vehicle.py)."""
    a, wb, i_s = stability_factor(vehicle), vehicle.wheelbase_m, vehicle.steering_ratio

    def gain(speed_mps: float) -> float:
        return 1.0 / (i_s * wb * (1.0 + a * speed_mps * speed_mps))

    return gain


def build_steering_law(sc: Scenario) -> tuple[Any, str]:
    """A fresh instance of the driver's steering law (``[driver] steering``, its
    ``[driver.params]``) and its label for messages."""
    d = sc.driver
    law = make_law(
        d.steering,
        d.params,
        sc.base_dir,
        paper={"steering_gain_rad_per_m": d.steering_gain_rad_per_m, "gaze_time_s": d.gaze_time_s},
    )
    return law, describe(d.steering)


def build_reasonings(ctx: BuildContext, built: dict[str, Any]) -> Reasonings:
    """The driver's task reasoning, and the ADS's own unless it would equal the driver's."""
    sc, cond, tm = ctx.scenario, ctx.cond, ctx.timing
    reference: RunReference = built["reference"]
    lat, pos, spd = reference.lateral, reference.position, reference.speed
    hw = sc.simulation.reference_derivative_half_width_s
    frozen = 0.0 if reference.driver_distracted else None
    driver_path = reference.driver_path()
    gain = curvature_gain(sc.vehicle)
    law, label = build_steering_law(sc)
    driver = TaskReasoning(
        sc.driver,
        tm.dt_out_s,
        lat,
        pos,
        spd,
        derivative_half_width_s=hw,
        path=driver_path,
        frozen_steering_rad=frozen,
        law=law,
        law_label=label,
        curvature_gain=gain,
    )
    y_lane = float(reference.schedule.lateral(tm.t0_s))
    ads_lateral: Callable[[float], float] = (lambda _t: y_lane) if cond.ads_keeps_lane else lat
    # The ADS's reasoning is always eq. 2 (the paper's ADS), with its own parameters.
    ads_params = cond.ads_reasoning(sc).reasoning_params()
    shared = (
        ads_params == sc.driver.reasoning_params()
        and sc.driver.steering == "paper"
        and not cond.ads_keeps_lane
        and frozen is None
    )
    ads = (
        driver
        if shared
        else TaskReasoning(
            ads_params,
            tm.dt_out_s,
            ads_lateral,
            pos,
            spd,
            derivative_half_width_s=hw,
            path=reference.ads_path(cond.ads_keeps_lane),
            curvature_gain=gain,
        )
    )
    return Reasonings(
        driver,
        ads,
        ads_active=cond.ads_active,
        ads_drives_pedal=not cond.driver_on_wheel,
        ads_lateral=ads_lateral,
        driver_path=driver_path,
    )


def build_loads(ctx: BuildContext, built: dict[str, Any]) -> NoLoads | GustAlongPath:
    """The loads on the car: a road's gust at the car's arc length on the driver's path."""
    gust = ctx.scenario.road.gust if ctx.scenario.road.kind else None
    if gust is None:
        return NoLoads()
    return GustAlongPath(gust)


def build_cabin(ctx: BuildContext, built: dict[str, Any]) -> NoCabin | CabinBlock:
    """The cabin block: the car's motion as inertial loads, with the loads on and the hands on
    the wheel (hands off, nothing of the car's motion reaches the arms' simulation)."""
    sc = ctx.scenario
    if not (sc.cabin.inertial_loads and ctx.cond.driver_on_wheel):
        return NoCabin()
    if "vehicle" in ctx.external:
        raise InputError(
            "cabin.inertial_loads=true needs the built-in vehicle (the cabin's motion is the "
            "bicycle model's): allowed with an external vehicle: cabin.inertial_loads=false"
        )
    return CabinBlock(sc.cabin)


def build_steering(ctx: BuildContext, built: dict[str, Any]) -> SteeringBlock:
    """The steering system's block by ``[steering] model`` (the arm's plant reads its
    parameters from it)."""
    sc = ctx.scenario
    if "vehicle" in ctx.external and sc.steering.model != "paper":
        raise InputError(
            f"steering.model={sc.steering.model!r} needs the built-in vehicle (its aligning "
            "moment is the vehicle model's front tyre force): allowed with an external vehicle: "
            "steering.model='paper'"
        )
    return STEERING_MODELS[sc.steering.model](sc.steering, sc.vehicle.steering_ratio)


def build_ads_block(ctx: BuildContext, built: dict[str, Any]) -> AdsBlock:
    """The ADS block of the condition (its actuator as ``.actuator``; None when off)."""
    reasonings: Reasonings = built["reasoning"]
    reference: RunReference = built["reference"]
    t_path = min(reference.t_end_s, ctx.timing.t_end_s + MAX_PREVIEW_S)
    if "ads" in ctx.external:
        if not ctx.cond.ads_active:
            raise InputError(
                f"condition {ctx.cond.name!r} has the ADS off: an external assist needs a "
                "condition with the ADS on (no_conflict, conflict1, conflict2, ads_only)"
            )
        held = SteeringActuator(HeldTorque(), ctx.scenario.ads.torque_limit_nm, "external")
        return PluginAssist(held, reasonings.ads, None, t_path)
    return build_ads(ctx.scenario, ctx.cond, reasonings.ads, t_path)


def build_arm(ctx: BuildContext, built: dict[str, Any]) -> ArmEngine:
    """The arm engine: ``simulation.engine`` with the hands on, HandsOffArm with them off."""
    sc, models = ctx.scenario, ctx.models
    sim = sc.simulation
    table = models.table
    plant = ArmWheelPlant(
        models.model, sc.grip, sc.column, sim.dt_s, grip_scheme=sim.grip_scheme,
        hands_on=ctx.cond.driver_on_wheel, steering=built["steering"].params,
    )  # fmt: skip
    plant.set_state(np.r_[table.q_nominal, 0.0])
    if not ctx.cond.driver_on_wheel:
        return HandsOffArm(plant, table, models.nominal_torque_nm)
    # The arm engine evaluates the cabin's loads on the arms each step at its own (q, v).
    loads = ctx.models.cabin_loads() if isinstance(built["cabin"], CabinBlock) else None
    if sc.hands.regrips:  # an engine without regrips (the MuJoCo baseline) keeps its arguments
        return ARM_ENGINES[sim.engine](plant, table, ctx.gains, loads, hands=sc.hands)
    return ARM_ENGINES[sim.engine](plant, table, ctx.gains, loads)


def build_vehicle(
    ctx: BuildContext, built: dict[str, Any]
) -> Vehicle | SingleTrackVehicle | ExternalVehicle:
    """The vehicle model of ``[vehicle] model`` (VEHICLE_MODELS) at the reference's start: its
    RK4 step compiled unless the reference engine (which runs the kernels' Python source); the
    caller's (:class:`ExternalVehicle`) when it drives the vehicle."""
    sc = ctx.scenario
    start = built["reference"].initial_state()
    if "vehicle" in ctx.external:
        return ExternalVehicle(**start)
    return make_vehicle(sc.vehicle, compiled=sc.simulation.engine != "reference", **start)


#: One builder per block of the diagram (sim/diagram.py BLOCKS), run in the diagram's order;
#: each reads the context and the blocks built before it.
BUILDERS: dict[str, Callable[[BuildContext, dict[str, Any]], Any]] = {
    "reference": build_reference,
    "reasoning": build_reasonings,
    "loads": build_loads,
    "cabin": build_cabin,
    "steering": build_steering,
    "ads": build_ads_block,
    "arm": build_arm,
    "vehicle": build_vehicle,
}


@dataclass
class Blocks:
    """Every block of one run, built (one attribute per block of the diagram), and the run's
    timing."""

    reference: RunReference
    reasoning: Reasonings
    loads: NoLoads | GustAlongPath
    cabin: NoCabin | CabinBlock
    steering: SteeringBlock
    ads: AdsBlock
    arm: ArmEngine
    vehicle: Vehicle | SingleTrackVehicle | ExternalVehicle
    timing: RunTiming
    #: Gravity torques of the nominal posture [N m] (the metrics' zero of workload).
    nominal_torque_nm: np.ndarray
    #: How the loop ran them (set by sim/loop.py ``run_blocks``, recorded in the provenance).
    loop: str = "not run"


def build(
    scenario: Scenario,
    cond: Condition,
    gains: DriverGains | None,
    models: Models,
    external: frozenset[str] = frozenset(),
) -> Blocks:
    """Every block of one run of ``scenario`` in ``cond`` with the driver's ``gains``, built in
    the diagram's order by :data:`BUILDERS`; ``external`` names the blocks a caller drives
    (keys of :data:`EXTERNAL_BLOCKS`)."""
    for name in external:
        if name not in EXTERNAL_BLOCKS:
            raise unknown_key("external", name, EXTERNAL_BLOCKS, what="external block")
    if cond.driver_on_wheel and gains is None:
        raise InputError(f"condition {cond.name!r} has the driver on the wheel: give a mode")
    sim, tim = scenario.simulation, scenario.timing
    dt, every = sim.dt_s, sim.outer_every
    timing = RunTiming(
        dt,
        every,
        round(tim.duration_s / dt) + 1,
        tim.sim_start_s,
        tim.sim_start_s + tim.duration_s + dt * every,
    )
    ctx = BuildContext(scenario, cond, gains, models, timing, frozenset(external))
    built: dict[str, Any] = {}
    for block in BLOCKS:
        built[block.name] = BUILDERS[block.name](ctx, built)
    return Blocks(**built, timing=timing, nominal_torque_nm=models.nominal_torque_nm)
