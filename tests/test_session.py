"""The step-wise session (experiments/session.py): stepping a whole run equals ``h.run``; a
caller's vehicle and assist stand in for the built-in ones; bad inputs are one InputError."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import humads_pin as h
from humads_pin.blocks.external import VEHICLE_STATE_KEYS
from humads_pin.blocks.vehicle import Vehicle

#: Equal to rounding (the same arithmetic runs; the brief's bound).
#: A session steps the blocks one by one (OuterLoop); ``h.run`` runs the built-in blocks
#: compiled end to end, whose rigid-body terms differ from Pinocchio's by rounding.
TOL = 1e-9


@pytest.fixture(scope="module")
def short():
    """The paper's scenario cut to 3 s (1 s of it in the lane change's approach)."""
    sc = h.load_scenario()
    return dataclasses.replace(
        sc, timing=dataclasses.replace(sc.timing, settle_s=1.0, analysis_s=2.0)
    )


def _max_diff(a: h.RunResult, b: h.RunResult) -> float:
    assert set(a.signals) == set(b.signals)
    return max(
        float(np.max(np.abs(np.asarray(a.signals[k]) - np.asarray(b.signals[k]))))
        for k in a.signals
    )


def _stepped(session: h.Session, inputs=None) -> h.RunResult:
    while not session.done:
        session.step(inputs)
    return session.result()


@pytest.mark.parametrize("condition", ["conflict2", "mc", "ads_only"])
def test_stepping_a_whole_run_equals_run(short, condition):
    ref = h.run(condition, "tense", scenario=short)
    got = _stepped(h.Session(short, condition, "tense"))
    assert _max_diff(ref, got) <= TOL
    assert got.metrics.keys() == ref.metrics.keys()
    for k, v in ref.metrics.items():
        assert got.metrics[k] == pytest.approx(v, abs=TOL, nan_ok=True), k
    _assert_same_score(got.score, ref.score)


def _assert_same_score(a, b) -> None:
    """Scores equal: verdicts and text exactly, numbers within TOL."""
    if isinstance(b, dict):
        assert a.keys() == b.keys()
        for k in b:
            _assert_same_score(a[k], b[k])
    elif isinstance(b, float) and not isinstance(b, bool):
        assert a == pytest.approx(b, abs=TOL, nan_ok=True)
    else:
        assert a == b


def test_an_external_vehicle_fed_by_the_same_bicycle_model_equals_run(short):
    """The caller steps its own copy of the bicycle model with what the session returns: the
    run is the built-in one (the step's inputs and outputs carry everything the loop uses)."""
    ref = h.run("conflict1", "relaxed", scenario=short)
    s = h.Session(short, "conflict1", "relaxed", external=["vehicle"])
    st = s.start_state
    car = Vehicle(
        short.vehicle,
        speed_mps=st["speed_mps"],
        x_m=st["x_m"],
        y_m=st["y_m"],
        psi_rad=st["psi_rad"],
        compiled=True,
    )
    out = s.reset()
    while not s.done:
        state = dict(zip(VEHICLE_STATE_KEYS, car.state.tolist(), strict=False))
        state["lateral_accel_mps2"] = car.lateral_acceleration_mps2(out["steering_angle_rad"])
        out = s.step(state)
        if not s.done:
            car.step(
                s.dt_out_s,
                out["steering_angle_mean_rad"],
                out["pedal_pct"],
                lateral_force_n=out["lateral_force_n"],
                yaw_moment_nm=out["yaw_moment_nm"],
            )
    assert _max_diff(ref, s.result()) <= TOL


PLUGIN = '''
import math

class Steps:
    """A torque constant over each 20 ms outer step: the same schedule the test gives."""
    def torque(self, obs):
        j = math.floor(obs.time_s / 0.02 + 1e-9)
        return 3.0 * math.sin(0.37 * j) + (4.0 if j % 50 == 7 else 0.0)
'''


def _schedule(j: int) -> float:
    return 3.0 * math.sin(0.37 * j) + (4.0 if j % 50 == 7 else 0.0)


def test_an_external_assist_equals_a_plugin_with_the_same_torques(short, tmp_path):
    """Torques held per outer step through the actuator's 5 N m limit (the schedule reaches
    7 N m, so the limit acts), and the observation is the one a plug-in is handed."""
    path = tmp_path / "steps.py"
    path.write_text(PLUGIN)
    plug = dataclasses.replace(
        short, ads=dataclasses.replace(short.ads, controller=f"{path}:Steps", params={})
    )
    ref = h.run("conflict1", "tense", scenario=plug)
    assert np.max(np.abs(ref.signals["ads_torque"])) == pytest.approx(short.ads.torque_limit_nm)
    s = h.Session(short, "conflict1", "tense", external=["ads"])
    j = 0
    while not s.done:
        obs = s.observation()
        assert obs.time_s == pytest.approx(j * s.dt_out_s, abs=1e-12)
        assert math.isfinite(obs.reference_steering_rad)
        s.step({"ads_torque_nm": _schedule(j)})
        j += 1
    assert _max_diff(ref, s.result()) <= TOL


def test_a_small_kinematic_bicycle_drives_the_loop(short):
    """The docs' worked example: a user's own vehicle model drives the arms; the driver steers
    it through the lane change's start and the run scores."""
    s = h.Session(short, "mc", "tense", external=["vehicle"])
    st = s.start_state
    x, y, psi, v = st["x_m"], st["y_m"], st["psi_rad"], st["speed_mps"]
    wheelbase, ratio = 2.7, 16.0
    out = s.reset()
    while not s.done:
        delta = out["steering_angle_rad"] / ratio
        r = v * math.tan(delta) / wheelbase
        out = s.step(
            {"x_m": x, "y_m": y, "psi_rad": psi, "sideslip_rad": 0.0, "yaw_rate_radps": r,
             "speed_mps": v, "lateral_accel_mps2": v * r}
        )  # fmt: skip
        dt = s.dt_out_s
        psi_new = psi + dt * v * math.tan(out["steering_angle_mean_rad"] / ratio) / wheelbase
        x += dt * v * math.cos(0.5 * (psi + psi_new))
        y += dt * v * math.sin(0.5 * (psi + psi_new))
        psi = psi_new
    r = s.result()
    assert np.allclose(r.signals["y"][-1], y, atol=0.5)  # the logged state is the caller's
    assert "peak_lateral_error_m" in r.metrics and r.score is not None


def _session(short, **kw):
    return h.Session(short, "conflict1", "tense", **kw)


@pytest.mark.parametrize(
    ("external", "inputs", "match"),
    [
        ((), {"ads_torque_nm": 1.0}, "unknown input 'ads_torque_nm'"),
        (("ads",), {"ads_torque": 1.0}, "did you mean 'ads_torque_nm'"),
        (("ads",), {}, "missing 'ads_torque_nm'"),
        (("ads",), {"ads_torque_nm": math.nan}, "ads_torque_nm=nan is invalid"),
        (("ads",), {"ads_torque_nm": True}, "is invalid: allowed: finite"),
        (("ads",), [1.0], "allowed: a mapping"),
        (("vehicle",), dict.fromkeys(VEHICLE_STATE_KEYS, 0.0), "speed_mps=0.0 is invalid"),
    ],
)
def test_bad_inputs_are_one_input_error(short, external, inputs, match):
    s = _session(short, external=external)
    with pytest.raises(h.InputError, match=match):
        s.step(inputs)


def test_stepping_past_the_end_and_an_early_result_are_input_errors(short):
    s = h.Session(
        dataclasses.replace(
            short, timing=dataclasses.replace(short.timing, settle_s=0.0, analysis_s=0.1)
        ),
        "conflict1",
        "tense",
    )
    with pytest.raises(h.InputError, match=r"result\(\) before the run's end: 0 of 6"):
        s.result()
    _stepped(s)
    with pytest.raises(h.InputError, match="past the run's end"):
        s.step()
    s.reset()
    assert s.steps_done == 0 and not s.done


def test_bad_session_arguments_are_input_errors(short):
    with pytest.raises(h.InputError, match="did you mean 'vehicle'"):
        h.Session(short, "conflict1", "tense", external=["vehicel"])
    with pytest.raises(h.InputError, match="has the ADS off"):
        h.Session(short, "mc", "tense", external=["ads"])
    # One name as a str is that block (was checked letter by letter: "unknown external block 'c'").
    assert h.Session(short, "conflict1", "tense", external="vehicle").external == {"vehicle"}
    with pytest.raises(h.InputError, match="observation"):
        h.Session(short, "conflict1", "tense").observation()
    moving = dataclasses.replace(short, cabin=h.CabinParams(inertial_loads=True))
    with pytest.raises(h.InputError, match="cabin.inertial_loads"):
        h.Session(moving, "conflict1", "tense", external=["vehicle"])
    eps = h.load_scenario("overtake_eps")
    with pytest.raises(h.InputError, match="steering.model='eps' needs the built-in vehicle"):
        h.Session(eps, "conflict1", "tense", external=["vehicle"])


def test_stepping_an_eps_run_equals_run(short):
    """With the EPS the vehicle is steered by the pinion angle: the session's averaged angle
    is that one too, and the stepped run is the built-in one."""
    eps = h.load_scenario("overtake_eps")
    eps = dataclasses.replace(eps, timing=short.timing)
    ref = h.run("conflict1", "tense", scenario=eps)
    got = _stepped(h.Session(eps, "conflict1", "tense"))
    assert _max_diff(ref, got) <= TOL


def test_the_docs_worked_example_runs():
    """docs/api.md's step-wise example: a user's kinematic bicycle drives the whole run."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "api.md").read_text()
    block = re.search(r"## Step-wise simulation.*?```python\n(.*?)```", text, re.S)
    assert block, "docs/api.md lost its step-wise example"
    scope: dict = {}
    exec(compile(block.group(1), "docs/api.md", "exec"), scope)
    assert scope["session"].done and scope["r"].metrics["peak_lateral_error_m"] < 1.0
