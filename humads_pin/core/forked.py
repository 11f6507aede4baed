"""Short work split over forked child processes: figures, and the runs of a short sweep.

Forking shares everything already imported and built (Matplotlib, the compiled core, a run's
models), so there is no start-up to pay, unlike a spawned pool or a Dask cluster:

- ``run_split``: side-effect work (drawing figures: pure Python and text layout, ~0.1 s each,
  dozens per sweep) shared out over the cores; each child writes its own files atomically
  (``hdf5.atomic_path``), and whatever a failed child did not finish the parent does itself.
- ``fork_each``: a child per task (the runs of a short sweep), results back through a pipe, so
  a task that kills its process costs no other task.

Children die with their parent (``die_with_parent``) and never outlive the call.
"""

from __future__ import annotations

import contextlib
import ctypes
import faulthandler
import gc
import os
import pickle
import selectors
import signal
import struct
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import TypeVar

from humads_pin.core import stop

T = TypeVar("T")
R = TypeVar("R")


#: Items a pipe can hold for ``run_split`` (4 bytes each in a 64 KiB pipe buffer); more run
#: serially (the write of the indices would otherwise block before any process reads).
_MAX_SHARED_ITEMS = 16_384


def flush_std() -> None:
    """Flush stdout and stderr if they exist and are open (a closed stdout is None)."""
    for stream in (sys.stdout, sys.stderr):
        if stream is not None:
            with contextlib.suppress(OSError, ValueError):
                stream.flush()


_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _due_handlers() -> None:
    """Nothing, as a Python call: CPython runs the signal handlers already due when a Python
    function starts, so an interrupt that arrived just before the signals were blocked is
    raised here, at a safe point, and not inside the fork's own callbacks (where Python would
    ignore it with logging's lock still held)."""


@contextlib.contextmanager
def stop_signals_held() -> Iterator[None]:
    """Hold Ctrl-C and SIGTERM within the block (they arrive when it ends): around a fork and
    the recording of its child, and for code that forks through a library (a fork-context
    process pool starts its workers on submit), where an interrupt raised inside the fork's
    callbacks would be ignored by Python and lost. The signals are blocked in this thread, and
    the commands' handler defers the stop (``core.stop.deferred``), since a signal can reach the
    process through another thread."""
    before = signal.pthread_sigmask(signal.SIG_BLOCK, [])  # the mask, unchanged
    with stop.deferred():  # the commands' handler records a stop here and raises it after
        try:
            # Blocked inside the try: an interrupt raised on the way in cannot leave them
            # blocked.
            signal.pthread_sigmask(signal.SIG_BLOCK, _STOP_SIGNALS)
            _due_handlers()
            yield
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, before)


def _as_child(handler: signal.Handlers) -> None:
    """In a child forked under ``stop_signals_held``: its handler for Ctrl-C and SIGTERM, then
    let them in. The parent forks with them held until it has recorded the child: an
    interrupt raised inside the fork's own callbacks (logging releases its lock there) would be
    ignored by Python and lost, and one raised before the child is recorded would leave it
    running."""
    for sig in _STOP_SIGNALS:
        signal.signal(sig, handler)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP_SIGNALS)


def die_with_parent(parent_pid: int) -> None:
    """Tie a child's life to ``parent_pid``: when the parent dies (even by SIGKILL) the child
    gets SIGKILL from the kernel (Linux prctl PR_SET_PDEATHSIG), and, portably, a watchdog
    thread ends it once its parent pid changes (re-parented to init)."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:  # the parent died before the prctl took effect
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="humads-parent-watchdog", daemon=True).start()


@contextlib.contextmanager
def heap_frozen() -> Iterator[None]:
    """Fork within the block with every object alive moved out of the garbage collector's
    reach (``gc.freeze``), then back for this process when it ends; a child keeps them frozen.
    A child's full collections would otherwise walk the whole inherited heap (Pinocchio,
    numba, SciPy and a population's planned runs: millions of objects), time spent for nothing
    and every page they touch copied (copy-on-write); the objects made after the fork are
    collected as usual. Nothing is done where something else froze objects already."""
    mine = gc.get_freeze_count() == 0
    if mine:
        gc.freeze()
    pid = os.getpid()
    try:
        yield
    finally:
        if mine and os.getpid() == pid:  # the parent; a child keeps the heap frozen
            gc.unfreeze()


def can_fork() -> bool:
    """Whether forking is safe here: Linux, and no other Python thread alive (a fork copies
    only the calling thread, so a lock another thread holds would stay locked in the child)."""
    return sys.platform.startswith("linux") and threading.active_count() == 1


def _died(status: int) -> str:
    code = os.waitstatus_to_exitcode(status)
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        return f"its process died of {name}"
    return f"its process exited with code {code} before returning a result"


def _child_task(fn: Callable[[T], R], task: T, r: int, w: int, parent: int) -> None:
    """A ``fork_each`` child: one task, its pickled result down the pipe, out (never returns).

    Its standard output goes to standard error: the result comes back through the pipe, and a
    task that prints (a plug-in's ``print``) must not mix text into the parent's output, which
    may be machine-readable (``--json``). The child ignores Ctrl-C and SIGTERM (the parent
    handles them), so a ``KeyboardInterrupt`` here was raised by the task itself: it is the
    task's failure, reported like an exception, never a stop."""
    code = 1
    try:
        os.close(r)
        # A crash is reported in one line by the parent, not as a C traceback.
        faulthandler.disable()
        die_with_parent(parent)
        flush_std()
        with contextlib.suppress(OSError):
            os.dup2(2, 1)
        if sys.stderr is not None:
            sys.stdout = sys.stderr
        try:
            payload = pickle.dumps(("ok", fn(task)), pickle.HIGHEST_PROTOCOL)
        except (Exception, KeyboardInterrupt, SystemExit) as exc:
            line = " ".join(str(exc).split())
            if isinstance(exc, KeyboardInterrupt):
                line = "raised inside the run (not a stop request)" + (f": {line}" if line else "")
            payload = pickle.dumps(("error", f"{type(exc).__name__}: {line}"))
        with os.fdopen(w, "wb") as out:
            out.write(payload)
        code = 0
    finally:
        os._exit(code)


def fork_each(
    tasks: Sequence[T],
    fn: Callable[[T], R],
    processes: int,
    on_done: Callable[[T, R | None, str], None],
    more: Callable[[], bool] = lambda: True,
    *,
    time_limit_s: float | None = None,
    on_wait: Callable[[T, float], None] | None = None,
    wait_every_s: float = 30.0,
) -> list[T]:
    """Run ``fn(task)`` for each task in a forked child of its own, at most ``processes`` at a
    time, and call ``on_done(task, result, "")`` here as each one returns (check ``can_fork``
    first).

    A child per task isolates the tasks: one whose process dies (a plug-in that segfaults or
    calls ``os._exit``) comes back as ``on_done(task, None, reason)`` and costs no other task.
    An exception ``fn`` raises comes back the same way, as one line. The children inherit what
    this process built (models, compiled code), die with it and leave Ctrl-C and SIGTERM to
    it. ``more()`` is asked before each new child: once it says no, no task starts; the tasks
    never started are returned. However the call ends, no child outlives it.

    A child's standard output goes to standard error (``_child_task``). A child running longer
    than ``time_limit_s`` [s] of wall-clock time is killed and comes back as
    ``on_done(task, None, "exceeded the wall-clock limit ...")``; while children run,
    ``on_wait(task, elapsed_s)`` is called every ``wait_every_s`` [s] for the longest-running
    one (a sign of life for the user).
    """
    parent = os.getpid()
    pending = list(tasks)
    running: dict[int, tuple[int, T, bytearray]] = {}  # read fd -> (pid, task, bytes so far)
    started: dict[int, float] = {}  # read fd -> its child's start (time.monotonic, [s])
    last_sign = time.monotonic()
    sel = selectors.DefaultSelector()
    try:
        while pending or running:
            while pending and len(running) < max(1, processes) and more():
                task = pending.pop(0)
                flush_std()  # or the child would print the parent's buffered output again
                with stop_signals_held(), heap_frozen():  # until the child is recorded
                    r, w = os.pipe()
                    pid = os.fork()
                    if pid == 0:
                        _as_child(signal.SIG_IGN)
                        _child_task(fn, task, r, w, parent)
                    os.close(w)
                    running[r] = (pid, task, bytearray())
                    started[r] = time.monotonic()
                    sel.register(r, selectors.EVENT_READ)
            if not running:
                break
            now = time.monotonic()
            if time_limit_s is not None:
                for fd in [fd for fd, t0 in started.items() if now - t0 > time_limit_s]:
                    with stop_signals_held():
                        pid, task, _ = running.pop(fd)
                        started.pop(fd)
                        sel.unregister(fd)
                        with contextlib.suppress(OSError):
                            os.kill(pid, signal.SIGKILL)
                        with contextlib.suppress(OSError):
                            os.waitpid(pid, 0)
                        os.close(fd)
                    on_done(
                        task,
                        None,
                        f"exceeded the wall-clock limit of {time_limit_s:g} s and was stopped",
                    )
                if not running:
                    continue
            if on_wait is not None and now - last_sign >= wait_every_s:
                oldest = min(started, key=started.__getitem__)
                on_wait(running[oldest][1], now - started[oldest])
                last_sign = now
            timeouts = [wait_every_s - (now - last_sign)] if on_wait is not None else []
            if time_limit_s is not None:
                timeouts.append(min(started.values()) + time_limit_s - now)
            timeout = max(0.01, min(timeouts)) if timeouts else None
            for key, _ in sel.select(timeout):
                fd = int(key.fd)
                chunk = os.read(fd, 1 << 20)
                if chunk:
                    running[fd][2].extend(chunk)
                    continue
                with stop_signals_held():  # reaped and forgotten together: no zombie, no
                    # stale pid for the clean-up below to kill
                    _, status = os.waitpid(running[fd][0], 0)
                    sel.unregister(fd)
                    pid, task, data = running.pop(fd)
                    started.pop(fd, None)
                    os.close(fd)
                try:
                    kind, value = pickle.loads(bytes(data))
                except Exception:  # nothing, or a result cut short: the process died
                    on_done(task, None, _died(status))
                    continue
                if kind == "ok":
                    on_done(task, value, "")
                else:
                    on_done(task, None, str(value))
        return pending
    finally:
        for fd, (pid, _, _) in running.items():  # interrupted: no child outlives the call
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
            with contextlib.suppress(OSError):
                os.waitpid(pid, 0)
            with contextlib.suppress(OSError):
                os.close(fd)
        sel.close()


def default_processes(n_items: int, min_per_process: int = 4) -> int:
    """One process per core, each with at least ``min_per_process`` items, at least one."""
    return max(1, min(os.cpu_count() or 1, n_items // max(1, min_per_process)))


def run_split(
    items: Sequence[T],
    work: Callable[[Iterable[T]], None],
    processes: int | None = None,
    cleanup: Callable[[int], None] | None = None,
) -> None:
    """Call ``work`` on ``items`` shared out over ``processes`` processes: this one and forked
    children, each calling ``work`` once with an iterator that hands it the next item not yet
    taken, so items of uneven cost even out. Items a failed child took and did not finish are
    done here afterwards.

    ``work`` must only write files and be safe to redo for an item. Serial (one call with
    ``items``) when forking is not safe (``can_fork``) or one process suffices. An exception
    in this process's share, or an interrupt, kills the children and propagates;
    ``cleanup(pid)`` then removes what a killed child may have left half-written (also after
    any child that failed).
    """
    n = default_processes(len(items)) if processes is None else max(1, processes)
    n = min(n, len(items))
    if n <= 1 or not can_fork() or len(items) >= _MAX_SHARED_ITEMS:
        work(items)
        return
    # Item indices wait in a pipe; a read of 4 bytes is atomic (under PIPE_BUF), so each index
    # goes to exactly one process. A process reports an item done on a second pipe when it
    # asks for the next one (work has finished the previous item by then).
    todo_r, todo_w = os.pipe()
    done_r, done_w = os.pipe()
    os.write(todo_w, b"".join(struct.pack("=I", k) for k in range(len(items))))
    os.close(todo_w)

    def share(report: Callable[[int], None]) -> Iterator[T]:
        while len(b := os.read(todo_r, 4)) == 4:
            k = struct.unpack("=I", b)[0]
            yield items[k]
            report(k)

    parent = os.getpid()
    children: set[int] = set()
    done_here: list[int] = []
    failed = False
    try:
        for _ in range(n - 1):
            flush_std()  # or the child would print the parent's buffered output again
            with stop_signals_held(), heap_frozen():  # until the child is recorded
                pid = os.fork()
                if pid == 0:  # the child: its share, then out without the parent's cleanup
                    code = 1
                    try:
                        _as_child(signal.SIG_DFL)
                        die_with_parent(parent)
                        os.close(done_r)

                        def report(k: int) -> None:
                            os.write(done_w, struct.pack("=I", k))

                        work(share(report))
                        code = 0
                    finally:
                        os._exit(code)
                children.add(pid)
        os.close(done_w)
        done_w = -1
        work(share(done_here.append))
        os.close(todo_r)
        todo_r = -1
        for pid in list(children):
            _, status = os.waitpid(pid, 0)
            children.discard(pid)
            if os.waitstatus_to_exitcode(status) != 0:
                failed = True
                if cleanup is not None:
                    cleanup(pid)
        if failed:
            reported = b""
            while chunk := os.read(done_r, 65536):  # every child has exited: EOF ends it
                reported += chunk
            done = set(done_here) | {
                struct.unpack_from("=I", reported, 4 * j)[0] for j in range(len(reported) // 4)
            }
            rest = [items[k] for k in range(len(items)) if k not in done]
            if rest:
                work(rest)
    finally:
        for pid in children:  # interrupted or failed here: no child outlives the call
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
            with contextlib.suppress(OSError):
                os.waitpid(pid, 0)
            if cleanup is not None:
                cleanup(pid)
        for fd in (todo_r, done_r, done_w):
            if fd >= 0:
                with contextlib.suppress(OSError):
                    os.close(fd)
