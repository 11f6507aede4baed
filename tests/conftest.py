"""Shared, expensive fixtures: models and posture tables are built once per session."""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

import pytest

from humads_pin.blocks.planner import PostureTable
from humads_pin.blocks.plant import FREE_COLUMN, ArmWheelPlant, load_model
from humads_pin.experiments.pool import end_dask_threads

#: The compiled parts, in two groups of about equal compile time (cold cache: ~23 and ~30 CPU-s),
#: one process each: the vehicle models' steps and the fused arm-wheel core (then the
#: package's ``warm_up_compiled``, which by then loads them and the IK, and compiles any
#: compiled part added since); the posture
#: table's IK, then short reference-engine runs (the engine that calls the kernels from
#: Python, each compiled on its own), on the EPS column and single-track vehicle, on the
#: paper's column and linear vehicle, and with regrips (the bundled tight turn).
_WARM_UP_GROUPS = (
    """
from humads_pin.blocks.compiled import warm_up as core
from humads_pin.blocks.vehicles import warm_up as vehicles
from humads_pin.sim.loop import warm_up_compiled

vehicles()
core(verbose=False)
warm_up_compiled(verbose=False)  # the package's own list: compiles any part not named here
""",
    """
import dataclasses
from humads_pin.blocks.steering import SteeringParams
from humads_pin.blocks.vehicles import load_vehicle_params
from humads_pin.experiments.run import run_one
from humads_pin.kernels.ik import warm_up as ik
from humads_pin.scenario.scenario import load_scenario

def short_reference(sc, **changes):
    return dataclasses.replace(
        sc,
        timing=dataclasses.replace(sc.timing, settle_s=0.05, analysis_s=0.1),
        simulation=dataclasses.replace(sc.simulation, engine="reference"),
        **changes,
    )

ik()
sc = load_scenario()
eps = SteeringParams(model="eps")
track = load_vehicle_params("bmw_320i", model="single_track")
run_one(short_reference(sc, steering=eps, vehicle=track), "conflict2", "tense")
run_one(short_reference(sc), "conflict2", "tense")
run_one(short_reference(load_scenario("tight_turn")), "mc", "tense")
""",
)

#: How long the warm-up may take [s]: a bound on a wait (a cold cache on a loaded machine),
#: not on speed; past it the tests compile what they use themselves.
_WARM_UP_WAIT_S = 600.0


def _warm_up_numba() -> None:
    """Fill numba's on-disk cache (``cache=True``) with every compiled function before any test
    runs, so that the xdist workers and the commands the tests start load them instead of
    each compiling the same functions at once (~24 CPU-s per process when the cache is cold).

    The groups compile in parallel processes (2 cores), not in this one: a run without
    xdist keeps the state its tests would see alone. The processes import the same
    ``humads_pin`` as this one, so the cache entries are those the workers look up (numba
    keys them by source file and signature; the fused core also by
    ``kernels.source_digest``). A failure here is not a test failure: the tests then compile
    what they use, as before."""
    import humads_pin

    root = str(Path(humads_pin.__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([root, os.environ.get("PYTHONPATH", "")])}
    procs = [
        subprocess.Popen([sys.executable, "-c", code], cwd=root, env=env)
        for code in _WARM_UP_GROUPS
    ]
    for p in procs:
        try:
            p.wait(timeout=_WARM_UP_WAIT_S)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
        if p.returncode:
            print(f"tests/conftest.py: numba warm-up exited {p.returncode}", file=sys.stderr)


def pytest_configure(config):
    """One posture-table cache per test run (humads_pin.core.cache), made by the controller
    and inherited by the xdist workers and the commands the tests start: the user's own
    cache is never touched, and no run depends on an earlier one. With xdist, the controller
    also compiles the numba functions once, before the workers start (``_warm_up_numba``)."""
    if not hasattr(config, "workerinput"):
        config._humads_cache = tempfile.mkdtemp(prefix="humads-pin-test-cache-")
        os.environ["HUMADS_PIN_CACHE_DIR"] = config._humads_cache
        if getattr(config.option, "numprocesses", None) and not config.option.collectonly:
            _warm_up_numba()


#: A run without xdist of at least this many tests warms numba's cache up first as well (in
#: parallel processes; a few tests compile only what they use, in this process).
_WARM_UP_MIN_TESTS = 50


def pytest_collection_finish(session):
    config = session.config
    if (
        not hasattr(config, "workerinput")
        and not getattr(config.option, "numprocesses", None)
        and not config.option.collectonly
        and len(session.items) >= _WARM_UP_MIN_TESTS
    ):
        _warm_up_numba()


def pytest_unconfigure(config):
    if getattr(config, "_humads_cache", None):
        shutil.rmtree(config._humads_cache, ignore_errors=True)


#: How long a thread a test started may take to end after the test (a closed Dask client's
#: event-loop thread ends a moment after ``close`` returns): a bound on a wait, not on speed.
_THREAD_END_S = 10.0


@pytest.fixture(autouse=True)
def _no_thread_outlives_its_test():
    """Every test ends with the threads it found: none it started is left alive.

    A thread left behind would make ``core.forked.can_fork`` false in every later test of the
    same process (pytest-xdist worker), so forked code would run serially there, or on Dask,
    depending on which tests ran before. Dask's idle pool threads are ended here
    (``end_dask_threads``); any other thread left fails the test that left it, at teardown,
    naming it, instead of a later test that happens to fork."""
    before = set(threading.enumerate())
    yield
    end_dask_threads()
    left = [t for t in threading.enumerate() if t not in before]
    for t in left:
        if not isinstance(t, threading._DummyThread):  # a foreign thread cannot be joined
            t.join(_THREAD_END_S / len(left))
    left = [t for t in left if t.is_alive()]
    assert not left, f"threads this test started are still alive: {[t.name for t in left]}"


#: How long a process a test started may take to end after the test [s] (a killed command's
#: children exit a moment later): a bound on a wait, not on speed.
_PROCESS_END_S = 10.0


#: Helpers multiprocessing starts once and keeps for the life of the process (by design).
_PROCESS_SINGLETONS = ("multiprocessing.resource_tracker", "multiprocessing.forkserver")


def _live(procs):
    import psutil

    out = []
    for p in procs:
        try:
            if p.status() != psutil.STATUS_ZOMBIE and not any(
                s in " ".join(p.cmdline()) for s in _PROCESS_SINGLETONS
            ):
                out.append(p)
        except psutil.NoSuchProcess:
            pass
    return out


@pytest.fixture(autouse=True)
def _no_process_outlives_its_test():
    """Every test ends with the child processes it found: any it started (a command run as a
    program, and whatever that started) that is still running at teardown is killed and fails
    the test, naming it. Without this a test that failed (a timeout in ``communicate``) left
    its command running for ever: an orphaned sweep waiting in Dask's as_completed outlived
    its pytest run. Children alive before the test (the session's Dask cluster) are kept."""
    import psutil

    me = psutil.Process()
    before = {p.pid for p in me.children()}
    yield
    new = [p for p in me.children() if p.pid not in before]
    tree = []
    for p in new:
        with contextlib.suppress(psutil.NoSuchProcess):
            tree += [p, *p.children(recursive=True)]
    _, alive = psutil.wait_procs(_live(tree), timeout=_PROCESS_END_S)
    alive = _live(alive)
    names = []
    for p in alive:
        try:
            names.append(" ".join(p.cmdline())[:120])
            p.kill()
        except psutil.NoSuchProcess:
            pass
    assert not names, f"processes this test started are still running (killed): {names}"


@pytest.fixture(scope="session")
def driver_model():
    return load_model("driver_wheel.urdf")


@pytest.fixture(scope="session")
def validation_model():
    return load_model("arms_validation.urdf")


@pytest.fixture(scope="session")
def posture_table(driver_model):
    return PostureTable(ArmWheelPlant(driver_model))


@pytest.fixture(scope="session")
def validation_table(validation_model):
    return PostureTable(ArmWheelPlant(validation_model, column=FREE_COLUMN))


@pytest.fixture(scope="session")
def default_scenario():
    from humads_pin.scenario.scenario import load_scenario

    return load_scenario()


@pytest.fixture(scope="session")
def study(default_scenario):
    """The paper's 9-run study on the default scenario, run once per test session."""
    from humads_pin.experiments.study import plan_runs, run_study

    pairs = plan_runs(
        ["mc", "no_conflict", "conflict1", "conflict2", "ads_only"], ["tense", "relaxed"]
    )
    return {(r.condition, r.mode): r for r in run_study(default_scenario, pairs, progress=False)}


#: A local Dask cluster in a process of its own, so that no Dask thread lives in the test
#: process between tests (the forked helpers refuse to fork beside other threads).
_CLUSTER = """
import logging, signal, sys, threading
from distributed import LocalCluster
from humads_pin.core.forked import die_with_parent

die_with_parent(int(sys.argv[1]))
stop = threading.Event()
signal.signal(signal.SIGTERM, lambda *_: stop.set())
with LocalCluster(
    n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None,
    silence_logs=logging.ERROR,
) as cluster:
    print(cluster.scheduler_address, flush=True)
    while not stop.wait(0.2):
        pass
"""


@pytest.fixture(scope="session")
def scheduler():
    """A one-worker local Dask cluster shared by the in-process sweep and population tests
    (exercises --scheduler; one per pytest-xdist worker), in a child process."""
    import os
    import subprocess
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    proc = subprocess.Popen(
        [sys.executable, "-c", _CLUSTER, str(os.getpid())],
        cwd=root,
        env={**os.environ, "PYTHONPATH": str(root)},
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        address = proc.stdout.readline().strip() if proc.stdout else ""
        assert address.startswith("tcp://"), "the test Dask cluster did not start"
        yield address
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
