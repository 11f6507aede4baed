"""Closed loop: determinism, settling, hands-off physics."""

from __future__ import annotations

import numpy as np
import pytest

from humads_pin.analysis.metrics import compute_metrics
from humads_pin.blocks.controller import TENSE
from humads_pin.scenario.conditions import CONDITIONS
from humads_pin.sim.loop import simulate


def test_deterministic(default_scenario, study):
    again = simulate(default_scenario, CONDITIONS["conflict2"], TENSE)
    assert compute_metrics(again) == study[("conflict2", "tense")].metrics


def test_settled_before_the_analysis_window(study):
    """The 2 s settling window exists for start-up transients; ours start settled."""
    for r in study.values():
        s = r.signals
        early = s["time"] < r.scenario.timing.settle_s
        assert np.abs(s["y"][early] - s["y_ref"][early]).max() < 0.01
        assert np.abs(s["steering_angle"][early]).max() < 0.01


def test_hands_off_wheel_balances_ads_against_column(study):
    """Hands off: in quasi-steady state T_ADS balances the column, so the wheel angle is
    K_GADS / (K_GADS + K_sw) of the ADS reference while the actuator is unsaturated."""
    r = study[("ads_only", "hands_off")]
    s, sc = r.signals, r.scenario
    k_ads, k_sw = sc.ads.gain_nm_per_rad, sc.column.stiffness_nm_per_rad
    # Pick the instant of the largest reference (slowly varying there).
    i = int(np.argmax(np.abs(s["steering_ref_ads"])))
    ratio = s["steering_angle"][i] / s["steering_ref_ads"][i]
    assert ratio == pytest.approx(k_ads / (k_ads + k_sw), rel=0.05)
    assert np.abs(s["driver_torque"]).max() == 0.0


def test_torque_balance_of_the_wheel(study):
    """Wheel equation: J dd(delta) = T_hm + T_ADS + T_column, from logged signals."""
    r = study[("conflict1", "tense")]
    s = r.signals
    dt = r.dt_s
    from humads_pin.blocks.plant import ArmWheelPlant, load_model

    j = ArmWheelPlant(load_model()).wheel_inertia_kgm2
    acc = np.diff(s["steering_angle"], 2) / dt**2  # central difference at samples 1..n-2
    # Semi-implicit Euler: delta[k+1] - 2 delta[k] + delta[k-1] = dt^2 acc[k] with the torques
    # of step k, so compare with the torques at the middle sample.
    total = (s["driver_torque"] + s["ads_torque"] + s["column_torque"])[1:-1]
    # The torques nearly cancel (the wheel is light): compare with the size of the terms.
    # The implicit grip damping acts on v+ rather than v, hence a small, not a zero, residual.
    scale = np.abs(s["driver_torque"]).max()
    assert np.abs(j * acc - total).max() < 0.01 * scale


def test_conflict1_ads_steers_back_to_its_lane(study):
    """Conflict-I: the ADS wants its starting lane. The tense driver gets the car out of it, and
    whenever the car is well left the ADS torque pushes the wheel right; the weak relaxed driver
    loses and the car never leaves its lane."""
    s = study[("conflict1", "tense")].signals
    left = s["y"] - s["y"][0] > 0.5
    assert left.any()
    assert (s["ads_torque"][left] < 0).mean() > 0.9
    s = study[("conflict1", "relaxed")].signals
    assert np.abs(s["y"] - s["y"][0]).max() < 0.2


def test_ads_off_logs_no_ads_reference(study):
    s = study[("mc", "tense")].signals
    assert np.isnan(s["steering_ref_ads"]).all()
    assert (s["ads_torque"] == 0).all()


def test_wall_time_leaves_out_compiling_the_loop(default_scenario, monkeypatch):
    """A run's ``wall_time_s`` (and its real-time factor) is the loop's, not numba's first
    compile of it (a cold cache made a 0.05 s run report 74 s, 0.3x real time)."""
    import dataclasses
    import time

    from humads_pin.sim import compiled_loop
    from humads_pin.sim import loop as loop_module

    clock = [0.0]

    class _Time:
        @staticmethod
        def perf_counter() -> float:
            return time.perf_counter() + clock[0]

    real_dummy = compiled_loop._dummy_run

    def slow_compile() -> None:  # a compile that "takes" 1000 s of the loop's clock
        real_dummy()
        clock[0] += 1000.0

    monkeypatch.setattr(loop_module, "time", _Time)
    monkeypatch.setattr(compiled_loop, "_WARM", False)
    monkeypatch.setattr(compiled_loop, "_dummy_run", slow_compile)
    sc = dataclasses.replace(
        default_scenario,
        timing=dataclasses.replace(default_scenario.timing, settle_s=0.05, analysis_s=0.1),
    )
    r = simulate(sc, CONDITIONS["conflict1"], TENSE)
    assert "compiled end to end" in r.blocks["loop"]
    assert clock[0] == 1000.0  # the compile ran
    assert r.wall_time_s < 1000.0
