"""``humads validate-impedance`` / ``python -m humads_pin.validate_impedance`` (section III)."""

from __future__ import annotations

from pathlib import Path

import click

from humads_pin.blocks.controller import DRIVER_MODES
from humads_pin.blocks.plant import DEFAULT_DT_S
from humads_pin.cli.common import OUT_DIR, HumadsCommand, dump_json, run, sigterm_as_interrupt
from humads_pin.experiments.impedance import table, validate_impedance

MODE_CHOICES = (*DRIVER_MODES, "both")


@click.command(name="validate-impedance", cls=HumadsCommand)
@click.option(
    "--mode",
    type=click.Choice(MODE_CHOICES),
    default="both",
    show_default=True,
    help="Driver mode(s) to validate (paper Table I gains).",
)
@click.option(
    "--dt", "dt_s", type=float, default=DEFAULT_DT_S, show_default=True, help="Physics step [s]."
)
@click.option(
    "--out",
    "out_dir",
    type=OUT_DIR,
    default=None,
    help="Folder for impedance_validation.h5 (time series, parameters) and .png.",
)
@click.option("--json", "as_json", is_flag=True, help="Print a machine-readable summary.")
@click.option(
    "--spec",
    "spec_path",
    type=click.Path(path_type=Path),
    default=None,
    help="Reference/disturbance TOML (default: scenarios/impedance_validation.toml).",
)
def main(
    mode: str, dt_s: float, out_dir: Path | None, as_json: bool, spec_path: Path | None
) -> None:
    """Fit eq. 8 (J_hm, B_hm, K_hm) to the simulated arms and compare with Pick & Cole."""
    # `kill` (SIGTERM) stops like Ctrl-C: exit 130, and a folder left empty is removed.
    with sigterm_as_interrupt():
        results, written = validate_impedance(mode, dt_s, out_dir, spec_path)
    if as_json:
        click.echo(
            dump_json(
                {
                    "modes": {r.mode: r.summary() for r in results},
                    "files": [str(p) for p in written],
                }
            )
        )
    else:
        click.echo(table(results))
        for p in written:
            click.echo(f"wrote {p}")


if __name__ == "__main__":
    run(main, fast_exit=True)
