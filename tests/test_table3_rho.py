"""Table III agreement as a number: Spearman's rho of each row against the paper's printed ranks."""

from __future__ import annotations

import dataclasses
import math

from humads_pin.analysis.metrics import PAPER_TABLE3_RANKS, TABLE3_ROWS
from humads_pin.analysis.report import MODES, table3_markdown, table3_spearman

COLS = [(c, m) for c in ("mc", "no_conflict", "conflict1", "conflict2") for m in MODES]


def _with_metrics(study, value_of_rank):
    """The study's 8 driver runs with every Table III metric replaced by f(printed rank)."""
    runs = []
    for i, col in enumerate(COLS):
        r = study[col]
        m = dict(r.metrics)
        for key, *_ in TABLE3_ROWS:
            m[key] = value_of_rank(PAPER_TABLE3_RANKS[key][i])
        runs.append(dataclasses.replace(r, metrics=m))
    return runs


def test_rho_is_plus_one_for_the_papers_order_and_minus_one_reversed(study):
    # rank 1 = largest value: values 9 - rank reproduce the printed order exactly.
    same = table3_spearman(_with_metrics(study, lambda k: 9.0 - k))
    reverse = table3_spearman(_with_metrics(study, lambda k: float(k)))
    assert same is not None and reverse is not None
    for key, *_ in TABLE3_ROWS:
        assert math.isclose(same[key], 1.0) and math.isclose(reverse[key], -1.0)


def test_rho_per_row_in_table3_md_and_only_with_all_eight_columns(study):
    runs = [study[c] for c in COLS]
    rho = table3_spearman(runs)
    assert rho is not None and set(rho) == {k for k, *_ in TABLE3_ROWS}
    assert all(-1.0 <= v <= 1.0 for v in rho.values())
    text = table3_markdown(runs)
    assert "rho vs paper ranks" in text
    for key, *_ in TABLE3_ROWS:
        assert f"{rho[key]:+.2f} |" in text
    assert table3_spearman(runs[:7]) is None
    assert "rho vs paper ranks" not in table3_markdown(runs[:7])
    sc = runs[0].scenario
    custom = dataclasses.replace(sc, ads=dataclasses.replace(sc.ads, torque_limit_nm=4.0))
    assert table3_spearman([dataclasses.replace(r, scenario=custom) for r in runs]) is None
