"""``humads``: one console command whose subcommands are the package's entry points.

The ``python -m humads_pin.validate_impedance | overtake | sweep`` forms keep working; they are
the same click commands. Errors are one line on stderr with exit code 2 (cli_util.run).
"""

from __future__ import annotations

from pathlib import Path

import click

from humads_pin.cli.common import OUT_DIR, HumadsCommand, HumadsGroup, run
from humads_pin.cli.overtake import main as overtake_cmd
from humads_pin.cli.population import main as population_cmd
from humads_pin.cli.scenarios import run_cmd, scenarios_cmd
from humads_pin.cli.sweep import main as sweep_cmd
from humads_pin.cli.validate_impedance import main as validate_cmd
from humads_pin.core.resources import VERSION as __version__


@click.group(name="humads", cls=HumadsGroup, invoke_without_command=True)
@click.version_option(__version__, prog_name="humads")
@click.pass_context
def group(ctx: click.Context) -> None:
    """HuMADS on Pinocchio: a driver's arms on a steering wheel sharing control with an ADS."""
    if ctx.invoked_subcommand is None:
        click.echo(ctx.get_help())


@click.command(name="report", cls=HumadsCommand)
@click.argument("study", metavar="OVERTAKE.h5", type=click.Path(path_type=Path))
@click.option(
    "--out",
    "out_dir",
    type=OUT_DIR,
    default=None,
    help="Folder for table3.md and the figures (PNG) [default: the study file's folder].",
)
@click.option("--no-figures", is_flag=True, help="Write table3.md only.")
def report_cmd(study: Path, out_dir: Path | None, no_figures: bool) -> None:
    """Redraw the figures, Table III and the peak table from an overtake.h5 (or its folder),
    without simulating."""
    from humads_pin.analysis.report import lateral_error_markdown, write_report
    from humads_pin.store.outdir import output_folder
    from humads_pin.store.study import load_study

    runs = load_study(study)  # every signal read and checked before any output
    base = study if study.is_dir() else study.parent
    with output_folder(out_dir if out_dir is not None else base) as out:
        written = write_report(runs, out, figures=not no_figures)
    click.echo(lateral_error_markdown(runs))
    for p in written:
        click.echo(f"wrote {p}")


@click.command(name="urdf", cls=HumadsCommand)
@click.option(
    "--out",
    "out_dir",
    type=OUT_DIR,
    required=True,
    help="Folder for driver_wheel.urdf and arms_validation.urdf (in a checkout, --out urdf "
    "regenerates the committed files).",
)
def urdf_cmd(out_dir: Path) -> None:
    """Generate the URDFs from the anthropometry in humads_pin/blocks/body.py."""
    from humads_pin.blocks.body import write_urdfs
    from humads_pin.store.outdir import output_folder

    with output_folder(out_dir) as out:
        for p in write_urdfs(out):
            click.echo(f"wrote {p}")


# The listing's one-line summaries (click would cut "Fit eq. 8 ..." at its first full stop).
_SUMMARIES = {
    validate_cmd: "Fit the arm impedance (eq. 8) vs Pick & Cole.",
    overtake_cmd: "Run the overtaking study (sections IV-V).",
    sweep_cmd: "Sweep parameters on Dask, resumably.",
    population_cmd: "Run a sampled driver population (percentiles, sensitivity).",
    report_cmd: "Redraw figures and tables from overtake.h5.",
    urdf_cmd: "Generate the URDFs from the anthropometry.",
    scenarios_cmd: "List the bundled scenarios.",
    run_cmd: "Run one scenario, scored pass/fail.",
}
for _cmd, _summary in _SUMMARIES.items():
    _cmd.short_help = _summary
    group.add_command(_cmd)


def main() -> None:
    """The ``humads`` console script."""
    run(group, fast_exit=True)


if __name__ == "__main__":
    main()
