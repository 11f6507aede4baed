"""``humads overtake`` / ``python -m humads_pin.overtake``: the study of sections IV-V."""

from __future__ import annotations

from pathlib import Path

import click

from humads_pin.analysis.report import lateral_error_markdown
from humads_pin.cli.common import OUT_DIR, HumadsCommand, dump_json, run, sigterm_as_interrupt
from humads_pin.core.forked import flush_std
from humads_pin.experiments.study import overtake
from humads_pin.scenario.conditions import CONDITIONS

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
    with sigterm_as_interrupt():  # `kill` stops like Ctrl-C: the finished runs are saved
        res = overtake(
            cond,
            mode,
            scenario=scenario_path,
            reference_csv=reference_csv,
            dt_s=dt_s,
            out=out_dir,
            workers=workers,
            progress=not quiet,
        )
    if as_json:
        click.echo(dump_json(res.summary()))
    else:
        click.echo(lateral_error_markdown(res.runs))
        for p in res.files:
            click.echo(f"wrote {p}")
    flush_std()


if __name__ == "__main__":
    run(main, fast_exit=True)
