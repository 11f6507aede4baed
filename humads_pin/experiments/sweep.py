"""Parameter sweeps of the overtaking run on Dask (``humads sweep``).

The driver process plans the runs (humads_pin.scenario.sweep_spec), skips those with a finished part
file, runs the rest and writes each result as it arrives (humads_pin.store.sweep). By default it
runs them itself while the runs left are projected to finish sooner than a local Dask cluster
could start (``DASK_START_S``), then hands the rest to one; ``--workers`` or ``--scheduler`` send
every run to Dask. Workers build the Pinocchio model and posture table once per process and
reuse them. docs/sweeps.md describes the spec, hashing, resume and this choice.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import json
import logging
import math
import os
import re
import socket
import sys
import time
import traceback
import warnings
from collections.abc import Iterator, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

from humads_pin.analysis.score import score_metrics
from humads_pin.analysis.sensitivity import sweep_sensitivity
from humads_pin.core.config import quote
from humads_pin.core.errors import HumadsError, InputError, WriteError
from humads_pin.core.files import to_jsonable
from humads_pin.core.forked import can_fork, stop_signals_held
from humads_pin.experiments.outcome import SweepOutcome
from humads_pin.experiments.pool import Finished, end_dask_threads, map_runs, one_line
from humads_pin.experiments.run import cached_keys, models_for, run_one, score_of
from humads_pin.scenario.scenario import Scenario
from humads_pin.scenario.sweep_spec import RunSpec, base_scenario, load_sweep_spec, plan
from humads_pin.sim.loop import warm_up_compiled
from humads_pin.sim.models import Models
from humads_pin.sim.result import check_run_memory
from humads_pin.store.hdf5 import provenance
from humads_pin.store.outdir import output_folder
from humads_pin.store.sensitivity import SWEEP_SENSITIVITY_CSV, write_sensitivity_csv
from humads_pin.store.sweep import (
    PARTS_DIR,
    PLOTS_DIR,
    RunRecord,
    known_part,
    part_path,
    read_records,
    rebuild_combined,
    remember_part,
    write_csv,
    write_part,
    write_plots,
)

SCHEDULER_RE = re.compile(r"^(tcp|tls)://[^\s/:]+:\d{1,5}$")

# ----------------------------------------------------------------------------- worker side --


def run_record(
    scenario: Scenario, condition: str, mode: str, save_signals: bool = False
) -> dict[str, Any]:
    """One run (experiments/run.py ``run_one``) as a sweep records it; runs on a forked child
    or a Dask worker, with that process's cached models.

    Never raises: a failure comes back as ``status='failed'`` with a one-line ``error``.
    Signals, when asked for, are decimated by ``simulation.log_every`` like overtake.h5; road
    scenarios add their score to the metrics (``score_passed``, ``score_<criterion>``).
    """
    out: dict[str, Any] = {
        "status": "failed",
        "error": "",
        "worker": f"{socket.gethostname()}:{os.getpid()}",
    }
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            check_run_memory(scenario)
            res = run_one(scenario, condition, mode)
            metrics = {**res.metrics, **score_metrics(res, score_of(res))}
            every = scenario.simulation.log_every
            out.update(
                status="ok",
                metrics=metrics,
                wall_time_s=res.wall_time_s,
                sim_time_s=res.sim_time_s,
                dt_s=res.dt_s,
                log_every=every,
                joint_names=list(res.joint_names),
                nominal_joint_torque_nm=[float(x) for x in res.nominal_joint_torque_nm],
                blocks=dict(res.blocks),
                plugins=dict(res.plugins),
            )
            if save_signals:
                out["signals"] = {k: v[::every].copy() for k, v in res.signals.items()}
        except HumadsError as exc:
            out["error"] = one_line(exc)
        except Exception as exc:  # a bug or a library error: record it, keep the sweep going
            tb = traceback.extract_tb(exc.__traceback__)[-1]
            out["error"] = f"{one_line(exc)} (at {Path(tb.filename).name}:{tb.lineno})"
    out["warnings"] = sorted({f"{w.category.__name__}: {w.message}" for w in caught})[:5]
    out.setdefault("wall_time_s", time.perf_counter() - t0)
    return out


def run_task(run: RunSpec, save_signals: bool = False) -> dict[str, Any]:
    """:func:`run_record` of a planned run (the task the pool runs)."""
    assert run.scenario is not None  # invalid combinations never reach the pool
    # A plug-in's prints go to stderr: a Dask worker's stdout is the command's (--json).
    with contextlib.redirect_stdout(sys.stderr):
        return run_record(run.scenario, run.condition, run.mode, save_signals)


def run_batch(batch: Sequence[RunSpec], save_signals: bool = False) -> list[dict[str, Any]]:
    """:func:`run_task` of each run of ``batch`` in this process, in order (the task of a
    batched population): the runs of one body follow each other, so its models are built once
    and shared by them (experiments/run.py ``models_for``)."""
    return [run_task(r, save_signals) for r in batch]


def run_batch_writing(
    batch: Sequence[RunSpec], out: Path, save_signals: bool = False
) -> list[dict[str, Any]]:
    """:func:`run_batch` that writes each run's part file here as it finishes (the task of a
    forked child of a batched population: the parts are written on both cores, not one by
    one by the parent while both compute, and a child killed mid-batch keeps its finished
    runs). A written run comes back as its status and :func:`known_part` (``"written"``),
    for the parent to know the part without reading it; a run whose part cannot be written
    comes back whole, and the rest of the batch does not run: the parent writes it, and
    fails with the write's one line as it would have."""
    got: list[dict[str, Any]] = []
    for r in batch:
        res = run_task(r, save_signals)
        try:
            write_part(out, r, res)
        except WriteError:
            got.append(res)
            break
        got.append({"status": res["status"], "written": known_part(out, r.run_id)})
    return got


def _task_key(run: RunSpec) -> str:
    return f"humads-run-{run.run_id[:16]}"


def _batch_key(batch: Sequence[RunSpec]) -> str:
    return f"humads-batch-{batch[0].run_id[:16]}-{len(batch)}"


#: Most runs in one batch: a batch's results come back together, so a batch is the unit of
#: progress and of the work lost to a crash (then re-run one per process).
BATCH_MAX_RUNS = 32


def batches(runs: Sequence[RunSpec], workers: int) -> list[list[RunSpec]]:
    """``runs`` in batches of whole bodies: the runs that share ``Models.cache_key`` stay in
    one batch (in plan order), unless a body alone has more than :data:`BATCH_MAX_RUNS`; whole
    bodies are put together up to about four batches per worker, for balance; the last
    ``workers`` batches' worth of runs go in batches of half that size, so that the last
    round is shared by the workers instead of one finishing a whole batch alone."""
    by_body: dict[str, list[RunSpec]] = {}
    for r in runs:
        key = Models.cache_key(r.scenario) if r.scenario is not None else r.run_id
        by_body.setdefault(key, []).append(r)
    size = max(1, min(BATCH_MAX_RUNS, math.ceil(len(runs) / (4 * max(1, workers)))))
    tail = max(1, workers) * size  # the runs of the last round
    out: list[list[RunSpec]] = []
    cur: list[RunSpec] = []
    left = len(runs)
    for body in by_body.values():
        for i in range(0, len(body), BATCH_MAX_RUNS):
            part = body[i : i + BATCH_MAX_RUNS]
            limit = size if left > tail else max(1, size // 2)
            if cur and len(cur) + len(part) > limit:
                out.append(cur)
                cur = []
            cur.extend(part)
            left -= len(part)
    if cur:
        out.append(cur)
    return out


# ----------------------------------------------------------------------------- driver side --


class Progress:
    """Progress bar with ETA on stderr (one line per run when stderr is not a terminal)."""

    def __init__(self, total: int, enabled: bool = True, width: int = 30) -> None:
        self.total, self.enabled, self.width = total, enabled and total > 0, width
        self.done = self.failed = 0
        self.t0 = time.perf_counter()
        # No stderr at all (closed, a daemon): no bar.
        self.enabled = self.enabled and sys.stderr is not None
        self.tty = sys.stderr is not None and sys.stderr.isatty()

    def update(self, ok: bool, label: str = "") -> None:
        """Count one finished run and redraw the bar."""
        self.done += 1
        self.failed += not ok
        if not self.enabled:
            return
        el = time.perf_counter() - self.t0
        eta = el / self.done * (self.total - self.done)
        k = round(self.width * self.done / self.total)
        text = (
            f"sweep [{'#' * k}{'.' * (self.width - k)}] {self.done}/{self.total} runs, "
            f"{self.failed} failed, {el:.0f} s elapsed, ETA {eta:.0f} s"
        )
        if self.tty:
            print(
                f"\r{text}",
                file=sys.stderr,
                end="\n" if self.done == self.total else "",
                flush=True,
            )
        else:
            print(f"{text}  {label}".rstrip(), file=sys.stderr, flush=True)

    def note(self, text: str) -> None:
        """One line of its own between bar updates (e.g. a change of executor)."""
        if not self.enabled:
            return
        if self.tty and 0 < self.done < self.total:
            print(file=sys.stderr)
        print(f"sweep: {text}", file=sys.stderr, flush=True)

    def close(self) -> None:
        """End the bar's line on a terminal."""
        if self.enabled and self.tty and 0 < self.done < self.total:
            print(file=sys.stderr, flush=True)


@contextlib.contextmanager
def dask_client(workers: int | None, scheduler: str | None, n_tasks: int) -> Iterator[Any]:
    """A Client on ``scheduler``, or on a LocalCluster of single-threaded worker processes."""
    from distributed import Client, LocalCluster

    if scheduler:
        host, _, port = scheduler.split("://", 1)[1].rpartition(":")
        try:  # a refused or unroutable address fails here at once, not after Dask's timeout
            socket.create_connection((host, int(port)), timeout=2.0).close()
        except OSError as exc:
            raise InputError(
                f"--scheduler {scheduler!r}: cannot connect ({exc.strerror or exc}); "
                "allowed: the address of a running Dask scheduler"
            ) from None
        try:
            client = Client(scheduler, timeout="5s")
        except (OSError, TimeoutError) as exc:
            raise InputError(
                f"--scheduler {scheduler!r}: cannot connect ({one_line(exc)}); "
                "allowed: the address of a running Dask scheduler"
            ) from None
        with client:
            yield client
        return
    n = max(1, min(workers or os.cpu_count() or 1, n_tasks))
    try:
        with warnings.catch_warnings():
            # distributed warns (warnings.warn, not its logs) when its HTTP port is taken
            warnings.simplefilter("ignore")
            cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                # No dashboard: dashboard_address=None alone still binds the scheduler's HTTP
                # server to port 8787 (and warns when it is taken); port 0 is any free port,
                # and dashboard=False serves no dashboard pages on it.
                dashboard_address=None,
                scheduler_kwargs={"dashboard": False, "dashboard_address": ":0"},
                silence_logs=logging.ERROR,
            )
        with cluster, Client(cluster) as client:
            yield client
    finally:
        # The cluster's scheduler ran in this process: end distributed's idle pool threads, or
        # no later work here could fork (core/forked.py can_fork).
        end_dask_threads()


def _record(
    out: Path, bar: Progress, f: Finished[RunSpec], started: float | None = None
) -> dict[str, Any]:
    """Write a finished run's part and count it on the bar; returns what was recorded."""
    r = f.task
    res = f.result
    if res is None:  # its process died, or its Dask future failed: the time it had counts
        res = {"status": "failed", "error": f"{f.error} (run {r.condition} {r.mode})"}
        if started is not None:
            res["wall_time_s"] = time.perf_counter() - started
    write_part(out, r, res)
    bar.update(res["status"] == "ok", f"{r.condition} {r.mode} {r.run_id[:12]}")
    return res


def _execute(
    client,
    runs: Sequence[RunSpec],
    out: Path,
    save_signals: bool,
    bar: Progress,
    batch: bool = False,
) -> int:
    """Submit ``runs`` to Dask (in :func:`batches` of whole bodies when ``batch``); write each
    part as its result arrives. Returns the number failed."""
    failed = 0

    def done(f: Finished[RunSpec]) -> None:
        nonlocal failed
        if f.result is None:  # KilledWorker, cancelled, comm error: its line as the error
            f = Finished(f.task, {"status": "failed", "error": f.error})
        failed += _record(out, bar, f)["status"] != "ok"

    def done_batch(f: Finished[list[RunSpec]]) -> None:
        results = f.result if f.result is not None else [None] * len(f.task)
        for r, res in zip(f.task, results, strict=True):
            done(Finished(r, res, f.error if res is None else ""))

    if batch:
        workers = len(client.scheduler_info().get("workers", {})) or 1
        map_runs(
            batches(runs, workers),
            functools.partial(run_batch, save_signals=save_signals),
            done_batch,
            where="dask",
            client=client,
            key=_batch_key,
        )
        return failed
    map_runs(
        runs,
        functools.partial(run_task, save_signals=save_signals),
        done,
        where="dask",
        client=client,
        key=_task_key,
    )
    return failed


def _done(rec: RunRecord | None, save_signals: bool) -> bool:
    return rec is not None and rec.ok and (rec.has_signals or not save_signals)


def _file_attrs(spec, base, save_signals: bool) -> dict[str, Any]:
    vers = {}
    for lib in ("dask", "distributed"):
        try:
            vers[lib] = metadata.version(lib)
        except metadata.PackageNotFoundError:
            vers[lib] = "not installed"
    return {
        "seed": spec.sample.seed if spec.sample else -1,
        "dt_s": base.simulation.dt_s,
        "base_scenario": json.dumps(to_jsonable(base), sort_keys=True),
        "save_signals": save_signals,
        "dask_versions": json.dumps(vers),
    }


def run_sweep(
    spec_path: str | Path,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    save_signals: bool = False,
    plots: bool = True,
    max_runs: int | None = None,
    progress: bool = True,
) -> SweepOutcome:
    """Run (or resume) the sweep of ``spec_path`` into folder ``out``."""
    t0 = time.perf_counter()
    if scheduler is not None and not SCHEDULER_RE.match(scheduler):
        raise InputError(f"--scheduler {quote(scheduler)} is invalid: allowed: tcp://HOST:PORT")
    if workers is not None and scheduler is not None:
        raise InputError("--workers and --scheduler exclude each other: give one")
    spec = load_sweep_spec(spec_path)
    base = base_scenario(spec)
    runs = plan(spec, base)
    with output_folder(out, tmp_dirs=(PARTS_DIR, PLOTS_DIR)) as out_dir:
        parts = out_dir / PARTS_DIR
        if parts.exists() and not parts.is_dir():
            raise InputError(
                f"--out {quote(str(out_dir))}: {PARTS_DIR} is not a folder; allowed: an output "
                "folder whose sweep.parts is the folder of part files (or absent)"
            )
        parts.mkdir(exist_ok=True)
        res = run_planned(
            spec,
            base,
            runs,
            out_dir,
            workers,
            scheduler,
            save_signals,
            plots,
            max_runs,
            progress,
            t0,
        )
        if spec.sample is not None and (max_runs is None or res.n_not_ok == 0):
            # Global sensitivity of the sampled parameters (docs/sweeps.md).
            rows = sweep_sensitivity(spec, runs, read_records(out_dir, runs))
            path = write_sensitivity_csv(out_dir / SWEEP_SENSITIVITY_CSV, rows)
            res = dataclasses.replace(res, files=(*res.files, path))
        return res


#: Start-up of Dask on this machine class: a LocalCluster of two spawned worker processes up
#: (about 1 s), and each worker's first run, which imports Pinocchio and numba and builds the
#: models (about 3 s more); measured in docs/performance.md.
DASK_START_S = 4.0
#: Projected work (in one process) below which a sweep without --workers/--scheduler runs on
#: this machine without Dask: twice Dask's start-up, the point where two Dask workers would
#: first finish sooner than this process alone. Above it Dask's start-up is small against the
#: work, its nanny replaces a worker that dies, and the work can go to another machine.
LOCAL_WORK_S = 2.0 * DASK_START_S


def _run_here(
    runs: Sequence[RunSpec], out: Path, save_signals: bool, bar: Progress, budget_s: float
) -> tuple[int, list[RunSpec]]:
    """Run on this machine without Dask while the runs left are projected to take at most
    ``budget_s`` in one process; the rest is for Dask.

    Each run goes to a forked child of its own, one per core at a time (``experiments/pool.py
    ``map_runs``): a plug-in that crashes its process fails its own run only, with one line
    saying how the process died. The models of the first run are built here first, so the
    children inherit them with the compiled code. After each result the projection is the
    median simulation time of the runs done times the runs not started, plus that set-up
    time times the models they still need; once it exceeds ``budget_s`` no run starts here.
    Each result is written as it comes, as on the Dask path. Returns the number failed and the
    runs left for Dask (all of them when this process cannot fork).
    """
    if not runs or not can_fork():
        return 0, list(runs)
    keys = {r.run_id: Models.cache_key(r.scenario) for r in runs if r.scenario is not None}
    t0 = time.perf_counter()
    first = runs[0].scenario
    if first is not None:
        with contextlib.suppress(Exception):  # a model that cannot be built: the run says why
            models_for(first)
    setup_s = time.perf_counter() - t0
    walls: list[float] = []
    failed = 0
    n = min(os.cpu_count() or 1, len(runs))
    n_started = 0

    starts: dict[str, float] = {}

    def done(f: Finished[RunSpec]) -> None:
        nonlocal failed
        res = _record(out, bar, f, starts[f.task.run_id])
        failed += res["status"] != "ok"
        walls.append(float(res.get("wall_time_s", math.inf)))

    def more() -> bool:  # asked by the pool right before it starts the next run
        nonlocal n_started
        if walls:
            left = runs[n_started:]
            new_models = len({keys.get(r.run_id, "") for r in left} - cached_keys())
            go = sorted(walls)[len(walls) // 2] * len(left) + setup_s * new_models <= budget_s
        else:  # nothing timed yet: one run per core
            go = n_started < n
        if go:
            starts[runs[n_started].run_id] = time.perf_counter()
            n_started += 1
        return go

    rest = map_runs(
        runs,
        functools.partial(run_task, save_signals=save_signals),
        done,
        where="forked",
        processes=n,
        more=more,
    )
    return failed, rest


def _run_here_batched(
    runs: Sequence[RunSpec], out: Path, save_signals: bool, bar: Progress
) -> tuple[int, list[RunSpec]]:
    """Run every run on this machine in forked children, one :func:`batches` batch of whole
    bodies per child, one child per core at a time: a child builds each body's models once
    for all of its runs (the runs of a population's driver share them) and a child takes many
    drivers, so the fork, the models and the result's trip back are paid per batch. A batch
    whose process dies (a plug-in that crashes it) is run again one run per child, so that
    only the run that kills its process fails, with its line. Returns the number failed and
    the runs left (all of them when this process cannot fork)."""
    if not runs or not can_fork():
        return 0, list(runs)
    n = min(os.cpu_count() or 1, len(runs))
    failed = 0
    starts: dict[str, float] = {}
    retry: list[RunSpec] = []
    # Runs with a part on disk before they run (a failed run run again): a part found after
    # its batch's process died is this run's only if it was not there before.
    stale = {r.run_id for r in runs if part_path(out, r.run_id).exists()}
    # The parts' provenance (git describe, library versions: tens of ms, cached per process)
    # asked here once, so that the children inherit it instead of each asking per batch.
    provenance()

    def done_one(f: Finished[RunSpec]) -> None:
        nonlocal failed
        failed += _record(out, bar, f, starts.get(f.task.run_id))["status"] != "ok"

    def done_written(r: RunSpec, status: str, known: Any) -> None:
        nonlocal failed
        remember_part(out, r.run_id, known)
        bar.update(status == "ok", f"{r.condition} {r.mode} {r.run_id[:12]}")
        failed += status != "ok"

    def done_batch(f: Finished[list[RunSpec]]) -> None:
        nonlocal failed
        if f.result is None:  # its process died: keep the parts it wrote, the rest again
            recs = read_records(out, [r for r in f.task if r.run_id not in stale])
            for r in f.task:
                rec = recs.get(r.run_id)
                if rec is None:
                    retry.append(r)  # in a process of its own
                else:
                    bar.update(rec.ok, f"{r.condition} {r.mode} {r.run_id[:12]}")
                    failed += not rec.ok
            return
        for r, res in zip(f.task, f.result, strict=False):
            if "written" in res:
                done_written(r, res["status"], res["written"])
            else:  # not written in the child (its write failed): its one line from here
                done_one(Finished(r, res))
        retry.extend(f.task[len(f.result) :])  # not run: only after a failed write

    groups = batches(runs, n)
    n_started = 0

    def more() -> bool:  # asked right before the next batch starts: time its runs from now
        nonlocal n_started
        now = time.perf_counter()
        for r in groups[n_started]:
            starts[r.run_id] = now
        n_started += 1
        return True

    map_runs(
        groups,
        functools.partial(run_batch_writing, out=out, save_signals=save_signals),
        done_batch,
        where="forked",
        processes=n,
        more=more,
    )
    if retry:
        map_runs(
            retry,
            functools.partial(run_task, save_signals=save_signals),
            done_one,
            where="forked",
            processes=n,
        )
    return failed, []


def run_planned(
    spec,
    base,
    runs,
    out,
    workers,
    scheduler,
    save_signals,
    plots,
    max_runs,
    progress,
    t0,
    batch: bool = False,
) -> SweepOutcome:
    """Run the planned ``runs`` of ``spec`` (a sweep or a population) not yet done into the
    locked folder ``out``: here in forked children while short, then (or with ``workers`` /
    ``scheduler``) on Dask; rebuild sweep.h5 and sweep.csv whatever happens, then the plots.
    ``t0`` is the invocation's start (``time.perf_counter``, [s]). ``batch`` (a population):
    the runs go in batches of whole bodies (:func:`batches`), and without ``workers`` or
    ``scheduler`` all of them on this machine (:func:`_run_here_batched`)."""
    records = read_records(out, runs)
    skipped = sum(_done(records.get(r.run_id), save_signals) for r in runs)
    todo = [r for r in runs if not _done(records.get(r.run_id), save_signals)]
    if max_runs is not None:
        todo = todo[:max_runs]
    sims = [r for r in todo if r.scenario is not None]
    # Without --workers or --scheduler a sweep starts here and hands the runs left to a local
    # Dask cluster once they are projected to outlast its start-up (a 20-run sweep of 0.05 s
    # runs never starts one); with either option every run goes to Dask.
    here = workers is None and scheduler is None
    failed = 0
    finished = False
    with contextlib.ExitStack() as cluster:
        # Connect first: a bad --scheduler fails before anything is written.
        client = (
            cluster.enter_context(dask_client(workers, scheduler, len(sims)))
            if (sims and not here)
            else None
        )
        if any(r.scenario.simulation.engine == "compiled" for r in sims):
            # Compile (or load numba's on-disk cache) here, before the progress bar and the
            # first task: the workers then load the cached code instead of each compiling it.
            warm_up_compiled(verbose=progress)
        bar = Progress(len(todo), progress)
        try:
            for r in (r for r in todo if r.scenario is None):  # invalid combination: no simulation
                write_part(out, r, {"status": "failed", "error": r.error})
                failed += 1
                bar.update(False, f"{r.condition} {r.mode} {r.run_id[:12]}")
            rest = sims
            if here and rest:
                run_here = (
                    _run_here_batched(rest, out, save_signals, bar)
                    if batch
                    else _run_here(rest, out, save_signals, bar, LOCAL_WORK_S)
                )
                n_failed, rest = run_here
                failed += n_failed
                if rest:
                    bar.note(f"starting Dask for the {len(rest)} runs left")
                    client = cluster.enter_context(dask_client(None, None, len(rest)))
            if rest:
                failed += _execute(client, rest, out, save_signals, bar, batch)
            finished = True
        finally:
            bar.close()
            # A second Ctrl-C waits until the combined files stand (then stops the command).
            with stop_signals_held():
                records = read_records(out, runs)
                files = [
                    rebuild_combined(
                        out, spec, runs, _file_attrs(spec, base, save_signals), records
                    ),
                    write_csv(out, spec, runs, records),
                ]
    # The cluster is down before the plots: they need none of it.
    if finished and plots:
        # Nothing new since the last call (a resume that ran nothing): the plots on disk
        # already show these records, and only those missing (an interrupted drawing) are
        # drawn; redrawing dozens of figures is most of the time.
        files += write_plots(out, spec, runs, records, missing_only=bar.done == 0)
    not_ok = sum(not (records.get(r.run_id) and records[r.run_id].ok) for r in runs)
    return SweepOutcome(
        out, len(runs), skipped, bar.done, failed, not_ok, time.perf_counter() - t0, tuple(files)
    )


def dry_run(spec_path: Path, out: Path, save_signals: bool) -> list[dict[str, Any]]:
    """The planned runs and their state (done, pending, failed), without running any."""
    spec = load_sweep_spec(spec_path)
    runs = plan(spec, base_scenario(spec))
    records = read_records(out, runs) if out.is_dir() else {}
    rows = []
    for r in runs:
        rec = records.get(r.run_id)
        state = (
            "done"
            if _done(rec, save_signals)
            else ("nosignal" if rec and rec.ok else (rec.status if rec else "pending"))
        )
        rows.append(
            {
                "run_id": r.run_id,
                "state": state,
                "condition": r.condition,
                "mode": r.mode,
                **r.value_dict,
            }
        )
    return rows
