"""Wall time of the bundled 20-run sweep example as a user runs it, into a fresh folder each time.

Times the whole command (interpreter, imports, runs, files, plots) and the sweep's own wall
(``--json``), interleaved across variants so that the shared machine's noise hits all alike:

- ``default``: no --workers/--scheduler (short sweeps run on this machine without Dask);
- ``dask``: ``--workers 2``, every run on a local Dask cluster;
- ``baseline``: with ``--baseline DIR``, the same command from another checkout (e.g. a
  ``git worktree`` of an older commit), for before/after in one run.

python benchmarks/sweep_wall.py [--repeats N] [--baseline DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import header

ROOT = Path(__file__).resolve().parents[1]
SPEC = "scenarios/sweep_example.toml"


def one(src: Path, extra: list[str]) -> tuple[float, float]:
    """(whole command wall, the sweep's own wall) [s] of one call into a new folder."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "humads_pin.sweep", SPEC, "--out", f"{tmp}/out"]
        t0 = time.perf_counter()
        done = subprocess.run(
            [*cmd, "--quiet", "--json", *extra],
            cwd=src,
            env={**os.environ, "PYTHONPATH": str(src)},
            capture_output=True,
            text=True,
            check=True,
        )
        wall = time.perf_counter() - t0
    return wall, float(json.loads(done.stdout)["wall_time_s"])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--baseline", type=Path, default=None, help="checkout to compare with")
    args = ap.parse_args()
    header("20-run sweep example (scenarios/sweep_example.toml), whole command, fresh folder")
    variants = {"default": (ROOT, []), "dask": (ROOT, ["--workers", "2"])}
    if args.baseline is not None:
        variants["baseline"] = (args.baseline.resolve(), [])
    for src, extra in variants.values():  # warm: numba's cache and the OS's file cache
        one(src, extra)
    res: dict[str, list[tuple[float, float]]] = {k: [] for k in variants}
    for _ in range(args.repeats):
        for name, (src, extra) in variants.items():
            res[name].append(one(src, extra))
    for name, rows in res.items():
        cmd = [r[0] for r in rows]
        own = [r[1] for r in rows]
        print(
            f"{name:8s} whole command median {statistics.median(cmd):.2f} s "
            f"[{min(cmd):.2f}, {max(cmd):.2f}]; sweep's own wall median "
            f"{statistics.median(own):.2f} s [{min(own):.2f}, {max(own):.2f}] "
            f"({len(rows)} repeats)"
        )


if __name__ == "__main__":
    main()
