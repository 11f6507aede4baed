"""``humads overtake`` / ``python -m humads_pin.overtake``: the study of sections IV-V."""

from __future__ import annotations

import contextlib
import dataclasses
from pathlib import Path

import click

from humads_pin.cli.common import OUT_DIR, HumadsCommand, dump_json, run, sigterm_as_interrupt
from humads_pin.core.errors import InputError
from humads_pin.core.forked import flush_std
from humads_pin.experiments.study import (
    check_scenario,
    plan_runs,
    resolve_modes,
    run_study,
    run_summary,
)
from humads_pin.scenario.conditions import CONDITIONS, STUDY_CONDITIONS
from humads_pin.scenario.scenario import check_run_memory, load_scenario
from humads_pin.sim.loop import Models
from humads_pin.sim.result import RunResult
from humads_pin.store.outdir import output_folder
from humads_pin.store.study import write_study

CONDITION_CHOICES = (*CONDITIONS, "all")


@click.command(name="overtake", cls=HumadsCommand)
@click.option(
    "--condition",
    "cond",
    type=click.Choice(CONDITION_CHOICES),
    default="all",
    show_default=True,
    help="Shared-control condition: mc (manual), no_conflict, conflict1 (ADS keeps the "
    "lane), conflict2 (ADS h = 1.5 rad/m, tau_sw = 0.05 s), ads_only (hands off), "
    "or all (the 9-run study).",
)
@click.option(
    "--mode",
    default="both",
    show_default=True,
    metavar="MODE",
    help="Driver mode: tense or relaxed (paper Table I), any [modes.NAME] of the scenario, "
    "both (tense and relaxed) or all (every mode of the scenario).",
)
@click.option(
    "--scenario",
    "scenario_path",
    type=click.Path(path_type=Path),
    default=None,
    help="Scenario TOML (default: the bundled scenarios/overtake.toml).",
)
@click.option(
    "--reference-csv",
    type=click.Path(path_type=Path),
    default=None,
    help="Recorded reference trace, CSV columns time_s, speed_mps, lateral_m "
    "(overrides the scenario's). The run starts at reference time timing.sim_start_s "
    "(13 s by default: the first 13 s of the file are skipped; the metrics start after "
    "timing.settle_s more).",
)
@click.option(
    "--dt",
    "dt_s",
    type=float,
    default=None,
    help="Physics step [s] (overrides the scenario's simulation.dt_s; default 0.005).",
)
@click.option(
    "--out",
    "out_dir",
    type=OUT_DIR,
    default=None,
    help="Folder for overtake.h5, the figures (PNG) and table3.md.",
)
@click.option(
    "--json",
    "as_json",
    is_flag=True,
    help="Print per-run metrics as JSON (units in key names) on stdout.",
)
@click.option(
    "--workers",
    type=click.IntRange(min=1),
    default=None,
    help="Processes for the runs (default: one per core for 3+ runs; with the compiled engine "
    "one process up to 16 runs, as a compiled run is shorter than starting a pool).",
)
@click.option("--quiet", is_flag=True, help="No progress lines on stderr.")
def main(
    cond: str,
    mode: str,
    scenario_path: Path | None,
    reference_csv: Path | None,
    dt_s: float | None,
    out_dir: Path | None,
    as_json: bool,
    workers: int | None,
    quiet: bool,
) -> None:
    """Simulate driver and ADS sharing the wheel during an overtaking manoeuvre."""
    sc = load_scenario(scenario_path)
    if reference_csv is not None:
        sc = dataclasses.replace(sc, reference_csv=str(reference_csv))
    if dt_s is not None:
        sc = dataclasses.replace(sc, simulation=dataclasses.replace(sc.simulation, dt_s=dt_s))
    conds = [*STUDY_CONDITIONS, "ads_only"] if cond == "all" else [cond]
    pairs = plan_runs(conds, resolve_modes(mode, sc), sc.modes)
    if not pairs:
        raise InputError("nothing to run")
    check_run_memory(sc, len(pairs))  # before anything large is allocated
    check_scenario(sc)  # the reference and the ADS plug-in, before any work
    models = Models(sc)  # checks dt against the model's stability bound
    folder = output_folder(out_dir) if out_dir is not None else contextlib.nullcontext()
    with folder as out, sigterm_as_interrupt():
        results = _run(sc, pairs, models, out, workers, quiet)
        written = write_study(results, out, figures=True) if out is not None else []
    if as_json:
        from humads_pin.analysis.report import table3_spearman

        summary = {"runs": [run_summary(r) for r in results], "files": [str(p) for p in written]}
        rho = table3_spearman(results)
        if rho is not None:  # only with the paper's 8 columns on the paper's scenario
            summary["table3_spearman_rho"] = rho
        click.echo(dump_json(summary))
    else:
        from humads_pin.analysis.report import lateral_error_markdown

        click.echo(lateral_error_markdown(results))
        for p in written:
            click.echo(f"wrote {p}")
    flush_std()


def _run(sc, pairs, models, out: Path | None, workers: int | None, quiet: bool) -> list[RunResult]:
    completed: list[RunResult] = []
    try:
        return run_study(
            sc, pairs, progress=not quiet, models=models, workers=workers, completed=completed
        )
    except KeyboardInterrupt:
        # Ctrl-C or SIGTERM: keep what was computed; the finished runs go to the result file,
        # marked incomplete.
        if out is not None and completed:
            write_study(completed, out, figures=False, complete=False)
            click.echo(
                f"interrupted: {len(completed)} of {len(pairs)} runs saved to "
                f"{out / 'overtake.h5'}",
                err=True,
            )
        raise


if __name__ == "__main__":
    run(main, fast_exit=True)
