"""The driver's steering laws as plug-ins, the road frame, and plug-in paths.

Closed forms: the two-point law's discrete update, MacAdam's least-squares steering on a circle
(kappa / G), the road frame on a straight and on an arc, and in closed loop the steady-state
steering on a constant-radius curve (the vehicle's steady-state gain) and the integral action's
zero offset after a step offset. Plumbing: a user's file that re-implements eq. 2 reproduces the
paper's law to the last bit; a failing law is one line and exit 3; paths are relative to the
current folder on the command line and to the TOML's folder inside a TOML; the docs'
LaneKeeper keeps curve_crosswind in its lane.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import humads_pin as h
from humads_pin.blocks.driver.laws import MacAdamLaw, TwoPointLaw
from humads_pin.blocks.driver.protocol import DriverObservation, observation
from humads_pin.blocks.driver.registry import builtin_laws
from humads_pin.blocks.road import Arc, Straight, build_path
from humads_pin.blocks.road_frame import PathRoadFrame, StraightRoadFrame
from humads_pin.blocks.vehicle import VehicleParams, stability_factor
from humads_pin.cli import group
from humads_pin.sim import loop as sim_loop
from humads_pin.sim.builder import curvature_gain

ROOT = Path(__file__).resolve().parents[1]
SHORT = "[timing]\nsettle_s = 0.2\nanalysis_s = 1.0\n"


def _humads(tmp_path: Path, monkeypatch, *args: str) -> tuple[int, str, str]:
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(group, list(args), catch_exceptions=False)
    return res.exit_code, res.stdout, res.stderr


def _one_line(err: str) -> str:
    # One error line and no traceback. (Lines of other threads of this test process, e.g. a
    # Dask cluster an earlier test left shutting down, may share the captured stderr.)
    lines = [ln for ln in err.strip().splitlines() if ln.startswith("error: ")]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


# --- the road frame -------------------------------------------------------------------------


def test_road_frame_on_an_arc_is_the_polar_closed_form():
    r = 150.0
    path = build_path([Arc(300.0, 1.0 / r)], speed=20.0)
    frame = PathRoadFrame(path, 0.5, 0.0)
    # A point at polar angle phi from the circle's centre (0, r), 0.7 m inside, heading 0.02 rad
    # off the tangent: s = r phi, d = +0.7 (left, towards the centre), heading error 0.02.
    phi, inside = 0.4, 0.7
    x, y = (r - inside) * math.sin(phi), r - (r - inside) * math.cos(phi)
    f = frame.update(0.0, x, y, phi + 0.02, 20.0, 0.5)
    assert f.s_m == pytest.approx(r * phi, abs=1e-9)
    assert f.offset_m == pytest.approx(inside, abs=1e-9)
    assert f.heading_error_rad == pytest.approx(0.02, abs=1e-12)
    assert f.curvature_per_m == pytest.approx(1.0 / r) and f.target_offset_m == 0.5
    assert f.preview_distance_m == pytest.approx(10.0)
    # The desired line's point 10 m ahead: on the circle of radius r - 0.5.
    px, py = frame.desired_point(10.0, 0.0)
    assert math.hypot(px, py - r) == pytest.approx(r - 0.5, abs=1e-9)


def test_straight_frame_equals_a_straight_path_frame():
    """The overtaking study's frame (s = x, d = y) is a straight path's along x."""
    straight = StraightRoadFrame(lambda t: 0.3 * t)
    path = PathRoadFrame(build_path([Straight(500.0)], speed=20.0), 0.0, 0.0)
    for x, y, psi in ((10.0, 0.4, 0.01), (40.0, -1.2, -0.03)):
        a = straight.update(2.0, x, y, psi, 20.0, 0.5)
        b = path.update(2.0, x, y, psi, 20.0, 0.5)
        assert a[:6] == pytest.approx(b[:6], abs=1e-12)
    assert straight.target_offset_m(2.0) == pytest.approx(0.6)


def test_the_ads_observation_carries_the_road_frame(tmp_path, monkeypatch):
    """On a curve an ADS plug-in's road-frame offset stays small while world y grows; the
    curvature is the road's."""
    import sys
    import types

    rec = types.ModuleType("humads_test_record")
    monkeypatch.setitem(sys.modules, "humads_test_record", rec)
    (tmp_path / "rec.py").write_text(
        "import humads_test_record as rec\n\nclass Rec:\n    def torque(self, obs):\n"
        "        rec.last = obs\n        return 0.0\n"
    )
    sc = h.load_scenario("curve_crosswind")
    sc = dataclasses.replace(sc, timing=dataclasses.replace(sc.timing, analysis_s=6.0))
    plug = dataclasses.replace(sc.ads, controller=f"{tmp_path / 'rec.py'}:Rec")
    h.run("no_conflict", "tense", scenario=dataclasses.replace(sc, ads=plug))
    obs = rec.last
    assert obs.y_m > 5.0  # well into the curve: world y is large
    assert abs(obs.road_offset_m) < 0.5 and abs(obs.lateral_error_m()) < 0.5
    assert obs.road_curvature_per_m == pytest.approx(0.0025)
    assert obs.road_preview_distance_m == pytest.approx(0.5 * obs.speed_mps)
    assert obs.road_s_m == pytest.approx(obs.x_m, rel=0.2)


# --- the laws against closed forms -----------------------------------------------------------


def _obs(frame, t, state, gain=0.01, dt=0.02) -> DriverObservation:
    x, y, psi, beta, r, v = state
    frame.update(t, x, y, psi, v, 0.5)
    return observation(frame, t, dt, state, gain)


def test_two_point_update_is_the_discrete_law():
    p = builtin_laws()["two_point_2004"].params  # unbounded integral term
    law = TwoPointLaw(**p)
    frame = StraightRoadFrame(lambda t: 0.0)
    v = 20.0
    o1 = _obs(frame, 0.0, (0.0, -0.4, 0.0, 0.0, 0.0, v))
    # First update: no angle change yet, only the integral term k_I theta_n dt.
    tn1 = math.atan2(0.4, p["near_distance_m"])
    assert law.steering(o1) == pytest.approx(p["k_integral_per_s"] * tn1 * 0.02, rel=1e-12)
    o2 = _obs(frame, 0.02, (0.4, -0.35, 0.01, 0.0, 0.0, v))
    tn2 = math.atan2(0.35, p["near_distance_m"]) - 0.01
    far = p["far_time_s"] * v
    tf1, tf2 = math.atan2(0.4, far), math.atan2(0.35, far) - 0.01
    want = (
        p["k_integral_per_s"] * tn1 * 0.02
        + p["k_far"] * (tf2 - tf1)
        + p["k_near"] * (tn2 - tn1)
        + p["k_integral_per_s"] * tn2 * 0.02
    )
    assert law.steering(o2) == pytest.approx(want, rel=1e-12)


def test_macadam_on_a_circle_steers_the_steady_state_angle():
    """On a circle, aligned and on the line, MacAdam's least squares gives kappa / G (to the
    small-angle error of the kinematic prediction, O((kappa l)^2))."""
    kappa, gain, v = 1.0 / 200.0, 0.0123, 20.0
    frame = PathRoadFrame(build_path([Straight(1.0), Arc(600.0, kappa)], speed=v), 0.0, 0.0)
    s = 100.0
    x, y, psi, _ = frame.path.pose_at(s)
    frame.s_m = s
    law = MacAdamLaw(**builtin_laws()["macadam"].params)
    delta = law.steering(_obs(frame, 0.0, (x, y, psi, 0.0, 0.0, v), gain=gain))
    assert delta == pytest.approx(kappa / gain, rel=2e-3)


def test_curvature_gain_is_the_bicycle_steady_state():
    p = VehicleParams()
    v = 20.0
    g = curvature_gain(p)(v)
    # delta_f = l / R + K a_y (understeer gradient K = A l) at a_y = V^2 / R.
    r_m = 300.0
    delta_sw = p.steering_ratio * (
        p.wheelbase_m / r_m + stability_factor(p) * p.wheelbase_m * v**2 / r_m
    )
    assert g * delta_sw == pytest.approx(1.0 / r_m, rel=1e-12)


# --- closed loop: steady curve and step offset -----------------------------------------------

CURVE = """
name = "steady_curve"
score = "curve_gust"
[timing]
sim_start_s = 0.0
settle_s = 1.0
analysis_s = 15.0
[road]
kind = "segments"
speed_mps = 20.0
[[road.segments]]
type = "straight"
length_m = 20.0
[[road.segments]]
type = "arc"
length_m = 600.0
curvature_per_m = 0.005
"""


@pytest.fixture(scope="module")
def curve_runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("curve")
    (d / "c.toml").write_text(CURVE)
    sc = h.load_scenario(d / "c.toml")
    out = {}
    for law in ("paper", "two_point", "macadam"):
        s = dataclasses.replace(sc, driver=dataclasses.replace(sc.driver, steering=law))
        out[law] = (s, h.run("mc", "tense", scenario=s))
    return out


@pytest.mark.parametrize("law", ["paper", "two_point", "macadam"])
def test_steady_curve_steering_is_the_vehicles_steady_state(curve_runs, law):
    """On a constant-radius curve at constant speed every law that tracks it settles at the
    hand-wheel angle kappa / G of the linear bicycle (2 %: the last second's mean)."""
    sc, r = curve_runs[law]
    sig = r.signals
    t = sig["time"]
    last = t > t[-1] - 1.0
    v = float(np.mean(sig["speed"][last]))
    want = 0.005 / curvature_gain(sc.vehicle)(v)
    assert float(np.mean(sig["steering_angle"][last])) == pytest.approx(want, rel=0.02)


def test_two_point_settles_with_the_near_point_ahead(curve_runs):
    """The two-point law's integral term drives theta_n to zero in the steady curve; the
    paper's proportional eq. 2 keeps the steady offset h (y_d - y*) = delta_ss instead."""
    sc, r = curve_runs["two_point"]
    sig = r.signals
    road = sc.road_reference()
    frame = PathRoadFrame(
        road.path, 0.0, float(road.path.frenet(sig["x"][-400], sig["y"][-400])[0])
    )
    law = TwoPointLaw(**builtin_laws()["two_point"].params)
    st = (sig["x"][-1], sig["y"][-1], sig["psi"][-1], 0.0, 0.0, sig["speed"][-1])
    frame.update(0.0, st[0], st[1], st[2], st[5], 0.5)
    theta_n, _ = law.angles(observation(frame, 0.0, 0.02, st, 0.01))
    assert abs(theta_n) < 2e-3


def test_step_offset_returns_to_the_line():
    """Started 0.5 m left of a straight lane, the two-point driver steers right first and its
    integral action keeps removing the offset (no steady offset: below a tenth after 10 s and
    still shrinking over the last 3 s)."""
    text = (
        CURVE.replace("curvature_per_m = 0.005", "curvature_per_m = 0.0")
        .replace("speed_mps = 20.0", "speed_mps = 20.0\nstart_offset_m = 0.5")
        .replace("analysis_s = 15.0", "analysis_s = 9.0")
    )
    sc = h.load_scenario(_write(text))
    sc = dataclasses.replace(sc, driver=dataclasses.replace(sc.driver, steering="two_point"))
    r = h.run("mc", "tense", scenario=sc)
    y, steer = r.signals["y"], r.signals["steering_ref_driver_raw"]
    assert y[0] == pytest.approx(0.5)
    first = steer[np.flatnonzero(np.abs(steer) > 1e-4)[0]]
    assert first < 0.0  # towards the line (right)
    t = r.signals["time"]
    assert abs(y[-1]) < 0.05 and abs(y[-1]) < abs(y[np.searchsorted(t, t[-1] - 3.0)])


def _write(text: str) -> Path:
    import tempfile

    d = Path(tempfile.mkdtemp())
    (d / "s.toml").write_text(text)
    return d / "s.toml"


# --- plug-ins: a user's file, failures, parameters, paths ------------------------------------

EQ2 = """
class Eq2:
    def __init__(self, gain_rad_per_m: float = 1.0, gaze_s: float = 0.5) -> None:
        self.gain_rad_per_m, self.gaze_s = gain_rad_per_m, gaze_s

    def steering(self, obs):
        t = self.gaze_s
        return self.gain_rad_per_m * (obs.lateral_target_m(t) - obs.predicted_offset_m(t))
"""


@pytest.mark.parametrize("scenario", ["overtake", "lane_departure"])
def test_a_users_file_law_reproduces_the_paper_exactly(tmp_path, scenario, monkeypatch):
    """A law from a user's file (relative to the TOML's folder) that re-implements eq. 2 from
    the observation gives the paper's run to the last bit (manual, tense), both run block by
    block (a plug-in law always is); the paper's run compiled end to end agrees to rounding
    (its rigid-body terms are numba's, not Pinocchio's)."""
    (tmp_path / "laws").mkdir()
    (tmp_path / "laws" / "eq2.py").write_text(EQ2)
    text = (ROOT / "scenarios" / f"{scenario}.toml").read_text()
    text = re.sub(r"analysis_s = [0-9.]+", "analysis_s = 3.0", text)
    law = 'steering = "laws/eq2.py:Eq2"\n'
    if re.search(r"^\[driver\]", text, re.M):
        text = re.sub(r"^\[driver\][^\n]*\n", lambda m: m.group(0) + law, text, count=1, flags=re.M)
    else:
        text += "\n[driver]\n" + law
    text += "\n[driver.params]\ngain_rad_per_m = 1.0\n"
    (tmp_path / "s.toml").write_text(text)
    user = h.load_scenario(tmp_path / "s.toml")
    assert user.driver.steering == f"{tmp_path / 'laws' / 'eq2.py'}:Eq2"
    paper = dataclasses.replace(
        user, driver=dataclasses.replace(user.driver, steering="paper", params={})
    )
    compiled = h.run("mc", "tense", scenario=paper)
    monkeypatch.setattr(sim_loop, "compiled_plan", lambda b: "compiled loop off (test)")
    a, b = h.run("mc", "tense", scenario=user), h.run("mc", "tense", scenario=paper)
    assert np.array_equal(a.signals["steering_angle"], b.signals["steering_angle"])
    assert np.array_equal(a.signals["y"], b.signals["y"])
    np.testing.assert_allclose(compiled.signals["y"], b.signals["y"], rtol=0, atol=1e-9)


@pytest.mark.parametrize(
    "body, fragment",
    [
        ("raise RuntimeError('boom')", "raised RuntimeError at t="),
        ("return float('nan')", "returned nan at t="),
        ("return 'left'", "returned 'left' at t="),
        ("return (0.0, 1.0, 2.0, 3.0)", "returned (0.0, 1.0, 2.0, 3.0)"),
    ],
)
def test_a_failing_law_is_one_line_exit_3(tmp_path, monkeypatch, body, fragment):
    (tmp_path / "bad.py").write_text(f"class Bad:\n    def steering(self, obs):\n        {body}\n")
    (tmp_path / "s.toml").write_text(SHORT)
    code, out, err = _humads(
        tmp_path, monkeypatch, "run", "s.toml", "--steering", "bad.py:Bad", "--out", "o"
    )
    line = _one_line(err)
    assert code == 3 and "driver steering law Bad" in line and fragment in line, err
    assert not (tmp_path / "o").exists()


def test_law_parameters_are_checked_with_did_you_mean(tmp_path, monkeypatch):
    (tmp_path / "s.toml").write_text(
        SHORT + '[driver]\nsteering = "two_point"\n[driver.params]\nk_nera = 3.0\n'
    )
    code, _, err = _humads(tmp_path, monkeypatch, "run", "s.toml")
    line = _one_line(err)
    assert code == 2 and "driver.params" in line and "did you mean 'k_near'" in line
    code, _, err = _humads(tmp_path, monkeypatch, "run", "overtake", "--steering", "two_piont")
    assert code == 2 and "driver.steering='two_piont' is invalid" in _one_line(err)


def test_command_line_plug_in_paths_start_in_the_current_folder(tmp_path, monkeypatch):
    """``--assist FILE.py:Class`` with a bundled scenario is found in the current folder (it was
    looked up beside the bundled scenario); ``--steering`` likewise."""
    (tmp_path / "mine.py").write_text(
        "class Zero:\n    def torque(self, obs):\n        return 0.0\n" + EQ2
    )
    (tmp_path / "s.toml").write_text(SHORT)
    code, out, err = _humads(
        tmp_path, monkeypatch, "run", "s.toml", "--condition", "ads_only",
        "--assist", "mine.py:Zero",
    )  # fmt: skip
    assert code == 0, err
    code, out, err = _humads(
        tmp_path, monkeypatch, "run", "lane_departure", "--steering", "mine.py:Eq2", "--json"
    )
    assert code == 0, err
    assert f"{tmp_path / 'mine.py'}:Eq2" in out


def test_toml_plug_in_paths_start_at_the_toml(tmp_path, monkeypatch):
    (tmp_path / "cfg").mkdir()
    (tmp_path / "cfg" / "law.py").write_text(EQ2)
    (tmp_path / "cfg" / "s.toml").write_text(SHORT + '[driver]\nsteering = "law.py:Eq2"\n')
    (tmp_path / "elsewhere").mkdir()
    code, _, err = _humads(tmp_path / "elsewhere", monkeypatch, "run", "../cfg/s.toml")
    assert code == 0, err


# --- the docs' LaneKeeper (docs/api.md) in the road frame -------------------------------------


def _docs_lane_keeper(folder: Path) -> None:
    text = (ROOT / "docs" / "api.md").read_text()
    code = re.search(r"```python\n(# lane_keeper\.py.*?)```", text, re.S)
    assert code is not None
    (folder / "lane_keeper.py").write_text(code.group(1))


@pytest.mark.parametrize("condition, mode", [("ads_only", None), ("no_conflict", "relaxed")])
def test_docs_lane_keeper_keeps_curve_crosswind_in_its_lane(tmp_path, condition, mode):
    """Before the road frame the docs' example (world y against a road-frame target) ended
    97-98 m off the road; now it keeps the car inside its lane through the curve and the
    gust."""
    _docs_lane_keeper(tmp_path)
    sc = h.load_scenario("curve_crosswind")
    ads = dataclasses.replace(
        sc.ads, controller=f"{tmp_path / 'lane_keeper.py'}:LaneKeeper", params={}
    )
    r = h.run(condition, mode, scenario=dataclasses.replace(sc, ads=ads))
    crit = r.score["criteria"]
    assert crit["time_outside_lane_s"]["value"] == 0.0
    assert crit["peak_deviation_m"]["value"] < 0.5 * (3.5 - sc.vehicle.width_m)


def test_a_laws_rate_and_acceleration_drive_the_continuation():
    """A law returning (angle, rate, acceleration) of a parabola: the delayed reference and its
    Taylor continuation between updates are the parabola's own, delayed by tau_sw (exact)."""
    from humads_pin.blocks.reasoning import ReasoningParams, TaskReasoning

    a, b = 0.3, 0.8  # phi(t) = a t + b t^2 / 2

    class Parabola:
        def steering(self, obs):
            t = obs.time_s
            return a * t + 0.5 * b * t * t, a + b * t, b

    p = ReasoningParams()
    tr = TaskReasoning(
        p, 0.02, lambda t: 0.0, lambda t: 10 * t, lambda t: 10.0, 0.02, law=Parabola()
    )
    for k in range(40):
        tr.update(0.02 * k, 0.2 * k, 0.0, 0.0, 0.0, 10.0)
    td = 0.02 * 39 - p.steering_delay_s
    ref, rate, acc = tr.reference_at(0.01)
    s = td + 0.01
    assert ref == pytest.approx(a * s + 0.5 * b * s * s, abs=1e-12)
    assert rate == pytest.approx(a + b * s, abs=1e-12) and acc == pytest.approx(b)
