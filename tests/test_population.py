"""Driver populations: sampled distributions (moments, correlation, truncation), spec checks,
and an end-to-end run with resume and percentile bands."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from humads_pin.core.errors import InputError
from humads_pin.experiments.population import (
    BANDS_FIGURE,
    PERCENTILES_CSV,
    SENSITIVITY_CSV,
    SUMMARY_MD,
    Distribution,
    load_population_spec,
    plan_population,
    run_population,
    sample_drivers,
    scenario_values,
)
from humads_pin.scenario.sweep_spec import canonical_hash, run_identity

BODY = """
[body.male]
stature_m = {{ dist = "normal", mean = 1.756, sd = 0.069 {trunc} }}
mass_kg = {{ dist = "lognormal", mean = 85.5, sd = 14.2 }}
stature_mass_correlation = {rho}
[body.female]
stature_m = {{ dist = "normal", mean = 1.629, sd = 0.064 }}
mass_kg = {{ dist = "lognormal", mean = 67.8, sd = 11.4, low = 40.0, high = 120.0 }}
stature_mass_correlation = {rho}
"""


def _spec(tmp_path: Path, n=2000, method="random", rho=0.5, trunc="", extra="", top="") -> Path:
    p = tmp_path / "pop.toml"
    p.write_text(
        f'conditions = ["no_conflict"]\nmodes = ["tense"]\nfemale_fraction = 0.3\n{top}\n'
        f'[sample]\nmethod = "{method}"\nn = {n}\nseed = 4\n'
        + BODY.format(trunc=trunc, rho=rho)
        + extra
    )
    return p


def test_sampled_moments_correlation_and_sex_share(tmp_path):
    spec = load_population_spec(_spec(tmp_path, n=4000))
    d = sample_drivers(spec)
    men = [x for x in d if x["body.sex"] == "male"]
    women = [x for x in d if x["body.sex"] == "female"]
    assert len(women) / len(d) == pytest.approx(0.3, abs=0.03)
    st = np.array([x["body.stature_m"] for x in men])
    ms = np.array([x["body.mass_kg"] for x in men])
    assert st.mean() == pytest.approx(1.756, abs=0.005) and st.std() == pytest.approx(
        0.069, rel=0.06
    )
    # lognormal parametrised by the variable's own mean and SD
    assert ms.mean() == pytest.approx(85.5, rel=0.02) and ms.std() == pytest.approx(14.2, rel=0.08)
    # Gaussian copula: the normal scores of stature and log-mass correlate by rho
    r = np.corrcoef(st, np.log(ms))[0, 1]
    assert r == pytest.approx(0.5, abs=0.06)
    wm = np.array([x["body.mass_kg"] for x in women])
    assert wm.min() >= 40.0 and wm.max() <= 120.0


def test_lhs_is_stratified_and_seeded(tmp_path):
    spec = load_population_spec(_spec(tmp_path, n=20, method="lhs", rho=0.0))
    a, b = sample_drivers(spec), sample_drivers(spec)
    assert a == b
    # One point per 1/n stratum of the sex coordinate: exactly 0.3 n women.
    assert sum(x["body.sex"] == "female" for x in a) == 6


def test_truncated_normal_matches_its_closed_form():
    from scipy.stats import truncnorm

    d = Distribution("truncnormal", mean=1.0, sd=0.5, low=0.8, high=2.0)
    u = (np.arange(20000) + 0.5) / 20000
    x = d.ppf(u)
    a, b = (0.8 - 1.0) / 0.5, (2.0 - 1.0) / 0.5
    assert x.min() >= 0.8 and x.max() <= 2.0
    assert x.mean() == pytest.approx(truncnorm(a, b, loc=1.0, scale=0.5).mean(), rel=1e-3)


def test_impedance_scale_keeps_the_damping_ratio(tmp_path, default_scenario):
    extra = (
        '[parameters]\nimpedance_scale = { dist = "uniform", low = 0.5, high = 2.0 }\n'
        '"driver.steering_delay_s" = { dist = "uniform", low = 0.05, high = 0.2 }\n'
    )
    spec = load_population_spec(_spec(tmp_path, n=5, extra=extra))
    base = default_scenario
    g = base.modes["tense"]
    for drv in sample_drivers(spec):
        s = drv["impedance_scale"]
        v = scenario_values(drv, base, ["tense"])
        assert v["modes.tense.kp_per_s2"] == pytest.approx(g.kp_per_s2 * s)
        # zeta = K_D / (2 sqrt(K_P)) unchanged
        assert v["modes.tense.kd_per_s"] / math.sqrt(v["modes.tense.kp_per_s2"]) == pytest.approx(
            g.kd_per_s / math.sqrt(g.kp_per_s2)
        )
        assert 0.05 <= drv["driver.steering_delay_s"] <= 0.2
    runs = plan_population(spec, base)
    assert len(runs) == 5 and all(r.scenario is not None for r in runs)


@pytest.mark.parametrize(
    ("kw", "fragment"),
    [
        ({"top": "bogus = 1"}, "unknown key 'bogus'"),
        ({"trunc": ", low = 1.3, high = 1.9"}, "body.male.stature_m: body.stature_m=1.3"),
        ({"extra": '[parameters]\n"ads.nope" = { dist = "normal", mean = 1, sd = 1 }\n'}, "nope"),
        ({"extra": '[parameters]\nimpedance_scale = { dist = "gamma" }\n'}, "dist='gamma'"),
        (
            {"extra": '[parameters]\nimpedance_scale = { dist = "normal", mean = 1, sd = -1 }\n'},
            "sd=-1",
        ),
        ({"rho": 1.5}, "stature_mass_correlation=1.5"),
    ],
)
def test_bad_population_specs(tmp_path, kw, fragment):
    with pytest.raises(InputError, match=None) as exc:
        load_population_spec(_spec(tmp_path, **kw))
    assert fragment in str(exc.value)


def test_population_runs_resumes_and_writes_bands(tmp_path, scheduler):
    from humads_pin.store.sweep import PARTS_DIR

    # 3.5 s simulated (the overtake's first 3 s analysed) instead of 22: resuming and the bands
    # need runs, not the whole manoeuvre.
    (tmp_path / "short.toml").write_text("[timing]\nsettle_s = 0.5\nanalysis_s = 3.0\n")
    p = _spec(tmp_path, n=4, method="lhs", top='scenario = "short.toml"')
    out = tmp_path / "out"
    first = run_population(p, out, scheduler=scheduler, max_runs=2, progress=False)
    assert first.n_run == 2 and first.n_not_ok == 2
    assert not (out / PERCENTILES_CSV).exists()  # bands only once every run was attempted
    second = run_population(p, out, scheduler=scheduler, progress=False)
    assert second.n_skipped == 2 and second.n_run == 2 and second.n_not_ok == 0
    assert len(list((out / PARTS_DIR).glob("*.h5"))) == 4
    for name in (PERCENTILES_CSV, SENSITIVITY_CSV, SUMMARY_MD, BANDS_FIGURE):
        assert (out / name).stat().st_size > 100, name
    with open(out / PERCENTILES_CSV) as fh:
        rows = list(csv.DictReader(fh))
    force = [r for r in rows if r["metric"] == "peak_right_hand_force_n"]
    assert len(force) == 1 and force[0]["n"] == "4"
    assert float(force[0]["p5"]) <= float(force[0]["p50"]) <= float(force[0]["p95"])


def test_bundled_example_plans_100_runs_and_gains_can_be_sampled(tmp_path, default_scenario):
    from humads_pin.core.resources import data_dir

    spec = load_population_spec(data_dir("scenarios") / "population_example.toml")
    runs = plan_population(spec, default_scenario)
    assert spec.sample.n == 50 and len(runs) == 100
    assert all(r.scenario is not None for r in runs)
    # The planner converts each driver's scenario once for both conditions: the ids are those
    # of run_identity converting each run's scenario itself.
    assert [r.run_id for r in runs] == [
        canonical_hash(run_identity(r.scenario, r.condition, r.mode)) for r in runs
    ]
    extra = '[parameters]\n"modes.tense.kp_per_s2" = { dist = "uniform", low = 150, high = 300 }\n'
    spec = load_population_spec(_spec(tmp_path, n=3, extra=extra))
    for r in plan_population(spec, default_scenario):
        assert 150 <= r.scenario.modes["tense"].kp_per_s2 <= 300


def test_bundled_5k_population_is_the_example_at_10000_runs():
    from humads_pin.core.resources import data_dir

    big = load_population_spec(data_dir("scenarios") / "population_5k.toml")
    ex = load_population_spec(data_dir("scenarios") / "population_example.toml")
    assert big.sample.n * len(big.conditions) * len(big.modes) == 10_000
    assert (big.bodies, big.parameters, big.conditions, big.modes, big.female_fraction) == (
        ex.bodies, ex.parameters, ex.conditions, ex.modes, ex.female_fraction,
    )  # fmt: skip
