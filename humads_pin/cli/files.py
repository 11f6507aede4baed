"""``humads report`` (redraw a study from its file) and ``humads urdf`` (write the URDFs)."""

from __future__ import annotations

from pathlib import Path

import click

from humads_pin.analysis.report import lateral_error_markdown
from humads_pin.cli.common import OUT_DIR, HumadsCommand
from humads_pin.experiments.files import report_study, write_body_urdfs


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
    runs, written = report_study(study, out_dir, figures=not no_figures)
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
    for p in write_body_urdfs(out_dir):
        click.echo(f"wrote {p}")
