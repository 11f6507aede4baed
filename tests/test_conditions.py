"""Condition registry."""

from __future__ import annotations

import pytest

from humads_pin.core.errors import InputError
from humads_pin.scenario.conditions import CONDITIONS, STUDY_CONDITIONS, condition
from humads_pin.scenario.scenario import Scenario


def test_registry_matches_the_paper():
    assert STUDY_CONDITIONS == ("mc", "no_conflict", "conflict1", "conflict2")
    assert not CONDITIONS["mc"].ads_active
    assert CONDITIONS["conflict1"].ads_keeps_lane
    assert not CONDITIONS["ads_only"].driver_on_wheel
    sc = Scenario()
    assert CONDITIONS["no_conflict"].ads_reasoning(sc) == sc.driver
    c2 = CONDITIONS["conflict2"].ads_reasoning(sc)
    assert (c2.steering_gain_rad_per_m, c2.steering_delay_s) == (1.5, 0.05)


def test_unknown_condition():
    with pytest.raises(InputError, match="allowed values are mc, no_conflict"):
        condition("conflict3")
