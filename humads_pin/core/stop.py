"""A requested stop (Ctrl-C, SIGTERM) that must not be lost.

The commands turn both signals into ``KeyboardInterrupt`` with :func:`handler`. Two places
would lose it:

- inside a callback Python calls for itself (a weakref finaliser during garbage collection,
  a fork's own callbacks, where logging releases its lock), Python prints the exception and
  carries on: the handler therefore also sets ``REQUESTED``, and the long loops (the runs of a
  sweep or a study) call :func:`check` between runs;
- around a fork, where the child must be recorded before anything can stop the parent: within
  :func:`deferred` the handler only sets ``REQUESTED``, and the stop is raised when the block
  ends. (Blocking the signals is not enough: a process-directed signal goes to any thread
  that does not block it, BLAS's worker threads included, and Python then runs the handler in
  the main thread anyway.)
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

#: Set by the commands' signal handler; cleared when a command's block ends.
REQUESTED = threading.Event()
_DEFERRING = [0]  # depth of ``deferred`` blocks (handlers run in the main thread only)


def handler(signum, frame) -> None:
    """The commands' handler of SIGINT and SIGTERM: record the stop, and raise it unless a
    ``deferred`` block is running (that block raises it when it ends)."""
    REQUESTED.set()
    if _DEFERRING[0] == 0:
        raise KeyboardInterrupt


def check() -> None:
    """Raise ``KeyboardInterrupt`` if a stop was requested (a swallowed one included)."""
    if REQUESTED.is_set():
        raise KeyboardInterrupt


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Within the block a stop is only recorded; it is raised when the outermost block ends."""
    _DEFERRING[0] += 1
    try:
        yield
    finally:
        _DEFERRING[0] -= 1
    if _DEFERRING[0] == 0:
        check()
