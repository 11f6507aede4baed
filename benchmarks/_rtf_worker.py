"""A worker process for benchmarks/overtake_rtf.py --baseline: runs one closed-loop simulation
per request on stdin, of whichever humads-pin is first on PYTHONPATH, and prints its wall time.

Protocol, one line each: ``ENGINE CONDITION MODE`` in, ``WALL_S SIM_S`` out; ``quit`` ends it.
It imports the package by the module paths of either layout (0.2's ``study/`` or the layered
one), so one benchmark can time the old commit and the new one interleaved.
"""

from __future__ import annotations

import dataclasses
import sys


def _api():
    try:
        from humads_pin.scenario.conditions import CONDITIONS
        from humads_pin.scenario.scenario import load_scenario
        from humads_pin.sim.loop import simulate
        from humads_pin.sim.models import Models
    except ImportError:  # the 0.2 layout
        from humads_pin.study.closed_loop import Models, simulate
        from humads_pin.study.conditions import CONDITIONS
        from humads_pin.study.scenario import load_scenario
    return CONDITIONS, load_scenario, simulate, Models


def main() -> None:
    conditions, load_scenario, simulate, models_cls = _api()
    base = load_scenario()
    models = models_cls(base)
    scen = {}
    for line in sys.stdin:
        words = line.split()
        if not words or words[0] == "quit":
            break
        engine, cname, mode = words
        if engine not in scen:
            sim = dataclasses.replace(base.simulation, engine=engine)
            scen[engine] = dataclasses.replace(base, simulation=sim)
            simulate(scen[engine], conditions["mc"], base.modes["tense"], models)  # warm
        sc, cond = scen[engine], conditions[cname]
        r = simulate(sc, cond, sc.modes[mode] if cond.driver_on_wheel else None, models)
        print(f"{r.wall_time_s!r} {r.sim_time_s!r}", flush=True)


if __name__ == "__main__":
    main()
