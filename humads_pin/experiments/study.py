"""The overtaking study (sections IV-V): which runs, many runs on the pool, the command's work.

One run is experiments/run.py's :func:`run_one`; the runs go through experiments/pool.py
(``map_runs``): here for a short study on the compiled engine, else a forked child per run.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from humads_pin.analysis.report import table3_spearman
from humads_pin.core.errors import InputError, SimulationError
from humads_pin.experiments.pool import Finished, map_runs
from humads_pin.experiments.run import (  # noqa: F401  (the study's names, re-exported)
    check_scenario,
    gains_for,
    models_for,
    resolve_modes,
    run,
    run_one,
    run_summary,
    runs_plugin,
)
from humads_pin.scenario.conditions import CONDITIONS, STUDY_CONDITIONS, plan_runs
from humads_pin.scenario.scenario import Scenario, load_scenario
from humads_pin.sim.loop import warm_up_compiled
from humads_pin.sim.models import Models
from humads_pin.sim.result import RunResult, check_run_memory
from humads_pin.store.outdir import output_folder
from humads_pin.store.study import STUDY_FILE, write_study

__all__ = [
    "CONDITIONS",
    "SERIAL_COMPILED_RUNS",
    "StudyOutcome",
    "default_workers",
    "overtake",
    "plan_runs",
    "run",
    "run_one",
    "run_study",
    "run_summary",
]


#: Runs below which a study with the compiled engine stays in one process: a compiled 22 s run
#: takes ~0.05 s, less than starting and feeding a process pool (measured: the 9-run study as a
#: command, 2.4-2.5 s in one process against 2.4-2.7 s on two, and steadier per-run timings).
SERIAL_COMPILED_RUNS = 16


def default_workers(n_runs: int, engine: str = "reference") -> int:
    """Processes for a study: one per core, but one for a run or two, or for a short study on
    the compiled engine (start-up dominates)."""
    if n_runs <= 2 or (engine != "reference" and n_runs <= SERIAL_COMPILED_RUNS):
        return 1
    return max(1, min(os.cpu_count() or 1, n_runs))


def run_study(
    scenario: Scenario,
    pairs: Sequence[tuple[str, str]],
    progress: bool = True,
    models: Models | None = None,
    workers: int | None = None,
    completed: list[RunResult] | None = None,
) -> list[RunResult]:
    """Run each (condition, mode) and attach metrics; results come back in ``pairs`` order.

    Independent runs go to ``workers`` forked children (default: one per core for 3+ runs,
    :func:`default_workers`), which inherit the models built here once. Results are
    bit-identical whatever the worker count. Finished runs are appended to ``completed`` as
    they arrive, so a caller interrupted by Ctrl-C still holds every run that finished. A run
    that fails raises its error here (SimulationError when its process died).
    """
    done = completed if completed is not None else []
    workers = (
        default_workers(len(pairs), scenario.simulation.engine)
        if workers is None
        else max(1, workers)
    )
    if scenario.simulation.engine == "compiled":
        warm_up_compiled(verbose=progress)  # before any progress line; forked children inherit it
    models = models or models_for(scenario)  # built here once: the children inherit them
    t_start = time.perf_counter()
    by_pair: dict[tuple[str, str], RunResult] = {}

    def finished(f: Finished[tuple[str, str]]) -> None:
        if f.exception is not None:
            raise f.exception
        if not f.ok:
            raise SimulationError(f"run {f.task[0]} {f.task[1]}: {f.error}")
        r: RunResult = f.result
        by_pair[f.task] = r
        done.append(r)
        if progress:
            i = len(done)
            el = time.perf_counter() - t_start
            eta = el / i * (len(pairs) - i)
            print(
                f"[{i}/{len(pairs)}] {r.condition:11s} {r.mode:9s} peak lateral error "
                f"{r.metrics['peak_lateral_error_m']:.3f} m, {r.wall_time_s:.2f} s wall "
                f"({r.real_time_factor:.0f}x real time), ETA {eta:.0f} s",
                file=sys.stderr,
                flush=True,
            )

    map_runs(
        list(pairs),
        lambda p: run_one(scenario, p[0], p[1], models),
        finished,
        # A plug-in runs in a child even alone: its os._exit or crash then fails its run only.
        where="here" if workers == 1 and not runs_plugin(scenario) else "forked",
        processes=workers,
    )
    return [by_pair[p] for p in pairs]


@dataclass(frozen=True)
class StudyOutcome:
    """What ``humads overtake`` did: the runs (in plan order) and the files written."""

    runs: list[RunResult]
    files: list[Path]

    def summary(self) -> dict:
        """The outcome as ``overtake --json`` prints it (Spearman's rho only with the paper's
        8 columns on the paper's scenario)."""
        out: dict = {
            "runs": [run_summary(r) for r in self.runs],
            "files": [str(p) for p in self.files],
        }
        rho = table3_spearman(self.runs)
        if rho is not None:
            out["table3_spearman_rho"] = rho
        return out


def overtake(
    condition: str = "all",
    mode: str = "both",
    *,
    scenario: Scenario | str | Path | None = None,
    reference_csv: str | Path | None = None,
    dt_s: float | None = None,
    out: str | Path | None = None,
    workers: int | None = None,
    progress: bool = True,
) -> StudyOutcome:
    """The ``humads overtake`` command's work: check everything, run the study, write
    overtake.h5, the figures and table3.md into ``out`` (when given).

    Args:
        condition: A key of ``CONDITIONS``, or ``"all"`` (the 9-run study).
        mode: A driver mode, ``"both"`` or ``"all"`` (:func:`resolve_modes`).
        scenario: A scenario, its TOML path or bundled name; None for the paper's.
        reference_csv: A recorded reference trace overriding the scenario's.
        dt_s: Physics step [s] overriding ``simulation.dt_s``.
        out: Output folder; None writes nothing.
        workers: Processes for the runs (default :func:`default_workers`).
        progress: Progress lines on stderr.

    Raises:
        InputError: bad input, before any simulation or file.
        SimulationError: a run diverged or a plug-in failed.
        KeyboardInterrupt: Ctrl-C or SIGTERM; the finished runs were saved (overtake.h5
            marked incomplete).
    """
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if reference_csv is not None:
        sc = dataclasses.replace(sc, reference_csv=str(reference_csv))
    if dt_s is not None:
        sc = dataclasses.replace(sc, simulation=dataclasses.replace(sc.simulation, dt_s=dt_s))
    conds = [*STUDY_CONDITIONS, "ads_only"] if condition == "all" else [condition]
    pairs = plan_runs(conds, resolve_modes(mode, sc), sc.modes)
    if not pairs:
        raise InputError("nothing to run")
    check_run_memory(sc, len(pairs))  # before anything large is allocated
    check_scenario(sc)  # the score, the reference and the ADS plug-in, before any work
    models = models_for(sc)  # checks dt against the model's stability bound
    if out is None:
        return StudyOutcome(run_study(sc, pairs, progress, models, workers), [])
    with output_folder(out) as folder:
        completed: list[RunResult] = []
        try:
            results = run_study(sc, pairs, progress, models, workers, completed)
        except KeyboardInterrupt:
            # Ctrl-C or SIGTERM: keep what was computed; the finished runs go to the result
            # file, marked incomplete.
            if completed:
                write_study(completed, folder, figures=False, complete=False)
                print(
                    f"interrupted: {len(completed)} of {len(pairs)} runs saved to "
                    f"{folder / STUDY_FILE}",
                    file=sys.stderr,
                    flush=True,
                )
            raise
        return StudyOutcome(results, write_study(results, folder, figures=True))
