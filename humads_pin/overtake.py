"""``python -m humads_pin.overtake``: the overtaking study (paper sections IV-V)."""

from __future__ import annotations

import os
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import click

from humads_pin.cli_util import dump_json, run
from humads_pin.closed_loop import SIGNALS, Models, RunResult, simulate
from humads_pin.conditions import CONDITIONS, STUDY_CONDITIONS, condition
from humads_pin.controller import DRIVER_MODES, driver_mode
from humads_pin.errors import InputError
from humads_pin.metrics import compute_metrics
from humads_pin.results import Signal, prepare_output_dir, write_hdf5
from humads_pin.scenario import Scenario, load_scenario

CONDITION_CHOICES = (*CONDITIONS, "all")
MODE_CHOICES = (*DRIVER_MODES, "both")


def plan_runs(conditions: Sequence[str], modes: Sequence[str]) -> list[tuple[str, str]]:
    """(condition, mode) pairs; a hands-off condition runs once whatever the modes."""
    pairs = []
    for c in conditions:
        cond = condition(c)
        for m in modes if cond.driver_on_wheel else modes[:1]:
            driver_mode(m)
            pairs.append((c, m))
    return pairs


_WORKER_MODELS: dict = {}


def _init_worker(scenario: Scenario) -> None:
    """Pool initializer: ignore Ctrl-C (the parent handles it); build the models once, unless
    the process was forked from a parent that already had them."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if "models" not in _WORKER_MODELS:
        _WORKER_MODELS["models"] = Models(scenario)


def run_one(scenario: Scenario, c: str, m: str, models: Models | None = None) -> RunResult:
    """One run with its metrics; in a pool worker, with the worker's models."""
    models = models or _WORKER_MODELS.get("models") or Models(scenario)
    r = simulate(scenario, CONDITIONS[c], DRIVER_MODES[m], models)
    r.metrics = compute_metrics(r)
    return r


def default_workers(n_runs: int) -> int:
    """Processes for a study: one per core, but none for a run or two (start-up dominates)."""
    return 1 if n_runs <= 2 else max(1, min(os.cpu_count() or 1, n_runs))


def run_study(scenario: Scenario, pairs: Sequence[tuple[str, str]], progress: bool = True,
              models: Models | None = None, workers: int | None = None,
              completed: list[RunResult] | None = None) -> list[RunResult]:
    """Run each (condition, mode) and attach metrics; results come back in ``pairs`` order.

    Independent runs go to ``workers`` processes (default: one per core for 3+ runs); each
    process builds the models once. Results are bit-identical whatever the worker count.
    Finished runs are appended to ``completed`` as they arrive, so a caller interrupted by
    Ctrl-C still holds every run that finished.
    """
    done = completed if completed is not None else []
    workers = default_workers(len(pairs)) if workers is None else max(1, workers)
    t_start = time.perf_counter()

    def report(r: RunResult) -> None:
        if progress:
            i = len(done)
            el = time.perf_counter() - t_start
            eta = el / i * (len(pairs) - i)
            click.echo(f"[{i}/{len(pairs)}] {r.condition:11s} {r.mode:9s} peak lateral error "
                       f"{r.metrics['peak_lateral_error_m']:.3f} m, {r.wall_time_s:.2f} s wall "
                       f"({r.real_time_factor:.0f}x real time), ETA {eta:.0f} s", err=True)

    if workers == 1:
        models = models or Models(scenario)
        for c, m in pairs:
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
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker,
                               initargs=(scenario,))
    try:
        futures = {pool.submit(run_one, scenario, c, m): (c, m) for c, m in pairs}
        for fut in as_completed(futures):
            r = fut.result()
            by_pair[futures[fut]] = r
            done.append(r)
            report(r)
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        _WORKER_MODELS.clear()
        raise
    pool.shutdown()
    _WORKER_MODELS.clear()
    return [by_pair[p] for p in pairs]


def run_summary(r: RunResult) -> dict:
    return {"condition": r.condition, "mode": r.mode, **r.metrics,
            "sim_time_s": r.sim_time_s, "wall_time_s": r.wall_time_s,
            "real_time_factor": r.real_time_factor}


def write_study(results: Sequence[RunResult], out: Path, figures: bool = True,
                complete: bool = True) -> list[Path]:
    """HDF5 with every run's signals and metrics, the figures, and the tables as Markdown.

    The HDF5 file comes first, so a failure while plotting never loses the computed runs.
    ``complete=False`` marks a file written after an interruption (root attribute).
    """
    from humads_pin.report import write_report

    sc = results[0].scenario
    every = sc.simulation.log_every
    tree: dict = {"runs": {}, "complete": int(complete), "n_runs": len(results)}
    for r in results:
        sig = {k: Signal(v[::every], SIGNALS[k][0], SIGNALS[k][1]) for k, v in r.signals.items()}
        tree["runs"][f"{r.condition}__{r.mode}"] = {
            "signals": sig,
            "metrics": {k: (float(v) if not isinstance(v, bool) else int(v))
                        for k, v in r.metrics.items()},
            "condition": r.condition, "mode": r.mode, "joint_names": list(r.joint_names),
            "nominal_joint_torque_nm": [float(x) for x in r.nominal_joint_torque_nm],
            "dt_s": r.dt_s, "log_every": every, "sim_time_s": r.sim_time_s,
            "wall_time_s": r.wall_time_s,
        }
    params = {"scenario": sc, "gains": {m: g for m, g in DRIVER_MODES.items()},
              "runs": [[r.condition, r.mode] for r in results]}
    written = [write_hdf5(out / "overtake.h5", tree, params)]
    if complete:
        written += write_report(list(results), out, figures=figures)
    return written


@click.command(name="overtake")
@click.option("--condition", "cond", type=click.Choice(CONDITION_CHOICES), default="all",
              show_default=True,
              help="Shared-control condition: mc (manual), no_conflict, conflict1 (ADS keeps the "
                   "lane), conflict2 (ADS h = 1.5 rad/m, tau_sw = 0.05 s), ads_only (hands off), "
                   "or all (the 9-run study).")
@click.option("--mode", type=click.Choice(MODE_CHOICES), default="both", show_default=True,
              help="Driver mode (paper Table I gains).")
@click.option("--scenario", "scenario_path", type=click.Path(path_type=Path), default=None,
              help="Scenario TOML (default: the bundled scenarios/overtake.toml).")
@click.option("--reference-csv", type=click.Path(path_type=Path), default=None,
              help="Recorded reference trace, CSV columns time_s, speed_mps, lateral_m "
                   "(overrides the scenario's).")
@click.option("--dt", "dt_s", type=float, default=None,
              help="Physics step [s] (overrides the scenario's simulation.dt_s; default 0.005).")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None,
              help="Folder for overtake.h5, the figures (PNG) and table3.md.")
@click.option("--json", "as_json", is_flag=True,
              help="Print per-run metrics as JSON (units in key names) on stdout.")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Processes for the runs (default: one per core when there are 3+ runs).")
@click.option("--quiet", is_flag=True, help="No progress lines on stderr.")
def main(cond: str, mode: str, scenario_path: Path | None, reference_csv: Path | None,
         dt_s: float | None, out_dir: Path | None, as_json: bool, workers: int | None,
         quiet: bool) -> None:
    """Simulate driver and ADS sharing the wheel during an overtaking manoeuvre."""
    import dataclasses

    sc = load_scenario(scenario_path)
    if reference_csv is not None:
        sc = dataclasses.replace(sc, reference_csv=str(reference_csv))
    if dt_s is not None:
        sc = dataclasses.replace(sc, simulation=dataclasses.replace(sc.simulation, dt_s=dt_s))
    sc.reference_trace()  # validate the reference before any work
    models = Models(sc)  # checks dt against the model's stability bound
    out = prepare_output_dir(out_dir) if out_dir is not None else None
    conds = [*STUDY_CONDITIONS, "ads_only"] if cond == "all" else [cond]
    modes = list(DRIVER_MODES) if mode == "both" else [mode]
    pairs = plan_runs(conds, modes)
    if not pairs:
        raise InputError("nothing to run")
    completed: list[RunResult] = []
    try:
        results = run_study(sc, pairs, progress=not quiet, models=models, workers=workers,
                            completed=completed)
    except KeyboardInterrupt:
        # Keep what was computed: the finished runs go to the result file, marked incomplete.
        if out is not None and completed:
            write_study(completed, out, figures=False, complete=False)
            click.echo(f"interrupted: {len(completed)} of {len(pairs)} runs saved to "
                       f"{out / 'overtake.h5'}", err=True)
        raise
    written = write_study(results, out, figures=True) if out is not None else []
    if as_json:
        click.echo(dump_json({"runs": [run_summary(r) for r in results],
                              "files": [str(p) for p in written]}))
    else:
        from humads_pin.report import lateral_error_markdown

        click.echo(lateral_error_markdown(results))
        for p in written:
            click.echo(f"wrote {p}")
    sys.stdout.flush()


if __name__ == "__main__":
    run(main)
