"""Workload indicators on hand-made signals with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from humads_pin.analysis.metrics import compute_metrics, descending_ranks
from humads_pin.scenario.scenario import Scenario
from humads_pin.sim.diagram import SIGNALS
from humads_pin.sim.result import RunResult


def _fake_run(dt=1e-3):
    sc = Scenario()
    n = round(sc.timing.duration_s / dt) + 1
    t = np.arange(n) * dt
    sig = {
        k: np.zeros((n, 3) if k.endswith("_world") else (n, 8) if k.startswith("joint_") else n)
        for k in SIGNALS
    }
    sig["time"] = t
    names = (
        "l_shoulder_flexion",
        "l_shoulder_abduction",
        "l_shoulder_rotation",
        "l_elbow_flexion",
        "r_shoulder_flexion",
        "r_shoulder_abduction",
        "r_shoulder_rotation",
        "r_elbow_flexion",
    )
    nominal = np.full(8, 7.0)
    # Shoulder: nominal + 2 sin(2 pi t / 5) -> |tau - nom| integrates to 2 * (2/pi) * T.
    sig["joint_torque"][:, 4] = 7.0 + 2.0 * np.sin(2 * math.pi * t / 5.0)
    sig["joint_torque"][:, 7] = 7.0
    sig["y"] = 0.1 * np.sin(t)
    sig["ads_torque"] = np.clip(10 * np.sin(t), -5, 5)
    sig["right_hand_force_world"][:, 2] = 3.0
    sig["right_hand_force_world"][100, :] = (3.0, 4.0, 0.0)  # inside the settle window
    return RunResult("mc", "tense", sc, names, nominal, sig, dt, t[-1], 1.0)


def test_indicators_match_closed_forms():
    r = _fake_run()
    mt = compute_metrics(r)
    T = 20.0  # analysis window, starting at 2 s
    assert mt["right_shoulder_actuation_effort_nms"] == pytest.approx(7.0 * T, rel=1e-3)
    assert mt["right_shoulder_control_stress_nm"] == pytest.approx(2.0, rel=1e-6)
    assert mt["right_shoulder_control_load_nms"] == pytest.approx(2.0 * 2 / math.pi * T, rel=1e-3)
    assert mt["right_elbow_control_load_nms"] == pytest.approx(0.0)
    assert mt["peak_lateral_error_m"] == pytest.approx(0.1, rel=1e-4)
    assert mt["ads_saturated"] and mt["peak_ads_torque_nm"] == 5.0
    # |10 sin t| >= 5 where |sin t| >= 1/2: counted independently of the limit logic.
    t = r.signals["time"]
    w = t >= 2.0
    assert mt["ads_saturated_time_s"] == pytest.approx(
        1e-3 * np.count_nonzero(np.abs(np.sin(t[w])) >= 0.5), abs=2e-3
    )
    # The 5 N spike at t = 0.1 s is in the settling window and must not count.
    assert mt["peak_right_hand_force_n"] == pytest.approx(3.0)


def test_ranks():
    assert descending_ranks([3.0, 1.0, 2.0]) == [1, 3, 2]
