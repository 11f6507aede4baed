"""Overtaking scenario: every parameter of a run, read from TOML and checked at the boundary.

A scenario file has one table per parameter set (``[timing]``, ``[reference]``, ``[driver]``,
``[ads]``, ``[ads.conflict2_reasoning]``, ``[vehicle]``, ``[column]``, ``[grip]``,
``[simulation]``; beyond the paper ``[body]``, ``[cabin]``, ``[steering]`` and ``[hands]``);
missing keys take the dataclass defaults, whose sources are in their docstrings. Unknown
keys, wrong types and non-finite numbers are rejected with one line naming the file, the
key and what is allowed.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any, ClassVar

from humads_pin.blocks.ads.paper import AdsParams
from humads_pin.blocks.arm import ARM_ENGINES
from humads_pin.blocks.body import BodyParams
from humads_pin.blocks.cabin import CabinParams
from humads_pin.blocks.controller import DRIVER_MODES, DriverGains
from humads_pin.blocks.planner import HandsParams
from humads_pin.blocks.plant import (
    GRIP_SCHEMES,
    ColumnParams,
    GripParams,
    check_dt,
)
from humads_pin.blocks.reasoning import DriverParams
from humads_pin.blocks.reference import (
    ANALYSIS_END_S,
    ANALYSIS_START_S,
    SIM_START_S,
    ReferenceTrace,
    SyntheticOvertakeParams,
    load_reference_csv,
    synthetic_overtake,
)
from humads_pin.blocks.road_reference import RoadParams, RoadReference
from humads_pin.blocks.steering import SteeringParams
from humads_pin.blocks.vehicle import VehicleParams
from humads_pin.blocks.vehicles import read_vehicle
from humads_pin.core.config import from_mapping, quote, read_toml, unknown_key
from humads_pin.core.errors import InputError, check_positive
from humads_pin.core.plugins import absolute_spec
from humads_pin.core.resources import data_dir


@dataclass(frozen=True)
class TimingParams:
    """Run timing in reference-data time (PAPER section IV.B)."""

    #: The run starts at this time of the reference data [s].
    sim_start_s: float = SIM_START_S
    #: Settling time excluded from the metrics [s].
    settle_s: float = ANALYSIS_START_S - SIM_START_S
    #: Analysed duration after settling [s].
    analysis_s: float = ANALYSIS_END_S - ANALYSIS_START_S

    def __post_init__(self) -> None:
        check_positive("timing.sim_start_s", self.sim_start_s, allow_zero=True)
        check_positive("timing.settle_s", self.settle_s, allow_zero=True)
        check_positive("timing.analysis_s", self.analysis_s)

    @property
    def duration_s(self) -> float:
        """Simulated duration: settling plus analysis [s]."""
        return self.settle_s + self.analysis_s


#: Default physics step of the overtaking study [s].
OVERTAKE_DT_S = 5.0e-3

#: Longest outer-loop step [s]: 0.4 of the shortest reasoning delay we ship (tau_sw 0.05 s of
#: Conflict-II) and equal to the reference-derivative half width, so the delays and the
#: reference derivatives stay resolved (convergence: docs/performance.md).
MAX_OUTER_DT_S = 0.02


@dataclass(frozen=True)
class SimulationParams:
    """Steps, rates, integration scheme and engine of a run ([simulation])."""

    #: Physics step [s] of the arm-wheel core (and of the ADS actuator and planner). 5 ms keeps
    #: every study metric within 0.72 % of a run at a tenth of both steps (docs/performance.md)
    #: and the stiffest grip mode (20 Hz) at omega dt = 0.6.
    dt_s: float = OVERTAKE_DT_S
    #: Half width of the central differences giving the steering reference's rate and
    #: acceleration for the planner [s]. ESTIMATE: 20 ms, one outer step, adds no lag (the
    #: reference is already delayed by tau_sw >= 20 ms, checked at load).
    reference_derivative_half_width_s: float = 0.02
    #: Integration of the grip spring-dampers, a key of dynamics.GRIP_SCHEMES.
    grip_scheme: str = "imex"
    #: Physics steps per outer-loop step: the driver and ADS reasoning and the vehicle run at
    #: dt_s * outer_every (docs/performance.md justifies the rates).
    outer_every: int = 4
    #: Store every n-th physics step in the result file (metrics use every step).
    log_every: int = 1
    #: Arm-wheel engine with the hands on the wheel, a key of blocks/arm.py ARM_ENGINES:
    #: "compiled" (numba, the default) or "reference" (the blocks one call each, on the same
    #: kernels; equal to 1e-9, tested).
    engine: str = "compiled"

    def __post_init__(self) -> None:
        check_dt(self.dt_s)
        check_positive(
            "simulation.reference_derivative_half_width_s", self.reference_derivative_half_width_s
        )
        if self.grip_scheme not in GRIP_SCHEMES:
            raise InputError(
                f"simulation.grip_scheme={self.grip_scheme!r} is invalid: allowed "
                f"values are {', '.join(GRIP_SCHEMES)}"
            )
        if self.engine not in ARM_ENGINES:
            raise InputError(
                f"simulation.engine={quote(self.engine)} is invalid: allowed values are "
                f"{', '.join(ARM_ENGINES)}"
            )
        for name in ("log_every", "outer_every"):
            val = getattr(self, name)
            if not (isinstance(val, int) and val >= 1):
                raise InputError(
                    f"simulation.{name}={val!r} is invalid: allowed values are integers >= 1"
                )
        if not self.dt_s * self.outer_every <= MAX_OUTER_DT_S + 1e-12:
            raise InputError(
                f"simulation.dt_s * outer_every = {self.dt_s * self.outer_every:g} s "
                f"is invalid: allowed range is <= {MAX_OUTER_DT_S:g} s"
            )


def read_modes(value: Any, where: str) -> dict[str, DriverGains]:
    """``[modes.NAME]`` tables: the paper's tense and relaxed (Table I) unless overridden key by
    key, plus any new mode (K_P and K_D required; K_F and K_GS default to 0: no force loop)."""
    if not isinstance(value, dict):
        raise InputError(f"{where}={quote(value)} is invalid: allowed: tables [modes.NAME]")
    modes = dict(DRIVER_MODES)
    for name, table in value.items():
        w = f"{where}.{name}"
        if not isinstance(table, dict):
            raise InputError(
                f"{w}={quote(table)} is invalid: allowed: a table of "
                "kp_per_s2, kd_per_s, kf, kgs_n_per_rad"
            )
        table = dict(table)
        if table.pop("name", name) != name:
            raise InputError(f"{w}.name is invalid: a mode's name is its table key, {name!r}")
        fields_ = [f.name for f in dataclasses.fields(DriverGains) if f.name != "name"]
        for key in table:
            if key not in fields_:
                raise unknown_key(w, key, fields_)
        base = DRIVER_MODES.get(name)
        merged = dict(table)
        if base is not None:
            merged = {**{k: v for k, v in dataclasses.asdict(base).items() if k != "name"}, **table}
        else:
            for key in ("kp_per_s2", "kd_per_s"):
                if key not in table:
                    raise InputError(f"{w}: missing {key} (a new mode needs K_P and K_D)")
        modes[name] = from_mapping(DriverGains, {"name": name, **merged}, w)
    return modes


#: The score kinds a scenario may name (``score``), each scored by its function in
#: analysis/score.py ``SCORES`` (a test checks both list the same kinds), with the ``[road]``
#: kinds it can score (None: any, the time-based reference too).
SCORE_KINDS: dict[str, tuple[str, ...] | None] = {
    "overtake": None,
    "iso3888": ("iso3888",),
    "curve_gust": ("segments", "csv", "iso3888", "opendrive"),
    "lane_departure": ("segments", "csv", "iso3888", "opendrive"),
    "weave": None,
}


@dataclass(frozen=True)
class Scenario:
    """Every parameter of a run; each table of the scenario TOML is one field."""

    #: Field readers of core.config.from_mapping (tables with user-chosen keys).
    FIELD_READERS: ClassVar[dict[str, Any]] = {"modes": read_modes, "vehicle": read_vehicle}

    name: str = "overtake"
    timing: TimingParams = field(default_factory=TimingParams)
    simulation: SimulationParams = field(default_factory=SimulationParams)
    #: Synthetic reference (ESTIMATE); ignored when ``reference_csv`` is set.
    reference: SyntheticOvertakeParams = field(default_factory=SyntheticOvertakeParams)
    #: A recorded trace (time_s, speed_mps, lateral_m) to use instead of the synthetic one.
    reference_csv: str = ""
    #: A road (path-based reference, blocks/road_reference.py); ``kind = ""`` (the default)
    #: keeps the time-based overtaking reference above.
    road: RoadParams = field(default_factory=RoadParams)
    #: The driver's task reasoning (PAPER Table II) and steering law (``steering``,
    #: ``[driver.params]``; blocks/driver/).
    driver: DriverParams = field(default_factory=DriverParams)
    ads: AdsParams = field(default_factory=AdsParams)
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    column: ColumnParams = field(default_factory=ColumnParams)
    grip: GripParams = field(default_factory=GripParams)
    #: Driver modes by name (``[modes.NAME]``): the paper's tense and relaxed (PAPER Table I) and
    #: any a user adds.
    modes: dict[str, DriverGains] = field(default_factory=lambda: dict(DRIVER_MODES))
    #: One line saying what the scenario is (``humads scenarios`` lists it).
    description: str = field(default="", compare=False)
    #: How a run is scored pass/fail, a key of :data:`SCORE_KINDS` (analysis/score.py SCORES
    #: has its function).
    score: str = "overtake"
    #: Where the file came from (not a parameter).
    source: str = field(default="<defaults>", compare=False)
    # --- beyond the paper (issue 12); new tables go at the end --------------------------------
    #: The driver's body (``[body]``): stature, mass, sex; default the bundled 1.80 m male.
    body: BodyParams = field(default_factory=BodyParams)
    #: The car's motion as inertial loads on the arms and wheel (``[cabin]``); off by default,
    #: as in the paper (blocks/cabin.py).
    cabin: CabinParams = field(default_factory=CabinParams)
    #: The steering system between hand wheel and tyres (``[steering]``): the paper's column
    #: (default, ``[column]``) or the EPS (blocks/steering.py).
    steering: SteeringParams = field(default_factory=SteeringParams)
    #: How the hands hold the rim (``[hands]``): the paper's fixed grips, or hand-over-hand or
    #: push-pull regrips (blocks/planner.py HandsParams).
    hands: HandsParams = field(default_factory=HandsParams)

    def __post_init__(self) -> None:
        if not isinstance(self.score, str):
            raise InputError(
                f"score={quote(self.score)} is invalid: allowed: one of {', '.join(SCORE_KINDS)}"
            )
        if self.score not in SCORE_KINDS:
            raise unknown_key("score", self.score, SCORE_KINDS, what="score kind")
        roads = SCORE_KINDS[self.score]
        if roads is not None and self.road.kind not in roads:
            raise InputError(
                f"score={self.score!r} is invalid for road.kind={self.road.kind!r}: allowed: "
                f"a [road] of kind {' or '.join(repr(k) for k in roads)}"
            )
        # The planner and the ADS actuator differentiate the delayed steering references over
        # +/- half width; those samples exist only if the delay is at least that long.
        hw = self.simulation.reference_derivative_half_width_s
        for where, r in (
            ("driver", self.driver),
            ("ads.conflict2_reasoning", self.ads.conflict2_reasoning),
        ):
            if r.steering_delay_s < hw:
                raise InputError(
                    f"{where}.steering_delay_s={r.steering_delay_s!r} is invalid: "
                    f"allowed values are >= simulation."
                    f"reference_derivative_half_width_s = {hw:g} s"
                )

    @property
    def base_dir(self) -> Path:
        """Folder of the scenario file (relative paths in it start here), or the current one."""
        return Path(self.source).parent if self.source != "<defaults>" else Path.cwd()

    def road_reference(self) -> RoadReference | None:
        """The road of a path-based scenario (``[road] kind`` set), else None."""
        if not self.road.kind:
            return None
        return RoadReference(self.road, self.vehicle, self.timing.sim_start_s, self.base_dir)

    def reference_trace(self) -> ReferenceTrace | RoadReference:
        """The reference, long enough for the run plus the driver's gaze time."""
        need = self.timing.duration_s + max(
            self.driver.gaze_time_s, self.ads.conflict2_reasoning.gaze_time_s
        )
        road = self.road_reference()
        if road is not None:
            return road
        if self.reference_csv:
            trace = load_reference_csv(self.reference_csv, min_span_s=need)
        else:
            trace = synthetic_overtake(self.reference)
        end = self.timing.sim_start_s + need
        if trace.t_start_s > self.timing.sim_start_s or trace.t_end_s < end:
            raise InputError(
                f"reference covers [{trace.t_start_s:g}, {trace.t_end_s:g}] s but the "
                f"run needs [{self.timing.sim_start_s:g}, {end:g}] s"
            )
        return trace


def default_scenario_path() -> Path:
    """The paper's overtaking scenario, ``scenarios/overtake.toml``."""
    return data_dir("scenarios") / "overtake.toml"


def _scenario_path(path_or_name: str | Path | None) -> Path:
    if path_or_name is None:
        return default_scenario_path()
    p = Path(path_or_name)
    if not isinstance(path_or_name, (str, PathLike)):
        raise InputError(
            f"scenario {quote(path_or_name)} is invalid: allowed: a TOML file path or a "
            "bundled scenario's name"
        )
    looks_like_name = isinstance(path_or_name, str) and p.suffix == "" and len(p.parts) == 1
    try:
        exists = p.exists()
    except (OSError, ValueError) as exc:  # a name too long, a NUL byte
        raise InputError(f"scenario file {quote(str(p))} cannot be read: {exc}") from None
    if looks_like_name and not exists:
        bundled = bundled_scenarios()
        if path_or_name in bundled:
            return bundled[path_or_name]
        raise InputError(
            f"scenario {path_or_name!r} is unknown: allowed: a TOML file or a bundled name, "
            f"{', '.join(bundled)}"
        )
    return p


def bundled_scenarios() -> dict[str, Path]:
    """Names of the bundled scenario files (``scenarios/NAME.toml``) -> their paths."""
    folder = data_dir("scenarios")
    return {p.stem: p for p in sorted(folder.glob("*.toml")) if _is_scenario_file(p)}


def _is_scenario_file(p: Path) -> bool:
    # Sweep and population specs and the impedance validation spec live beside the scenarios.
    return not (p.stem.startswith(("sweep_", "population_")) or p.stem == "impedance_validation")


def load_scenario(path_or_name: str | Path | None = None) -> Scenario:
    """Read a scenario TOML and check every value.

    Args:
        path_or_name: a TOML file, the name of a bundled scenario (``"overtake"``), or None for
            the paper's overtaking scenario (``scenarios/overtake.toml``).

    Raises:
        InputError: a missing or invalid file, one line naming the key and what is allowed.
    """
    p = _scenario_path(path_or_name)
    raw, _ = read_toml(p, "scenario file")
    sc = from_mapping(Scenario, raw, str(p))
    if sc.reference_csv and not Path(sc.reference_csv).is_absolute():
        sc = dataclasses.replace(sc, reference_csv=str(p.parent / sc.reference_csv))
    # A plug-in file in a TOML is relative to the TOML's folder; absolute from here on (so a
    # command-line override, relative to the current folder, never mixes with it).
    sc = dataclasses.replace(
        sc,
        ads=dataclasses.replace(sc.ads, controller=absolute_spec(sc.ads.controller, p.parent)),
        driver=dataclasses.replace(sc.driver, steering=absolute_spec(sc.driver.steering, p.parent)),
    )
    # The cabin's motion is the bicycle model's (blocks/cabin.py motion_from_vehicle reads its
    # rates): refused here, before any run (the builder's block refuses it too, at its first
    # outer step, for a scenario made in Python).
    if sc.cabin.inertial_loads and sc.vehicle.model != "linear":
        raise InputError(
            f"{p}: cabin.inertial_loads=true is invalid with vehicle.model="
            f"{quote(sc.vehicle.model)}: allowed: vehicle.model='linear' or "
            "cabin.inertial_loads=false"
        )
    return dataclasses.replace(sc, source=str(p))
