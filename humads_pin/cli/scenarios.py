"""``humads scenarios`` (list the bundled scenarios) and ``humads run`` (run one, scored)."""

from __future__ import annotations

import contextlib
import dataclasses
from pathlib import Path
from typing import Any

import click

from humads_pin.cli.common import OUT_DIR, HumadsCommand, dump_json, sigterm_as_interrupt
from humads_pin.core.errors import InputError
from humads_pin.core.forked import flush_std
from humads_pin.scenario.conditions import CONDITION_ALIASES, CONDITIONS

RUN_FILE = "run.h5"


@click.command(name="scenarios", cls=HumadsCommand)
def scenarios_cmd() -> None:
    """List the bundled scenarios, one line each: name, score kind, description."""
    from humads_pin.scenario.scenario import bundled_scenarios, load_scenario

    for name, path in bundled_scenarios().items():
        sc = load_scenario(path)
        click.echo(f"{name:18s} [{sc.score}] {sc.description or '(no description)'}")


@click.command(name="run", cls=HumadsCommand)
@click.argument("scenario", metavar="SCENARIO_OR_TOML")
@click.option(
    "--condition",
    "cond",
    type=click.Choice([*CONDITION_ALIASES, *CONDITIONS]),
    default="manual",
    show_default=True,
    help="manual (= mc), assisted (= no_conflict: the ADS follows the driver's path), "
    "conflict (= conflict1: the ADS follows its own path, road.ads_path), conflict2, ads_only.",
)
@click.option(
    "--mode",
    default="tense",
    show_default=True,
    metavar="MODE",
    help="Driver mode: tense, relaxed, any [modes.NAME], both or all.",
)
@click.option(
    "--assist",
    default=None,
    metavar="NAME",
    help="Steering assist overriding [ads] controller: paper (eq. 9), yielding, or a plug-in "
    "FILE.py:Class.",
)
@click.option(
    "--speed-kmh",
    type=float,
    default=None,
    help="Reference speed [km/h] of a road scenario (overrides road.speed_mps).",
)
@click.option("--json", "as_json", is_flag=True, help="Print metrics and score as JSON.")
@click.option(
    "--out",
    "out_dir",
    type=OUT_DIR,
    default=None,
    help="Folder for run.h5 (signals with units, provenance) and the figures (PNG).",
)
def run_cmd(
    scenario: str,
    cond: str,
    mode: str,
    assist: str | None,
    speed_kmh: float | None,
    as_json: bool,
    out_dir: Path | None,
) -> None:
    """Run one scenario (a bundled name or a TOML file) and score it pass/fail."""
    from humads_pin.analysis.score import score_run
    from humads_pin.experiments.study import check_scenario, resolve_modes, run_one, run_summary
    from humads_pin.scenario.scenario import load_scenario
    from humads_pin.sim.result import check_run_memory
    from humads_pin.sim.models import Models
    from humads_pin.store.outdir import output_folder

    sc = load_scenario(scenario)
    if assist is not None:
        sc = dataclasses.replace(sc, ads=dataclasses.replace(sc.ads, controller=assist, params={}))
    if speed_kmh is not None:
        if not sc.road.kind:
            raise InputError(
                f"--speed-kmh={speed_kmh!r} is invalid for {sc.name!r}: allowed only for a "
                "scenario with a [road]"
            )
        if not 0.0 < speed_kmh <= 250.0:
            raise InputError(
                f"--speed-kmh={speed_kmh!r} is invalid: allowed values are in (0, 250]"
            )
        sc = dataclasses.replace(sc, road=dataclasses.replace(sc.road, speed_mps=speed_kmh / 3.6))
    c = CONDITION_ALIASES.get(cond, cond)
    modes: list[str | None] = (
        [None] if not CONDITIONS[c].driver_on_wheel else list(resolve_modes(mode, sc))
    )
    check_run_memory(sc, len(modes))
    check_scenario(sc)
    models = Models(sc)
    folder = output_folder(out_dir) if out_dir is not None else contextlib.nullcontext()
    with folder as out, sigterm_as_interrupt():
        results = [run_one(sc, c, m, models) for m in modes]
        scores = [score_run(r) for r in results]
        written = _write(results, scores, out) if out is not None else []
    summaries = [
        {**run_summary(r), "assist": sc.ads.controller, "score": s}
        for r, s in zip(results, scores, strict=True)
    ]
    if as_json:
        click.echo(
            dump_json(
                {
                    "scenario": sc.name,
                    "source": sc.source,
                    "runs": summaries,
                    "files": [str(p) for p in written],
                }
            )
        )
    else:
        for s in summaries:
            verdict = "PASS" if s["score"]["passed"] else "FAIL"
            crit = ", ".join(
                f"{k} = {v['value']:.4g} {v['unit']}" for k, v in s["score"]["criteria"].items()
            )
            click.echo(f"{sc.name} {s['condition']} {s['mode']}: {verdict} ({crit})")
        for p in written:
            click.echo(f"wrote {p}")
    flush_std()


def _write(results, scores, out: Path) -> list[Path]:
    """run.h5 (every signal with its unit; road runs add the Frenet s and lateral error), then
    the figures."""
    import json

    from humads_pin.analysis.metrics import lateral_error_m
    from humads_pin.plots.scenario import SCENARIO_FIGURES
    from humads_pin.store.hdf5 import Signal, save_figure, write_hdf5
    from humads_pin.store.study import run_group, run_key

    sc = results[0].scenario
    every = sc.simulation.log_every
    tree: dict[str, Any] = {"runs": {}, "scenario_name": sc.name, "score_kind": sc.score}
    for r, s in zip(results, scores, strict=True):
        group = run_group(r, every)
        group["signals"]["lateral_error"] = Signal(
            lateral_error_m(r)[::every],
            "m",
            "lateral error: y - y_ref, or on a road the offset perpendicular to the path (Frenet)",
        )
        tree["runs"][run_key(r)] = {
            **group,
            "passed": int(s["passed"]),
            "score_json": json.dumps(s),
        }
    params = {
        "scenario": sc,
        "gains": dict(sc.modes),
        "runs": [[r.condition, r.mode] for r in results],
    }
    written = [write_hdf5(out / RUN_FILE, tree, params)]  # first: plotting never loses runs
    import matplotlib.pyplot as plt

    for name, fn in SCENARIO_FIGURES.items():
        fig = fn(results)
        written.append(save_figure(fig, out / name))
        plt.close(fig)
    return written
