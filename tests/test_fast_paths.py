"""A population's results through the fast paths equal the slow ones: the closed loop compiled
end to end (sim/compiled_loop.py) against the block-by-block loop (sim/loop.py OuterLoop), over
a sampled population's runs (scaled bodies, sampled impedance and delays) and its percentile
table (experiments/population.py)."""

from __future__ import annotations

import re
from types import SimpleNamespace

import pytest

from humads_pin.core.resources import data_dir
from humads_pin.experiments.population import (
    load_population_spec,
    percentile_table,
    plan_population,
)
from humads_pin.experiments.run import run_one
from humads_pin.scenario.scenario import load_scenario
from humads_pin.sim import loop

SPEC = """
scenario = "short.toml"
conditions = ["conflict1"]
modes = ["tense"]
female_fraction = 0.5
[sample]
method = "lhs"
n = 3
seed = 5
[body.male]
stature_m = { dist = "normal", mean = 1.756, sd = 0.069, low = 1.52, high = 2.00 }
mass_kg = { dist = "lognormal", mean = 85.5, sd = 14.2, low = 50.0, high = 150.0 }
stature_mass_correlation = 0.5
[body.female]
stature_m = { dist = "normal", mean = 1.629, sd = 0.064, low = 1.41, high = 1.85 }
mass_kg = { dist = "lognormal", mean = 67.8, sd = 11.4, low = 40.0, high = 120.0 }
stature_mass_correlation = 0.5
[parameters]
impedance_scale = { dist = "lognormal", mean = 1.0, sd = 0.3, low = 0.4, high = 2.5 }
"driver.steering_delay_s" = { dist = "uniform", low = 0.05, high = 0.2 }
"""


def test_population_percentiles_equal_with_and_without_the_compiled_loop(tmp_path, monkeypatch):
    text = (data_dir("scenarios") / "overtake.toml").read_text()
    # The lane change's start and the ADS's conflict within 6 s: the paths, not the run's
    # length, are under test.
    (tmp_path / "short.toml").write_text(re.sub(r"analysis_s = [0-9.]+", "analysis_s = 4.0", text))
    (tmp_path / "pop.toml").write_text(SPEC)
    spec = load_population_spec(tmp_path / "pop.toml")
    runs = plan_population(spec, load_scenario(spec.scenario_path))
    assert len(runs) == 3 and len({r.scenario.body for r in runs}) == 3  # three bodies

    def records():
        out = {}
        for r in runs:
            res = run_one(r.scenario, r.condition, r.mode)
            out[r.run_id] = SimpleNamespace(ok=True, metrics=res.metrics, loop=res.blocks["loop"])
        return out

    fast = records()
    assert all("compiled end to end" in rec.loop for rec in fast.values())
    monkeypatch.setattr(loop, "compiled_plan", lambda b: "compiled loop off (test)")
    slow = records()
    assert all("OuterLoop" in rec.loop for rec in slow.values())
    for rid in fast:
        mf, ms = fast[rid].metrics, slow[rid].metrics
        assert mf.keys() == ms.keys()
        for k, v in ms.items():
            assert mf[k] == pytest.approx(v, rel=1e-9, abs=1e-9, nan_ok=True), (rid, k)
    a, b = percentile_table(runs, fast), percentile_table(runs, slow)
    assert len(a) == len(b) > 20
    for ra, rb in zip(a, b, strict=True):
        assert ra.keys() == rb.keys()
        for k, v in rb.items():
            if isinstance(v, float):
                assert ra[k] == pytest.approx(v, rel=1e-9, abs=1e-9), (rb["metric"], k)
            else:
                assert ra[k] == v
