"""ADS: the paper's eq. 9 law behind the actuator's limit, and the plug-in checks."""

from __future__ import annotations

import math

import pytest

from humads_pin.blocks.ads.actuator import SteeringActuator
from humads_pin.blocks.ads.paper import AdsParams, PaperAds
from humads_pin.blocks.ads.protocol import AdsObservation, SteeringAssist
from humads_pin.core.errors import InputError, SimulationError


def _obs(delta: float, ref: float, t: float = 1.0) -> AdsObservation:
    return AdsObservation(t, delta, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 11.0, 0.0, ref, lambda _t: 0.0)


def test_linear_inside_limit_and_saturates():
    a = SteeringActuator(PaperAds(AdsParams().gain_nm_per_rad), AdsParams().torque_limit_nm)
    # PAPER: 72.7 N m/rad saturates at 5 N m, i.e. 0.0688 rad of error.
    assert a.torque(_obs(0.01, 0.0)) == pytest.approx(-0.727)
    assert a.torque(_obs(0.0, 0.05)) == pytest.approx(3.635)
    assert a.torque(_obs(0.0688, 0.0)) == pytest.approx(-5.0, abs=2e-3)
    assert a.torque(_obs(1.0, 0.0)) == -5.0 and a.saturated
    assert a.torque(_obs(-1.0, 0.0)) == 5.0


def test_paper_ads_is_a_steering_assist():
    assert isinstance(PaperAds(), SteeringAssist)


def test_bad_params():
    with pytest.raises(InputError, match="torque_limit_nm"):
        AdsParams(torque_limit_nm=-1.0)
    with pytest.raises(InputError, match="paper's ADS takes no parameters"):
        AdsParams(params={"gain": 1.0})


class _Returns:
    def __init__(self, value):
        self.value = value

    def torque(self, obs):
        if isinstance(self.value, Exception):
            raise self.value
        return self.value


@pytest.mark.parametrize(
    "value, fragment",
    [
        (math.nan, "returned nan at t=1.0000 s"),
        (math.inf, "returned inf"),
        ("1.0", "returned '1.0'"),
        (None, "returned None"),
        (True, "returned True"),
        (ValueError("boom"), "raised ValueError at t=1.0000 s: boom"),
    ],
)
def test_a_failing_plug_in_is_named_with_the_time(value, fragment):
    a = SteeringActuator(_Returns(value), 5.0, label="MyAssist")
    with pytest.raises(SimulationError, match="ADS plug-in MyAssist") as info:
        a.torque(_obs(0.0, 0.0))
    assert fragment in str(info.value)


def test_integers_and_numpy_scalars_are_numbers():
    import numpy as np

    assert SteeringActuator(_Returns(0), 5.0).torque(_obs(0.0, 0.0)) == 0.0
    assert SteeringActuator(_Returns(np.float32(9.0)), 5.0).torque(_obs(0.0, 0.0)) == 5.0


def test_preview_of_the_path():
    obs = AdsObservation(
        0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 11.0, 0.0, 0.0, lambda t: 2.0 * t, 13.5
    )
    assert obs.lateral_target_m(0.5) == pytest.approx(28.0)
    with pytest.raises(ValueError, match="preview_s"):
        obs.lateral_target_m(5.0)


def test_paper_fast_path_is_the_protocol_call():
    """The closed loop's shortcut for eq. 9 gives exactly the protocol call's torque."""
    import numpy as np

    rng = np.random.default_rng(5)
    a = SteeringActuator(PaperAds(72.7), 5.0)
    assert a.paper_gain == 72.7
    for delta, ref in rng.normal(scale=0.1, size=(200, 2)):
        assert a.paper_torque(delta, ref) == a.torque(_obs(delta, ref))
    assert SteeringActuator(_Returns(0.0), 5.0).paper_gain is None
