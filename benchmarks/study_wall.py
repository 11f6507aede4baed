"""Wall time of the whole 9-run overtaking study (as `overtake --condition all`), peak memory.

python benchmarks/study_wall.py [--repeats N] [--workers N]
"""

from __future__ import annotations

import argparse
import inspect
import resource
import statistics
import subprocess
import sys
import time

from _common import header


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args()
    header("9-run overtaking study, simulation and metrics, no files")
    from humads_pin.experiments.study import plan_runs, run_study
    from humads_pin.scenario.scenario import load_scenario
    from humads_pin.sim.loop import warm_up_compiled
    from humads_pin.sim.models import Models

    sc = load_scenario()
    warm_up_compiled(verbose=False)
    models = Models(sc)  # built once, as the command does before the runs
    pairs = plan_runs(
        ["mc", "no_conflict", "conflict1", "conflict2", "ads_only"], ["tense", "relaxed"]
    )
    kw = {}
    if args.workers is not None and "workers" in inspect.signature(run_study).parameters:
        kw["workers"] = args.workers
    walls = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        res = run_study(sc, pairs, progress=False, models=models, **kw)
        walls.append(time.perf_counter() - t0)
    print(
        f"in-process study wall (9 runs with metrics, prebuilt models): median "
        f"{statistics.median(walls):.2f} s (repeats: {', '.join(f'{w:.2f}' for w in walls)}); "
        f"sum of the runs' own simulation walls {sum(r.wall_time_s for r in res):.2f} s"
    )
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    kids_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"peak memory (max RSS): this process {rss_mb:.0f} MB, largest child {kids_mb:.0f} MB")
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "humads_pin.overtake", "--condition", "all", "--json", "--quiet"],
        check=True,
        capture_output=True,
    )
    print(
        f"whole command `overtake --condition all --json` (imports, model, runs): "
        f"{time.perf_counter() - t0:.2f} s"
    )


if __name__ == "__main__":
    main()
