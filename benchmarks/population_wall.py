"""Per-body set-up, the bundled population example cold, and its no-op resume, old and new
interleaved in one run (``--baseline OLD_CHECKOUT``, e.g. a ``git worktree`` of an older
commit), so that a shared machine's load hits both alike. Prints medians, ranges, the CPU time
of each command (its own and its children's: on a loaded machine the wall time mostly measures
the others) and the load average before and after.

- ``setup``: ``sim.models.Models`` of 8 scaled bodies (the example's bounds and between) in one
  process, posture cache off: seconds per body;
- ``cold``: ``humads population scenarios/population_example.toml`` into a new folder with a new
  (empty) posture cache, the whole command;
- ``resume``: the same command again into that finished folder (nothing to do);
- ``components``: the population in one process (its forked children's work done here, so
  that every part is timed), new posture cache: CPU seconds per run of each component, the
  start-up (imports, spec, plan, compiled code), the per-body models (URDF, Pinocchio model,
  posture table), the per-run build, the loop, metrics, the part files, and the end (the
  combined files, the population's tables and figure, the manifest).

python benchmarks/population_wall.py [--repeats N] [--baseline DIR] [--spec SPEC.toml]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import header

ROOT = Path(__file__).resolve().parents[1]
SETUP = """
import os, sys, time
os.environ["HUMADS_PIN_CACHE_DIR"] = "off"
from humads_pin.scenario.scenario import load_scenario
from humads_pin.scenario.sweep_spec import build_scenario
from humads_pin.sim.models import Models
try:  # where it lives since the loop compiled end to end; older checkouts: sim.models
    from humads_pin.sim.loop import warm_up_compiled
except ImportError:
    from humads_pin.sim.models import warm_up_compiled
warm_up_compiled(verbose=False)
base = load_scenario(None)
Models(base)
bodies = [(1.41, 40.0, "female"), (1.85, 120.0, "female"), (1.52, 50.0, "male"),
          (2.00, 150.0, "male"), (1.63, 68.0, "female"), (1.76, 85.0, "male"),
          (1.55, 55.0, "female"), (1.90, 100.0, "male")]
walls, cpus = [], []
for st, m, sex in bodies:
    sc = build_scenario(base, {"body.stature_m": st, "body.mass_kg": m, "body.sex": sex})
    t, c = time.perf_counter(), time.process_time()
    Models(sc)
    walls.append(time.perf_counter() - t)
    cpus.append(time.process_time() - c)
print(sorted(walls)[len(walls) // 2], sorted(cpus)[len(cpus) // 2])
"""

#: The population in one process, each component's CPU time summed (``time.process_time``
#: around the functions both old and new code have); prints one JSON line of seconds.
COMPONENTS = """
import json, os, shutil, sys, tempfile, time
c0 = time.process_time()
tmp = tempfile.mkdtemp()
os.environ["HUMADS_PIN_CACHE_DIR"] = tmp + "/cache"
acc = {}
def wrap(mod, name, label):
    f = getattr(mod, name)
    def w(*a, **k):
        c = time.process_time()
        try:
            return f(*a, **k)
        finally:
            acc[label] = acc.get(label, 0.0) + time.process_time() - c
    setattr(mod, name, w)
import humads_pin.experiments.population as pop
import humads_pin.experiments.run as run
import humads_pin.experiments.sweep as sw
import humads_pin.sim.loop as loop
acc["imports"] = time.process_time() - c0
forked = sw.map_runs
sw.map_runs = lambda *a, **k: forked(*a, **{**k, "where": "here"})
wrap(pop, "load_population_spec", "spec"); wrap(pop, "plan_population", "plan")
wrap(sw, "warm_up_compiled", "compiled code"); wrap(run, "models_for", "models")
wrap(loop, "build", "build"); wrap(loop, "run_blocks", "loop"); wrap(run, "finish_run", "metrics")
wrap(sw, "run_record", "run (all)"); wrap(sw, "write_part", "part files")
wrap(sw, "read_records", "read parts"); wrap(pop, "read_records", "read parts (population)")
wrap(sw, "rebuild_combined", "sweep.h5"); wrap(sw, "write_csv", "sweep.csv")
wrap(pop, "write_population_outputs", "tables, figure"); wrap(pop, "write_manifest", "manifest")
res = pop.run_population(sys.argv[1], tmp + "/out", progress=False)
acc["total"] = time.process_time() - c0
acc["children (figure)"] = sum(os.times()[2:4])
acc["runs"] = res.n_run
shutil.rmtree(tmp)
print(json.dumps(acc))
"""


def components(src: Path, spec: str) -> dict[str, float]:
    """CPU seconds of each component of the population in one process (COMPONENTS)."""
    _, _, out = command(src, [sys.executable, "-c", COMPONENTS, spec], {})
    return json.loads(out.splitlines()[-1])


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def command(src: Path, args: list[str], env: dict[str, str]) -> tuple[float, float, str]:
    """(wall [s], CPU of it and its children [s], stdout) of one command run in ``src``."""
    c0, t0 = _children_cpu(), time.perf_counter()
    done = subprocess.run(
        args,
        cwd=src,
        env={**os.environ, "PYTHONPATH": str(src), **env},
        capture_output=True,
        text=True,
        check=True,
    )
    return time.perf_counter() - t0, _children_cpu() - c0, done.stdout


def setup(src: Path) -> tuple[float, float]:
    """(median wall, median CPU) of one scaled body's Models [s]."""
    _, _, out = command(src, [sys.executable, "-c", SETUP], {})
    wall, cpu = out.split()[-2:]
    return float(wall), float(cpu)


def cold_and_resume(src: Path, spec: str) -> dict[str, tuple[float, float]]:
    """The population cold (new cache, new folder), then its no-op resume: (wall, CPU) each."""
    with tempfile.TemporaryDirectory() as tmp:
        env = {"HUMADS_PIN_CACHE_DIR": f"{tmp}/cache"}
        cmd = [sys.executable, "-m", "humads_pin.cli", "population", spec, "--out",
               f"{tmp}/out", "--quiet", "--json"]  # fmt: skip
        cold = command(src, cmd, env)
        resume = command(src, cmd, env)
        assert json.loads(resume[2])["run"] == 0, resume[2]
    return {"cold": cold[:2], "resume": resume[:2]}


def resume_only(src: Path, spec: str, folder: Path) -> tuple[float, float]:
    """The no-op resume into an existing finished ``folder``: (wall, CPU)."""
    cmd = [sys.executable, "-m", "humads_pin.cli", "population", spec, "--out", str(folder),
           "--quiet", "--json"]  # fmt: skip
    wall, cpu, out = command(src, cmd, {})
    assert json.loads(out)["run"] == 0, out
    return wall, cpu


def _stats(xs: list[float]) -> str:
    return f"median {statistics.median(xs):.3g} [{min(xs):.3g}, {max(xs):.3g}]"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--baseline", type=Path, default=None, help="checkout to compare with")
    ap.add_argument("--spec", default="scenarios/population_example.toml")
    ap.add_argument(
        "--what",
        default="setup,cold,resume",
        help="comma-separated measurements: setup, cold, resume, components",
    )
    ap.add_argument(
        "--resume-dir",
        type=Path,
        default=None,
        help="a finished folder of --spec: time only the no-op resume into a copy of it per "
        "variant (instead of a cold run first)",
    )
    args = ap.parse_args()
    what = args.what.split(",")
    header(f"population set-up, cold run and no-op resume ({args.spec})")
    print(f"# load average before: {os.getloadavg()}", flush=True)
    variants = {"new": ROOT}
    if args.baseline is not None:
        variants["old"] = args.baseline.resolve()
    res: dict[str, dict[str, list[tuple[float, float]]]] = {
        k: {"setup": [], "cold": [], "resume": []} for k in variants
    }
    parts: dict[str, list[dict[str, float]]] = {k: [] for k in variants}
    with tempfile.TemporaryDirectory() as tmp:
        copies = {}
        if args.resume_dir is not None:
            import shutil

            for name in variants:
                copies[name] = Path(tmp) / name
                shutil.copytree(args.resume_dir, copies[name])
        for i in range(args.repeats):
            for name, src in variants.items():
                got: dict[str, tuple[float, float]] = {}
                if "setup" in what:
                    got["setup"] = setup(src)
                if "cold" in what:
                    got.update(cold_and_resume(src, args.spec))
                elif "resume" in what and name in copies:
                    got["resume"] = resume_only(src, args.spec, copies[name])
                if "components" in what:
                    parts[name].append(components(src, args.spec))
                    print(f"# {i} {name} components {json.dumps(parts[name][-1])}", flush=True)
                for k, v in got.items():
                    res[name][k].append(v)
                    print(f"# {i} {name} {k} wall {v[0]:.3f} s CPU {v[1]:.3f} s", flush=True)
    for name, by in res.items():
        for w, rows in by.items():
            if rows:
                print(
                    f"{name:4s} {w:7s} wall {_stats([r[0] for r in rows])} s; "
                    f"CPU {_stats([r[1] for r in rows])} s ({len(rows)} repeats)"
                )
    if "old" in res:
        for w in ("setup", "cold", "resume"):
            pairs = list(zip(res["old"][w], res["new"][w], strict=True))
            if pairs:
                print(
                    f"old/new {w:7s} wall {_stats([o[0] / n[0] for o, n in pairs])}; "
                    f"CPU {_stats([o[1] / n[1] for o, n in pairs])}"
                )
    if any(parts.values()):
        print("CPU per run by component [ms], median [range] (one process, new posture cache):")
        keys = list(dict.fromkeys(k for rows in parts.values() for r in rows for k in r))
        keys.remove("runs")
        for k in keys:
            cells = []
            for name, rows in parts.items():
                xs = [1e3 * r.get(k, 0.0) / r["runs"] for r in rows]
                cells.append(f"{name} {_stats(xs)}" if xs else f"{name} -")
            print(f"  {k:24s} " + "; ".join(cells))
    print(f"# load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
