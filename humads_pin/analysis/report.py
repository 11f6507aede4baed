"""Tables of the overtaking study: Table III and the peak lateral errors, beside the paper's
(Markdown text; store/report.py writes them to files with the figures)."""

from __future__ import annotations

import math
from collections.abc import Sequence

from humads_pin.analysis.metrics import (
    NOT_PAPER_SCENARIO,
    PAPER_PEAK_LATERAL_ERROR_M,
    PAPER_TABLE3,
    PAPER_TABLE3_RANKS,
    TABLE3_ROWS,
    descending_ranks,
    uses_paper_scenario,
)
from humads_pin.scenario.conditions import CONDITIONS, STUDY_CONDITIONS
from humads_pin.sim.result import RunResult

MODES = ("tense", "relaxed")


def _cell(v: float) -> str:
    return "n/a" if not math.isfinite(v) else (f"{v:.1f}" if abs(v) < 100 else f"{v:.0f}")


def table3_spearman(runs: Sequence[RunResult]) -> dict[str, float] | None:
    """Spearman's rho of each Table III row against the paper's printed ranks.

    Defined only when the study uses the paper's scenario and all 8 of the paper's columns were
    run (else None). Our values are ranked descending like the paper's parentheses, so rho = +1
    is the paper's ordering, -1 its reverse (scipy.stats.spearmanr, ties as average ranks). A row
    whose values are all equal has no rank order: rho is NaN.

    Args:
        runs: The study's runs.

    Returns:
        Metric key -> rho (dimensionless), for every row of ``TABLE3_ROWS``, or None.
    """
    from scipy.stats import spearmanr  # ~1.3 s to import: only here

    by = {(r.condition, r.mode): r for r in runs}
    cols = [(c, m) for c in STUDY_CONDITIONS for m in MODES]
    if not all(c in by for c in cols) or not uses_paper_scenario(runs):
        return None
    out: dict[str, float] = {}
    for key, *_ in TABLE3_ROWS:
        ours = [-float(by[c].metrics[key]) for c in cols]  # rank 1 = largest, as printed
        if len(set(ours)) < 2 or not all(math.isfinite(v) for v in ours):
            out[key] = math.nan
            continue
        out[key] = float(spearmanr(ours, PAPER_TABLE3_RANKS[key]).statistic)
    return out


def table3_markdown(runs: Sequence[RunResult]) -> str:
    """Table III: ours (rank) over the paper's (rank), for the columns that were run; the paper's
    values only when the study uses the paper's scenario (metrics.uses_paper_scenario)."""
    by = {(r.condition, r.mode): r for r in runs}
    cols = [(c, m) for c in STUDY_CONDITIONS for m in MODES if (c, m) in by]
    if not cols:
        return (
            "No driver-on-wheel runs: Table III needs at least one of "
            f"{', '.join(STUDY_CONDITIONS)}.\n"
        )
    show_paper = uses_paper_scenario(runs)
    head = (
        "| joint | indicator | " + " | ".join(f"{CONDITIONS[c].label} {m}" for c, m in cols) + " |"
    )
    intro = (
        "Control workload over the 20 s analysis window. Each cell: **humads-pin** (rank) / "
        "paper (rank); ranks descending within the columns shown."
        if show_paper
        else "Control workload over the analysis window. Each cell: **humads-pin** (rank); ranks "
        "descending within the columns shown. " + NOT_PAPER_SCENARIO
    )
    rho = table3_spearman(runs)
    if rho is not None:
        intro += (
            " Last column: Spearman's rho of the row's values against the paper's printed "
            "ranks (+1: the paper's ordering)."
        )
        head += " rho vs paper ranks |"
    lines = [intro, "", head, "|" + "---|" * (len(cols) + 2 + (rho is not None))]
    for key, joint, label, unit in TABLE3_ROWS:
        ours = [float(by[c].metrics[key]) for c in cols]
        ro = descending_ranks(ours)
        if show_paper:
            paper = [float(PAPER_TABLE3[key][c]) for c in cols]
            # The paper's printed ranks when all its columns are shown, else recomputed.
            rp = list(PAPER_TABLE3_RANKS[key]) if len(cols) == 8 else descending_ranks(paper)
            cells = [
                f"**{_cell(o)}** ({a}) / {_cell(p)} ({b})"
                for o, a, p, b in zip(ours, ro, paper, rp, strict=True)
            ]
        else:
            cells = [f"**{_cell(o)}** ({a})" for o, a in zip(ours, ro, strict=True)]
        if rho is not None:
            cells.append("n/a" if not math.isfinite(rho[key]) else f"{rho[key]:+.2f}")
        lines.append(f"| {joint} | {label} [{unit}] | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def lateral_error_markdown(runs: Sequence[RunResult]) -> str:
    """The peak table; its "paper" column only for the paper's scenario (else a note why not)."""
    show_paper = uses_paper_scenario(runs)
    paper_head = " paper [m] |" if show_paper else ""
    lines = [
        "| condition | mode | peak lateral error, humads-pin [m] |"
        + paper_head
        + " peak T_ADS [N m] | ADS saturated | peak T_hm [N m] | peak right-hand force [N] |",
        "|---|---|---|" + ("---|" if show_paper else "") + "---|---|---|---|",
    ]
    for r in runs:
        key = (r.condition, "-" if r.mode == "hands_off" else r.mode)
        paper = PAPER_PEAK_LATERAL_ERROR_M.get(key)
        m = r.metrics
        paper_cell = f" {'-' if paper is None else f'{paper:.2f}'} |" if show_paper else ""
        lines.append(
            f"| {CONDITIONS[r.condition].label} | {r.mode} | {m['peak_lateral_error_m']:.3f} |"
            + paper_cell
            + f" {m['peak_ads_torque_nm']:.2f} | "
            f"{'yes' if m['ads_saturated'] else 'no'} | {m['peak_driver_torque_nm']:.2f} | "
            f"{m['peak_right_hand_force_n']:.1f} |"
        )
    if not show_paper:
        lines += ["", NOT_PAPER_SCENARIO]
    return "\n".join(lines) + "\n"
