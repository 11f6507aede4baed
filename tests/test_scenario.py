"""Scenario files: defaults, and one-line errors for every bad input."""

from __future__ import annotations

import pytest

from humads_pin.core.errors import InputError
from humads_pin.scenario.scenario import Scenario, load_scenario


def test_bundled_scenario_equals_the_defaults():
    """The bundled file restates the paper's values; it must agree with the dataclasses."""
    sc = load_scenario()
    assert sc == Scenario()


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        (
            "[driver]\nsteering_gain = 1.0\n",
            "unknown key 'steering_gain' (did you mean 'steering_gain_rad_per_m'?)",
        ),
        ("[ads]\ngain_nm_per_rad = 'high'\n", "ads.gain_nm_per_rad='high' is invalid"),
        ("[ads]\ntorque_limit_nm = -5.0\n", "torque_limit_nm=-5.0 is invalid"),
        ("[simulation]\ndt_s = 0.5\n", "allowed range is 0 < dt"),
        ("[simulation]\ndt_s = nan\n", "allowed values are finite numbers"),
        ("[vehicle]\nmass_kg = -1500.0\n", "mass_kg"),
        ("[timing]\nanalysis_s = 0.0\n", "analysis_s"),
        ("[bogus]\nx = 1\n", "unknown key 'bogus'"),
        ("driver = 3\n", "must be a table"),
        ("[driver\n", "is not valid TOML"),
    ],
)
def test_bad_scenarios(tmp_path, text, fragment):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(InputError) as exc:
        load_scenario(p)
    msg = str(exc.value)
    assert fragment in msg
    assert "\n" not in msg.strip() or "TOML" in msg


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_scenario(tmp_path / "nope.toml")


def test_reference_csv_relative_to_scenario(tmp_path):
    from humads_pin.blocks.reference import save_reference_csv, synthetic_overtake

    save_reference_csv(synthetic_overtake(), tmp_path / "trace.csv")
    (tmp_path / "s.toml").write_text('reference_csv = "trace.csv"\n')
    sc = load_scenario(tmp_path / "s.toml")
    tr = sc.reference_trace()
    assert tr.lateral(20.0) == pytest.approx(synthetic_overtake().lateral(20.0))


def test_short_reference_csv_rejected(tmp_path):
    p = tmp_path / "short.csv"
    p.write_text("time_s,speed_mps,lateral_m\n0,11,0\n10,11,0\n")
    sc = Scenario(reference_csv=str(p))
    with pytest.raises(InputError):
        sc.reference_trace()


def test_score_kinds_are_checked_where_a_scenario_is_made():
    """A scenario names a score kind its road can be scored by; the check is the scenario's
    own, so every path that makes one (TOML, sweeps, dataclasses.replace) refuses a bad kind
    before any run, with a did-you-mean."""
    import dataclasses

    from humads_pin.analysis.score import SCORES
    from humads_pin.core.errors import InputError
    from humads_pin.scenario.scenario import SCORE_KINDS, load_scenario

    assert set(SCORE_KINDS) == set(SCORES)
    sc = load_scenario()
    with pytest.raises(InputError, match="did you mean 'overtake'"):
        dataclasses.replace(sc, score="overtak")
    with pytest.raises(InputError, match="score"):
        dataclasses.replace(sc, score=3)
    with pytest.raises(InputError, match="road.kind=''"):
        dataclasses.replace(sc, score="iso3888")  # cones need the ISO 3888-1 track
    assert load_scenario("iso3888_1").score == "iso3888"
