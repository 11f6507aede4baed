"""Real-time factor of one 22 s overtaking run per condition and engine (simulation only).

    python benchmarks/overtake_rtf.py [--repeats N] [--dt S] [--engines compiled,reference]

Engines are interleaved run by run (the machine is shared: compare within one invocation).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics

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
    args = ap.parse_args()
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


if __name__ == "__main__":
    main()
