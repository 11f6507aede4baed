"""Short work split over forked child processes: figures, and the runs of a short sweep.

Drawing a figure with Matplotlib is pure Python and text layout, ~0.1 s each; a sweep draws
dozens. Forking shares everything already imported and built, so on a 2-core machine two
processes draw them in about half the time, with no start-up to pay. Each child writes its own
files (atomically, ``hdf5.atomic_path``), dies with its parent, and reports only an exit code;
whatever a child did not finish the parent does itself, so no result is lost to a failed child.
"""

from __future__ import annotations

import contextlib
import os
import signal
import struct
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import TypeVar

T = TypeVar("T")


#: Items a pipe can hold for ``run_split`` (4 bytes each in a 64 KiB pipe buffer); more run
#: serially (the write of the indices would otherwise block before any process reads).
_MAX_SHARED_ITEMS = 16_384


def die_with_parent(parent_pid: int) -> None:
    """Tie a child's life to ``parent_pid``: when the parent dies (even by SIGKILL) the child
    gets SIGKILL from the kernel (Linux prctl PR_SET_PDEATHSIG), and, portably, a watchdog
    thread ends it once its parent pid changes (re-parented to init)."""
    if sys.platform.startswith("linux"):
        import ctypes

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


def can_fork() -> bool:
    """Whether forking is safe here: Linux, and no other Python thread alive (a fork copies
    only the calling thread, so a lock another thread holds would stay locked in the child)."""
    return sys.platform.startswith("linux") and threading.active_count() == 1


def _init_pool_child(parent_pid: int) -> None:
    """A forked pool worker: dies with its parent; Ctrl-C and SIGTERM are the parent's (it
    saves the finished results and ends the pool)."""
    die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


@contextlib.contextmanager
def fork_pool(processes: int) -> Iterator[ProcessPoolExecutor]:
    """A process pool of ``processes`` forked workers (check ``can_fork`` first): they inherit
    what this process imported and built, die with it, and leave signals to it. However the
    block ends (an interrupt, an exception), no worker outlives it."""
    import multiprocessing as mp

    pool = ProcessPoolExecutor(
        max_workers=processes,
        mp_context=mp.get_context("fork"),
        initializer=_init_pool_child,
        initargs=(os.getpid(),),
    )
    try:
        yield pool
        pool.shutdown()
    except BaseException:
        procs = list((getattr(pool, "_processes", None) or {}).values())
        manager = getattr(pool, "_executor_manager_thread", None)  # shutdown forgets it
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in procs:
            with contextlib.suppress(OSError, ValueError):
                proc.kill()
        deadline = time.monotonic() + 5.0
        for proc in procs:
            with contextlib.suppress(OSError, ValueError, AssertionError):
                proc.join(timeout=5)
                # join returns once the child's pipe closes, which a dying process does a
                # moment before it can be reaped: poll until it is.
                while proc.is_alive() and time.monotonic() < deadline:
                    time.sleep(0.005)
        # The pool's manager thread ends once it sees its workers gone; wait for it (bounded),
        # or it would stop this process from forking again (``can_fork``) for a while.
        if manager is not None:
            manager.join(timeout=max(0.0, deadline - time.monotonic()))
        raise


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
            # Flush first, or the child would print the parent's buffered output again.
            sys.stdout.flush()
            sys.stderr.flush()
            pid = os.fork()
            if pid == 0:  # the child: its share, then out without the parent's cleanup
                code = 1
                try:
                    signal.signal(signal.SIGINT, signal.SIG_DFL)
                    signal.signal(signal.SIGTERM, signal.SIG_DFL)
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
