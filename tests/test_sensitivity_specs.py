"""Reference lane-change shapes (closed-form peak accelerations) and the bundled sensitivity
sweep specs (they plan the runs docs/validation.md section 6 reports)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from humads_pin.blocks.reference import SyntheticOvertakeParams, synthetic_overtake
from humads_pin.core.errors import InputError
from humads_pin.core.resources import data_dir


@pytest.mark.parametrize(
    ("shape", "peak_per_unit"),
    [("minimum_jerk", 10.0 / math.sqrt(3.0)), ("cosine", math.pi**2 / 2)],
)
def test_lane_change_peak_lateral_acceleration(shape, peak_per_unit):
    """Peak of d2y/dt2 over the left change: A T^-2 times 10/sqrt(3) (minimum jerk) or
    pi^2/2 (cosine)."""
    p = SyntheticOvertakeParams(shape=shape, sample_period_s=0.001)
    tr = synthetic_overtake(p)
    t, y = tr.time_s, tr.lateral_m
    w = (t >= p.left_change_start_s) & (t <= p.left_change_start_s + p.left_change_duration_s)
    acc = np.gradient(np.gradient(y, t), t)[w]
    expected = peak_per_unit * p.lane_offset_m / p.left_change_duration_s**2
    assert np.abs(acc).max() == pytest.approx(expected, rel=2e-3)
    # both blends go from 0 to the full offset and back
    assert y[0] == 0.0 and abs(y[-1]) < 1e-12
    assert y[np.searchsorted(t, p.right_change_start_s)] == pytest.approx(p.lane_offset_m)


def test_default_shape_is_minimum_jerk_and_bad_shape_is_one_line():
    assert SyntheticOvertakeParams().shape == "minimum_jerk"
    with pytest.raises(InputError, match="reference.shape='sine' is invalid"):
        SyntheticOvertakeParams(shape="sine")


@pytest.mark.parametrize(
    ("name", "n_runs"), [("sweep_relaxed_stiffness", 20), ("sweep_reference_shape", 16)]
)
def test_bundled_sensitivity_specs_plan(name, n_runs):
    from humads_pin.scenario.sweep_spec import base_scenario, load_sweep_spec, plan

    spec = load_sweep_spec(data_dir("scenarios") / f"{name}.toml")
    runs = plan(spec, base_scenario(spec))
    assert len(runs) == n_runs and all(r.scenario is not None for r in runs)


def test_stiffer_relaxed_modes_keep_the_damping_ratio():
    """relaxed_stiffness.toml: K_P x s, K_D x sqrt(s): zeta = K_D / (2 sqrt(K_P)) as Table I."""
    from humads_pin.scenario.scenario import load_scenario

    sc = load_scenario(data_dir("scenarios") / "relaxed_stiffness.toml")
    base = sc.modes["relaxed"]
    zeta = base.kd_per_s / (2 * math.sqrt(base.kp_per_s2))
    for name, k_target in (("relaxed_k7p5", 7.5), ("relaxed_k15", 15), ("relaxed_k25", 25)):
        g = sc.modes[name]
        assert g.kd_per_s / (2 * math.sqrt(g.kp_per_s2)) == pytest.approx(zeta, rel=2e-3)
        # rim stiffness K_P J_arm with J_arm = 2.52 / 30 kg m^2 (validation section 1)
        assert g.kp_per_s2 * 2.52 / 30.0 == pytest.approx(k_target, rel=1e-3)
        assert g.kf == 0.0 and g.kgs_n_per_rad == 0.0
