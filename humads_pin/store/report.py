"""The overtaking study's report on disk: table3.md (analysis/report.py's tables) and the
figures (plots/study.py), written after the study's HDF5 file so plotting never loses runs."""

from __future__ import annotations

import functools
from collections.abc import Iterable
from pathlib import Path

from humads_pin.analysis.report import lateral_error_markdown, table3_markdown
from humads_pin.core.figures import pyplot
from humads_pin.core.files import atomic_path, remove_temporaries
from humads_pin.core.forked import default_processes, run_split
from humads_pin.plots.study import FIGURES
from humads_pin.sim.result import RunResult
from humads_pin.store.hdf5 import save_figure

#: The report's tables.
TABLES_FILE = "table3.md"


def report_markdown(runs: list[RunResult]) -> str:
    """table3.md: the peak values and Table III, beside the paper's."""
    return (
        "# Overtaking study: humads-pin vs paper\n\n## Peak values\n\n"
        + lateral_error_markdown(runs)
        + "\n## Table III\n\n"
        + table3_markdown(runs)
    )


def write_report(runs: list[RunResult], out: Path, figures: bool = True) -> list[Path]:
    """table3.md and the figures of a study (after its HDF5 file, so plots never lose runs)."""
    md = out / TABLES_FILE
    with atomic_path(md) as tmp:
        tmp.write_text(report_markdown(runs))
    written = [md]
    if figures:
        plt = pyplot()  # imported here once, inherited by the forks

        def draw(names: Iterable[str]) -> None:
            for name in names:
                fig = FIGURES[name](runs)
                save_figure(fig, out / name)
                plt.close(fig)

        # Each figure takes 0.3-0.8 s (9 runs of 4400 samples): two per process at least.
        names = list(FIGURES)
        run_split(
            names,
            draw,
            default_processes(len(names), min_per_process=2),
            functools.partial(remove_temporaries, out),
        )
        written += [out / name for name in names]
    return written
