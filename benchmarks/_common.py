"""Shared header for the benchmark scripts: machine and versions."""

from __future__ import annotations

import os
import platform
import statistics
import time
from collections.abc import Callable


def header(title: str) -> None:
    from humads_pin import __version__
    from humads_pin.store.hdf5 import git_revision, library_versions

    libs = library_versions()
    print(f"# {title}")
    print(
        f"# humads-pin {__version__} ({git_revision()}), python {libs['python']}, "
        f"pin {libs['pin']}, numpy {libs['numpy']}"
    )
    print(f"# {platform.machine()}, {os.cpu_count()} cores, {platform.platform()}")


def median_time(fn: Callable[[], object], repeats: int) -> tuple[float, list[float]]:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times
