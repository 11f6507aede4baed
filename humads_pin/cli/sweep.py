"""``humads sweep`` / ``python -m humads_pin.sweep SPEC.toml``: parameter sweeps on Dask."""

from __future__ import annotations

from pathlib import Path

import click

from humads_pin.cli.common import (
    OUT_DIR,
    HumadsCommand,
    dask_options,
    dump_json,
    sigterm_as_interrupt,
)
from humads_pin.experiments.sweep import dry_run as plan_listing
from humads_pin.experiments.sweep import run_sweep


@click.command(name="sweep", cls=HumadsCommand)
@click.argument("spec_path", metavar="SPEC.toml", type=click.Path(path_type=Path))
@click.option(
    "--out",
    "out_dir",
    type=OUT_DIR,
    default=None,
    help="Folder for sweep.h5, sweep.csv, plots/ and the per-run journal "
    "sweep.parts/ (default: ./sweep_<spec file name>). Re-running into the same "
    "folder resumes: finished runs are skipped, failed ones retried.",
)
@click.option(
    "--save-signals",
    is_flag=True,
    help="Store each run's time series (every simulation.log_every-th physics step, "
    "units in the 'unit' attributes) in the HDF5 files.",
)
@click.option(
    "--dry-run",
    is_flag=True,
    help="Check the spec and list the planned runs and their state; run nothing.",
)
@click.option("--no-plots", is_flag=True, help="Do not draw plots/<metric>.png.")
@dask_options
def main(
    spec_path: Path,
    out_dir: Path | None,
    workers: int | None,
    scheduler: str | None,
    save_signals: bool,
    max_runs: int | None,
    dry_run: bool,
    no_plots: bool,
    as_json: bool,
    quiet: bool,
) -> None:
    """Sweep scenario parameters over conditions and driver modes (spec: docs/sweeps.md)."""
    out = out_dir if out_dir is not None else Path(f"sweep_{spec_path.stem}")
    if dry_run:
        rows = plan_listing(spec_path, out, save_signals)
        if as_json:
            click.echo(dump_json({"runs": rows}))
        else:
            for row in rows:
                vals = " ".join(
                    f"{k}={v}"
                    for k, v in row.items()
                    if k not in ("run_id", "state", "condition", "mode")
                )
                click.echo(
                    f"{row['run_id'][:12]} {row['state']:8s} {row['condition']:11s} "
                    f"{row['mode']:9s} {vals}"
                )
            click.echo(f"{len(rows)} runs planned, {sum(r['state'] == 'done' for r in rows)} done")
        return
    # `kill` (SIGTERM) stops like Ctrl-C: the combined file is rebuilt from the saved runs.
    with sigterm_as_interrupt():
        res = run_sweep(
            spec_path,
            out,
            workers=workers,
            scheduler=scheduler,
            save_signals=save_signals,
            plots=not no_plots,
            max_runs=max_runs,
            progress=not quiet,
        )
    if as_json:
        click.echo(dump_json(res.summary()))
    else:
        click.echo(
            f"{res.n_planned} runs planned: {res.n_skipped} already done, {res.n_run} run "
            f"now ({res.n_failed} failed), {res.n_not_ok} without a result; "
            f"{res.wall_time_s:.1f} s"
        )
        for p in res.files[:2]:
            click.echo(f"wrote {p}")
        if len(res.files) > 2:
            click.echo(f"wrote {len(res.files) - 2} plots in {res.files[2].parent}")
