"""``humads run``: one scenario (a bundled name or a TOML file) run and scored pass/fail."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from humads_pin.core.errors import InputError
from humads_pin.experiments.run import (
    check_scenario,
    models_for,
    resolve_modes,
    run_one,
    run_summary,
    score_of,
)
from humads_pin.scenario.conditions import CONDITION_ALIASES, CONDITIONS
from humads_pin.scenario.scenario import Scenario, load_scenario
from humads_pin.sim.result import RunResult, check_run_memory
from humads_pin.store.outdir import output_folder
from humads_pin.store.road import write_runs

#: Fastest reference speed ``--speed-kmh`` accepts [km/h].
MAX_SPEED_KMH = 250.0


@dataclass(frozen=True)
class RoadOutcome:
    """What ``humads run`` did: the scenario, its runs with their scores, the files written."""

    scenario: Scenario
    runs: tuple[RunResult, ...]
    scores: tuple[dict[str, Any], ...]
    files: tuple[Path, ...]

    def summaries(self) -> list[dict[str, Any]]:
        """One dict per run: ``overtake --json``'s fields, the assist and the score."""
        return [
            {**run_summary(r), "assist": self.scenario.ads.controller, "score": s}
            for r, s in zip(self.runs, self.scores, strict=True)
        ]

    def summary(self) -> dict[str, Any]:
        """The outcome as ``humads run --json`` prints it."""
        return {
            "scenario": self.scenario.name,
            "source": self.scenario.source,
            "runs": self.summaries(),
            "files": [str(p) for p in self.files],
        }


def road_scenario(
    scenario: Scenario | str | Path | None,
    assist: str | None = None,
    speed_kmh: float | None = None,
) -> Scenario:
    """The scenario with ``--assist`` (an [ads] controller, its parameters reset) and
    ``--speed-kmh`` (a road's reference speed [km/h]) applied."""
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if assist is not None:
        sc = dataclasses.replace(sc, ads=dataclasses.replace(sc.ads, controller=assist, params={}))
    if speed_kmh is not None:
        if not sc.road.kind:
            raise InputError(
                f"--speed-kmh={speed_kmh!r} is invalid for {sc.name!r}: allowed only for a "
                "scenario with a [road]"
            )
        if not 0.0 < speed_kmh <= MAX_SPEED_KMH:
            raise InputError(
                f"--speed-kmh={speed_kmh!r} is invalid: allowed values are in "
                f"(0, {MAX_SPEED_KMH:g}]"
            )
        sc = dataclasses.replace(sc, road=dataclasses.replace(sc.road, speed_mps=speed_kmh / 3.6))
    return sc


def run_scenario(
    scenario: Scenario | str | Path | None,
    condition: str = "manual",
    mode: str = "tense",
    *,
    assist: str | None = None,
    speed_kmh: float | None = None,
    out: str | Path | None = None,
) -> RoadOutcome:
    """Run one scenario in one condition, in one or more driver modes, and score each run.

    Args:
        scenario: A scenario, a bundled scenario's name or a TOML path.
        condition: A key of ``CONDITIONS`` or an alias (``manual``, ``assisted``, ``conflict``).
        mode: A driver mode, ``both`` or ``all``; ignored hands off.
        assist: An [ads] controller overriding the scenario's (``paper``, ``yielding``,
            ``FILE.py:Class``).
        speed_kmh: A road's reference speed [km/h].
        out: Folder for run.h5 and the figures; None writes nothing.

    Raises:
        InputError: bad input, before any simulation or file.
        SimulationError: a run diverged or a plug-in failed.
    """
    sc = road_scenario(scenario, assist, speed_kmh)
    c = CONDITION_ALIASES.get(condition, condition)
    if c not in CONDITIONS:
        raise InputError(
            f"condition {condition!r} is invalid: allowed: "
            f"{', '.join([*CONDITION_ALIASES, *CONDITIONS])}"
        )
    modes: list[str | None] = (
        [None] if not CONDITIONS[c].driver_on_wheel else list(resolve_modes(mode, sc))
    )
    check_run_memory(sc, len(modes))
    check_scenario(sc)
    models = models_for(sc)
    if out is None:
        runs = [run_one(sc, c, m, models) for m in modes]
        return RoadOutcome(sc, tuple(runs), tuple(score_of(r) for r in runs), ())
    with output_folder(out) as folder:
        runs = [run_one(sc, c, m, models) for m in modes]
        scores = [score_of(r) for r in runs]
        files = write_runs(runs, scores, folder)
    return RoadOutcome(sc, tuple(runs), tuple(scores), tuple(files))
