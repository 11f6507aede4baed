"""Real-time factor of one 22 s overtaking run per condition and engine (simulation only).

    python benchmarks/overtake_rtf.py [--repeats N] [--dt S] [--engines compiled,reference]
    python benchmarks/overtake_rtf.py --baseline OLD_CHECKOUT [--repeats N] [--engines compiled]

Engines are interleaved run by run (the machine is shared: compare within one invocation). With
``--baseline``, every run of this checkout alternates with the same run of another checkout (an
old commit's ``git worktree``), each in a worker process of its own (benchmarks/_rtf_worker.py),
and the table gives both and their ratio.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import subprocess
import sys
from pathlib import Path

from _common import header

from humads_pin.scenario.conditions import CONDITIONS
from humads_pin.scenario.scenario import load_scenario
from humads_pin.sim.loop import simulate
from humads_pin.sim.models import Models


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--dt", type=float, default=None)
    ap.add_argument("--engines", default="compiled,reference")
    ap.add_argument("--baseline", default=None, help="another checkout to interleave with")
    args = ap.parse_args()
    if args.baseline:
        against_baseline(args.baseline, args.engines.split(","), args.repeats)
        return
    base = load_scenario()
    if args.dt:
        base = dataclasses.replace(
            base, simulation=dataclasses.replace(base.simulation, dt_s=args.dt)
        )
    engines = args.engines.split(",")
    scen = {
        e: dataclasses.replace(base, simulation=dataclasses.replace(base.simulation, engine=e))
        for e in engines
    }
    header(
        f"one overtaking run, dt = {base.simulation.dt_s * 1e3:g} ms, "
        f"{base.timing.duration_s:g} s simulated, medians of {args.repeats}"
    )
    models = Models(base)
    for sc in scen.values():  # warm (numba cache, first-call costs) outside the timing
        simulate(sc, CONDITIONS["mc"], sc.modes["tense"], models)
    print(
        f"{'condition':12s} {'mode':9s} "
        + " ".join(f"{e + ' RTF':>14s} {'spread':>9s} {'us/step':>7s}" for e in engines)
    )
    rtfs: dict[str, list[float]] = {e: [] for e in engines}
    for cname, cond in CONDITIONS.items():
        for m in ("tense", "relaxed") if cond.driver_on_wheel else ("tense",):
            walls: dict[str, list[float]] = {e: [] for e in engines}
            for _ in range(args.repeats):
                for e, sc in scen.items():
                    r = simulate(sc, cond, sc.modes[m] if cond.driver_on_wheel else None, models)
                    walls[e].append(r.wall_time_s)
            n = round(r.sim_time_s / r.dt_s)
            cells = []
            for e in engines:
                w = statistics.median(walls[e])
                if cond.driver_on_wheel:
                    rtfs[e].append(r.sim_time_s / w)
                spread = f"{r.sim_time_s / max(walls[e]):.0f}-{r.sim_time_s / min(walls[e]):.0f}"
                cells.append(f"{r.sim_time_s / w:14.0f} {spread:>9s} {w / n * 1e6:7.1f}")
            print(f"{cname:12s} {r.mode:9s} " + " ".join(cells))
    for e in engines:
        print(f"median RTF over the 8 hands-on runs, {e}: {statistics.median(rtfs[e]):.0f}")


def against_baseline(baseline: str, engines: list[str], repeats: int) -> None:
    """Every hands-on run of the study on this checkout and on ``baseline``, interleaved."""
    here = Path(__file__).resolve().parents[1]
    workers = {}
    for label, root in (("new", here), ("old", Path(baseline).resolve())):
        env = {**os.environ, "PYTHONPATH": str(root), "HUMADS_PIN_CACHE_DIR": "off"}
        workers[label] = subprocess.Popen(
            [sys.executable, str(Path(__file__).with_name("_rtf_worker.py"))],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env, cwd="/",
        )  # fmt: skip
    header(f"new ({here}) against old ({baseline}), interleaved, medians of {repeats}")
    print(
        f"{'engine':9s} {'condition':12s} {'mode':8s} {'new RTF':>8s} {'old RTF':>8s} {'ratio':>6s}"
    )
    try:
        for e in engines:
            per: dict[str, list[float]] = {"new": [], "old": []}
            for cname, cond in CONDITIONS.items():
                if not cond.driver_on_wheel:
                    continue
                for mode in ("tense", "relaxed"):
                    rtf: dict[str, list[float]] = {"new": [], "old": []}
                    for _ in range(repeats):
                        for label, w in workers.items():
                            assert w.stdin is not None and w.stdout is not None
                            w.stdin.write(f"{e} {cname} {mode}\n")
                            w.stdin.flush()
                            wall, sim = (float(x) for x in w.stdout.readline().split())
                            rtf[label].append(sim / wall)
                    med = {k: statistics.median(v) for k, v in rtf.items()}
                    for k in per:
                        per[k].append(med[k])
                    print(
                        f"{e:9s} {cname:12s} {mode:8s} {med['new']:8.0f} {med['old']:8.0f} "
                        f"{med['new'] / med['old']:6.3f}"
                    )
            new, old = statistics.median(per["new"]), statistics.median(per["old"])
            print(
                f"median RTF over the 8 hands-on runs, {e}: new {new:.0f}, old {old:.0f}, "
                f"ratio {new / old:.3f}"
            )
    finally:
        for w in workers.values():
            if w.stdin is not None:
                w.stdin.write("quit\n")
                w.stdin.close()
            w.wait(timeout=30)


if __name__ == "__main__":
    main()
