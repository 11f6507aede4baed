"""Running the overtaking study: which runs, one run with its metrics, many runs in parallel."""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

from humads_pin.analysis.metrics import compute_metrics
from humads_pin.blocks.ads.protocol import make_assist
from humads_pin.blocks.controller import DRIVER_MODES, DriverGains, driver_mode
from humads_pin.core import stop
from humads_pin.core.errors import InputError
from humads_pin.core.forked import die_with_parent, stop_signals_held
from humads_pin.scenario.conditions import CONDITIONS, plan_runs  # noqa: F401
from humads_pin.scenario.conditions import condition as lookup_condition
from humads_pin.scenario.scenario import Scenario, load_scenario
from humads_pin.sim.loop import Models, simulate
from humads_pin.sim.result import RunResult


def check_scenario(scenario: Scenario) -> None:
    """Everything about a scenario that can be checked before simulating: the reference covers
    the run, the car starts fast enough for its RK4 step, and the ADS plug-in loads and accepts
    its parameters (InputError otherwise)."""
    from humads_pin.blocks.road_reference import RoadReference
    from humads_pin.blocks.vehicle import min_speed_for_step_mps

    trace = scenario.reference_trace()
    sim = scenario.simulation
    v0 = (
        trace.initial_state()["speed_mps"]
        if isinstance(trace, RoadReference)
        else float(trace.speed(scenario.timing.sim_start_s))
    )
    v_min = min_speed_for_step_mps(scenario.vehicle, sim.dt_s * sim.outer_every)
    if v0 < v_min:
        raise InputError(
            f"{scenario.source}: the run starts at {v0:.3g} m/s ({v0 * 3.6:.3g} km/h): allowed "
            f">= {v_min:.3g} m/s ({v_min * 3.6:.3g} km/h), the slowest the vehicle's RK4 step "
            f"of simulation.dt_s x outer_every = {sim.dt_s * sim.outer_every:g} s is stable at"
        )
    if scenario.ads.controller != "paper":
        make_assist(scenario.ads.controller, scenario.ads.params, scenario.base_dir)


def resolve_modes(mode: str, scenario: Scenario) -> list[str]:
    """The modes a ``--mode`` value names: ``both`` (tense and relaxed), ``all`` (every mode of
    the scenario) or one mode of the scenario."""
    if mode == "both":
        return [m for m in DRIVER_MODES if m in scenario.modes]
    if mode == "all":
        return list(scenario.modes)
    driver_mode(mode, {**scenario.modes, "both": None, "all": None})  # type: ignore[dict-item]
    return [mode]


def gains_for(scenario: Scenario, condition_name: str, mode: str | None) -> DriverGains | None:
    """The driver's gains of ``mode`` in ``scenario``; None when the condition is hands-off."""
    if not lookup_condition(condition_name).driver_on_wheel:
        return None
    if mode is None:
        raise InputError(
            f"condition {condition_name!r} has the driver on the wheel: give a mode, one of "
            f"{', '.join(scenario.modes)}"
        )
    return driver_mode(mode, scenario.modes)


def run(
    condition: str,
    mode: str | None = None,
    scenario: Scenario | str | Path | None = None,
    *,
    models: Models | None = None,
) -> RunResult:
    """Simulate one run and compute its metrics.

    Args:
        condition: a shared-control condition, a key of ``CONDITIONS`` (``"mc"``,
            ``"no_conflict"``, ``"conflict1"``, ``"conflict2"``, ``"ads_only"``).
        mode: a driver mode of the scenario (``"tense"``, ``"relaxed"`` or one of its
            ``[modes.NAME]``); ignored for the hands-off ``"ads_only"``.
        scenario: a :class:`Scenario`, a scenario TOML path or bundled name, or None for the
            paper's overtaking scenario.
        models: prebuilt models to reuse across runs (see :class:`Models`).

    Returns:
        The run's :class:`RunResult`: signals with units, ``metrics`` (units in the keys, the
        same keys as ``overtake --json``), ``plot()``.

    Raises:
        InputError: an unknown condition or mode, a bad scenario.
        SimulationError: the run diverged or an ADS plug-in failed.
    """
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    return run_one(sc, lookup_condition(condition).name, mode, models)


_WORKER_MODELS: dict = {}


def _init_worker(scenario: Scenario, parent_pid: int | None = None) -> None:
    """Pool initializer: die with the parent; ignore Ctrl-C and SIGTERM (the parent handles
    them and saves the finished runs); build the models once, unless the process was forked
    from a parent that already had them."""
    if parent_pid is not None:
        die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if "models" not in _WORKER_MODELS:
        _WORKER_MODELS["models"] = Models(scenario)


def run_one(scenario: Scenario, c: str, m: str | None, models: Models | None = None) -> RunResult:
    """One run with its metrics; in a pool worker, with the worker's models."""
    gains = gains_for(scenario, c, m)
    models = models or _WORKER_MODELS.get("models") or Models(scenario)
    r = simulate(scenario, CONDITIONS[c], gains, models)
    r.metrics = compute_metrics(r)
    return r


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

    Independent runs go to ``workers`` processes (default: one per core for 3+ runs); each
    process builds the models once. Results are bit-identical whatever the worker count.
    Finished runs are appended to ``completed`` as they arrive, so a caller interrupted by
    Ctrl-C still holds every run that finished.
    """
    done = completed if completed is not None else []
    workers = (
        default_workers(len(pairs), scenario.simulation.engine)
        if workers is None
        else max(1, workers)
    )
    if scenario.simulation.engine == "compiled":
        from humads_pin.sim.loop import warm_up_compiled

        warm_up_compiled(verbose=progress)  # before any progress line; forked workers inherit it
    t_start = time.perf_counter()

    def report(r: RunResult) -> None:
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

    if workers == 1:
        models = models or Models(scenario)
        for c, m in pairs:
            stop.check()  # a Ctrl-C Python swallowed (io/stop.py) ends the study here
            r = run_one(scenario, c, m, models)
            done.append(r)
            report(r)
        return list(done)

    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    if ctx.get_start_method() == "fork":
        # Built once here and inherited by the forked workers.
        _WORKER_MODELS["models"] = models or Models(scenario)
    by_pair: dict[tuple[str, str], RunResult] = {}
    pool = ProcessPoolExecutor(
        max_workers=workers,
        mp_context=ctx,
        initializer=_init_worker,
        initargs=(scenario, os.getpid()),
    )
    try:
        with stop_signals_held():  # the fork-context pool forks its workers on submit
            futures = {pool.submit(run_one, scenario, c, m): (c, m) for c, m in pairs}
        for fut in as_completed(futures):
            stop.check()
            r = fut.result()
            by_pair[futures[fut]] = r
            done.append(r)
            report(r)
        pool.shutdown()
    except BaseException:
        # Interrupted (Ctrl-C, SIGTERM) or a run failed: the finished runs are in ``done``; the
        # unfinished ones are abandoned, their workers killed so none outlives the study.
        procs = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in procs:
            with contextlib.suppress(OSError, ValueError):
                proc.kill()
        _WORKER_MODELS.clear()
        raise
    _WORKER_MODELS.clear()
    return [by_pair[p] for p in pairs]


def run_summary(r: RunResult) -> dict:
    """One run as ``overtake --json`` prints it: condition, mode, metrics, timing."""
    return {
        "condition": r.condition,
        "mode": r.mode,
        **r.metrics,
        "sim_time_s": r.sim_time_s,
        "wall_time_s": r.wall_time_s,
        "real_time_factor": r.real_time_factor,
    }
