"""Forked helpers (humads_pin.core.forked): work split over children, redone when a child
fails, serial beside other threads, and no child outliving an interrupted call."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from humads_pin.core import forked

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="forks on Linux")


@pytest.fixture(autouse=True)
def _single_threaded():
    """Every test here starts, and ends, where forking is allowed: a thread left by another
    test (Dask's, say; conftest's ``_no_thread_outlives_its_test`` ends those and fails a test
    that leaves any other) would make the helpers run serially, and these tests meaningless."""
    assert forked.can_fork(), f"threads alive: {[t.name for t in threading.enumerate()]}"
    yield
    assert forked.can_fork(), f"threads alive: {[t.name for t in threading.enumerate()]}"


def _writer(folder: Path, cost_s: float = 0.02):
    def work(chunk):
        for item in chunk:
            time.sleep(cost_s)  # long enough for every process to take a share
            (folder / f"{item}.{os.getpid()}").write_text(str(item))

    return work


def _done(folder: Path) -> dict[int, set[int]]:
    """item -> pids that wrote it."""
    out: dict[int, set[int]] = {}
    for p in folder.iterdir():
        item, pid = p.name.split(".")
        out.setdefault(int(item), set()).add(int(pid))
    return out


def test_every_item_once_over_two_processes(tmp_path):
    forked.run_split(list(range(10)), _writer(tmp_path), processes=2)
    done = _done(tmp_path)
    assert sorted(done) == list(range(10))
    assert all(len(pids) == 1 for pids in done.values())
    pids = set().union(*done.values())
    assert len(pids) == 2 and os.getpid() in pids


def test_items_of_uneven_cost_even_out(tmp_path):
    """Each process takes the next item when it is free: one slow item does not hold up
    the others queued behind it in the same process."""
    cost = {0: 0.6}  # item 0 is as slow as the other eleven together

    def work(chunk):
        for item in chunk:
            time.sleep(cost.get(item, 0.05))
            (tmp_path / f"{item}.{os.getpid()}").write_text("")

    forked.run_split(list(range(12)), work, processes=2)
    done = _done(tmp_path)
    assert sorted(done) == list(range(12))
    assert all(len(pids) == 1 for pids in done.values())
    (slow_pid,) = done[0]
    # Whoever took the slow item did few others (fixed halves would give it six), and the
    # other process did the rest.
    assert sum(slow_pid in p for p in done.values()) <= 3
    assert len(set().union(*done.values())) == 2


def test_a_failed_child_chunk_is_redone_here(tmp_path):
    parent = os.getpid()
    cleaned = []

    def work(chunk):
        if os.getpid() != parent:
            for _ in chunk:  # takes one item, then dies in the middle of it
                (tmp_path / f".half.tmp-{os.getpid()}").write_text("")  # what a crash leaves
                raise RuntimeError("child fails")
        _writer(tmp_path)(chunk)

    def cleanup(pid):
        cleaned.append(pid)
        (tmp_path / f".half.tmp-{pid}").unlink()

    forked.run_split(list(range(6)), work, processes=2, cleanup=cleanup)
    done = _done(tmp_path)
    assert sorted(done) == list(range(6))
    assert all(pids == {parent} for pids in done.values())
    assert len(cleaned) == 1 and cleaned[0] != parent


def test_serial_while_another_thread_lives(tmp_path):
    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()
    try:
        assert not forked.can_fork()
        forked.run_split(list(range(8)), _writer(tmp_path), processes=2)
    finally:
        stop.set()
        t.join()
    assert set().union(*_done(tmp_path).values()) == {os.getpid()}


def test_an_error_here_ends_the_children_at_once(tmp_path):
    parent = os.getpid()
    cleaned = []

    def work(chunk):
        if os.getpid() != parent:
            (tmp_path / f"child.{os.getpid()}").write_text("")
            time.sleep(60)
            (tmp_path / "finished").write_text("")  # only if it was left to run out
            return
        deadline = time.monotonic() + 10
        while not list(tmp_path.glob("child.*")):  # the child is running
            assert time.monotonic() < deadline
            time.sleep(0.01)
        raise KeyboardInterrupt  # Ctrl-C while the parent draws its own chunk

    with pytest.raises(KeyboardInterrupt):
        forked.run_split([1, 2], work, processes=2, cleanup=cleaned.append)
    (child,) = (int(p.name.split(".")[1]) for p in tmp_path.glob("child.*"))
    assert cleaned == [child]
    assert not (tmp_path / "finished").exists()  # killed, not waited for
    with pytest.raises(ProcessLookupError):  # killed and reaped
        os.kill(child, 0)


def _task(x):
    if x == "crash":
        os._exit(7)
    if x == "segfault":
        import ctypes

        ctypes.string_at(0)
    if x == "raise":
        raise ValueError("bad\n  value")
    if x == "slow":
        time.sleep(60)
    return x * 2, os.getpid()


def test_fork_each_isolates_every_task():
    """A task whose process dies costs no other task, and says how it died."""
    got = {}
    left = forked.fork_each(
        [1, "crash", 2, "segfault", 3, "raise"],
        _task,
        2,
        lambda t, r, e: got.__setitem__(t, (r, e)),
    )
    assert left == []
    assert {t: r[0] for t, (r, e) in got.items() if r} == {1: 2, 2: 4, 3: 6}
    pids = {r[1] for r, _ in got.values() if r}
    assert len(pids) == 3 and os.getpid() not in pids  # a process per task
    assert got["crash"] == (None, "its process exited with code 7 before returning a result")
    assert got["segfault"] == (None, "its process died of SIGSEGV")
    assert got["raise"] == (None, "ValueError: bad value")


def test_fork_each_stops_starting_when_told_and_returns_the_rest():
    started = []

    def more():
        started.append(1)
        return len(started) <= 2

    got = []
    left = forked.fork_each([1, 2, 3, 4], _task, 1, lambda t, r, e: got.append(t), more)
    assert got == [1, 2] and left == [3, 4]


def test_fork_each_interrupted_ends_its_children(tmp_path):
    mark = tmp_path / "slow.pid"

    def fn(x):
        if x == "slow":
            tmp = tmp_path / "slow.pid.tmp"
            tmp.write_text(str(os.getpid()))
            tmp.replace(mark)  # whole, or not there: the parent reads it as soon as it exists
            time.sleep(60)
            (tmp_path / "finished").write_text("")  # only if it was left to run out
        return x

    def done(t, r, e):
        deadline = time.monotonic() + 10
        while not mark.exists():  # the slow one is running
            assert time.monotonic() < deadline
            time.sleep(0.01)
        raise KeyboardInterrupt  # Ctrl-C while it still runs

    with pytest.raises(KeyboardInterrupt):
        forked.fork_each([1, "slow"], fn, 2, done)
    with pytest.raises(ProcessLookupError):  # killed and reaped
        os.kill(int(mark.read_text()), 0)
    assert not (tmp_path / "finished").exists()  # killed, not waited for


def test_default_processes():
    cores = os.cpu_count() or 1
    assert forked.default_processes(0) == 1
    assert forked.default_processes(3) == 1  # under 4 items per process: one
    assert forked.default_processes(1000) == cores


def test_an_interrupt_at_any_moment_leaves_no_child():
    """Ctrl-C landing anywhere in the fork loop (before, during or right after a fork, or
    while reaping) leaves no child behind: the parent records each child with the stop
    signals held."""
    import random
    import signal

    import psutil

    from humads_pin.core import stop

    armed = [False]

    def alarm(signum, frame):  # a Ctrl-C at a random moment of the loop
        if armed[0]:
            os.kill(os.getpid(), signal.SIGINT)

    rng = random.Random(7)
    others = {c.pid for c in psutil.Process().children()}  # e.g. a test Dask cluster
    old_int = signal.signal(signal.SIGINT, stop.handler)  # as the commands install it
    old_alrm = signal.signal(signal.SIGALRM, alarm)
    try:
        for _ in range(15):
            with contextlib.suppress(KeyboardInterrupt):
                armed[0] = True
                signal.setitimer(signal.ITIMER_REAL, rng.uniform(0.001, 0.08))
                forked.fork_each(
                    list(range(200)), lambda t: time.sleep(0.002) or t, 2, lambda *a: None
                )
            armed[0] = False
            signal.setitimer(signal.ITIMER_REAL, 0)
            stop.REQUESTED.clear()  # as a command does when its block ends
            left = [c for c in psutil.Process().children() if c.pid not in others]
            assert left == [], [(c.pid, c.status()) for c in left]
    finally:
        armed[0] = False
        signal.setitimer(signal.ITIMER_REAL, 0)
        stop.REQUESTED.clear()
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGALRM, old_alrm)


def test_dask_pool_threads_are_ended_after_a_test():
    """The thread an in-process Dask scheduler leaves (distributed's "Dask-Offload" pool,
    started by ``Scheduler.update_graph`` and never ended by closing the cluster) stops
    forking here until conftest's ``end_dask_threads`` ends it; Dask still works after."""
    import asyncio

    from humads_pin.experiments.pool import end_dask_threads

    utils = pytest.importorskip("distributed.utils")

    def offloaded():
        return threading.current_thread().name

    assert asyncio.run(utils.offload(offloaded)).startswith("Dask-Offload")
    assert not forked.can_fork()
    end_dask_threads()
    assert forked.can_fork(), f"threads alive: {[t.name for t in threading.enumerate()]}"
    assert asyncio.run(utils.offload(offloaded)).startswith("Dask-Offload")  # a fresh pool
    end_dask_threads()


def test_a_local_dask_cluster_leaves_this_process_able_to_fork():
    """The sweep's own local cluster runs its scheduler here; once it is closed, distributed's
    idle pool threads are ended, so a later sweep in the same process (a notebook) still runs
    its short work in forked children instead of being sent to Dask."""
    from humads_pin.experiments.sweep import dask_client

    with dask_client(1, None, 1) as client:
        assert client.submit(sum, [1, 2]).result() == 3
    assert forked.can_fork(), [t.name for t in threading.enumerate()]


def test_a_swallowed_stop_ends_a_wait_on_dask_futures(tmp_path, scheduler):
    """A Ctrl-C Python swallowed (core/stop.py: only REQUESTED is left) while no Dask future
    finishes (the workers died with the terminal's process group): the wait must still end on
    the stop, with the futures cancelled. It waited for ever in distributed's as_completed (an
    orphaned sweep of test_ctrl_c_keeps_completed_runs); here a timer releases the task after
    20 s, so before the fix the stop came only after the timer."""
    from humads_pin.core import stop
    from humads_pin.experiments.pool import map_runs
    from humads_pin.experiments.sweep import dask_client

    flag = tmp_path / "release"
    released_by_timer = threading.Event()

    def release() -> None:
        if not flag.exists():
            released_by_timer.set()
            flag.touch()

    timer = threading.Timer(20.0, release)
    timer.start()
    try:
        with dask_client(None, scheduler, 1) as client:
            stop.REQUESTED.set()
            with pytest.raises(KeyboardInterrupt):
                # A task the worker can unpickle by reference: a shell waiting for the flag.
                wait = ["sh", "-c", f"while [ ! -e '{flag}' ]; do sleep 0.02; done"]
                map_runs([wait], subprocess.run, lambda f: None, where="dask", client=client)
    finally:
        stop.REQUESTED.clear()
        flag.touch()  # the worker's task ends too
        timer.cancel()
        timer.join()
    assert not released_by_timer.is_set()


def test_children_inherit_the_heap_frozen_and_the_parent_gets_it_back():
    """A forked child's collector leaves the inherited objects alone (gc.freeze: no walk of
    the whole heap, no copy-on-write of every page it touches); this process's objects are
    collected as before once the child is started, and cyclic garbage a child makes is still
    collected in the child."""
    import gc

    assert gc.get_freeze_count() == 0
    got: dict[int, tuple[int, int]] = {}

    def child(k: int) -> tuple[int, int]:
        class Cycle:
            pass

        a = Cycle()
        a.me = a  # a cycle made in the child: not frozen, collected
        del a
        return gc.get_freeze_count(), gc.collect()

    forked.fork_each([1, 2], child, 2, lambda k, v, err: got.__setitem__(k, v))
    assert set(got) == {1, 2}
    assert all(frozen > 1000 and collected >= 1 for frozen, collected in got.values())
    assert gc.get_freeze_count() == 0
