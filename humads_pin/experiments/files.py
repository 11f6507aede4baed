"""Work on files without simulating: redraw a study's report, write the bundled URDFs."""

from __future__ import annotations

from pathlib import Path

from humads_pin.blocks.body import write_urdfs
from humads_pin.sim.result import RunResult
from humads_pin.store.outdir import output_folder
from humads_pin.store.report import write_report
from humads_pin.store.study import load_study

__all__ = ["report_study", "write_body_urdfs"]


def report_study(
    path: str | Path, out: str | Path | None = None, figures: bool = True
) -> tuple[list[RunResult], list[Path]]:
    """``humads report``: redraw table3.md and the figures from an overtake.h5 (or its
    folder) into ``out`` (default: the file's folder), without simulating. Every signal is
    read and checked before any output. Returns the runs and the files written."""
    runs = load_study(path)
    p = Path(path)
    base = p if p.is_dir() else p.parent
    with output_folder(out if out is not None else base) as folder:
        written = write_report(runs, folder, figures=figures)
    return runs, written


def write_body_urdfs(out: str | Path) -> list[Path]:
    """``humads urdf``: driver_wheel.urdf and arms_validation.urdf (blocks/body.py's
    anthropometry) into the checked, locked folder ``out``."""
    with output_folder(out) as folder:
        return list(write_urdfs(folder))
