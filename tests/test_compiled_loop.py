"""The closed loop compiled end to end (humads_pin.sim.compiled_loop) against the block-by-block
loop (sim/loop.py ``OuterLoop``) it replaces for the built-in blocks."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from humads_pin.analysis.metrics import compute_metrics
from humads_pin.blocks.reasoning import DelayLine
from humads_pin.core.errors import SimulationError
from humads_pin.kernels import reasoning as rk
from humads_pin.scenario.conditions import CONDITIONS
from humads_pin.sim import compiled_loop, loop
from humads_pin.sim.builder import build
from humads_pin.sim.models import Models

#: Both loops run the same kernels; they differ only in the rigid-body terms (numba's against
#: Pinocchio's, equal to rounding: tests/test_rigid_body.py), so to rounding grown over a run.
TOL = 1e-9


@pytest.fixture(scope="module")
def models(default_scenario):
    return Models(default_scenario)


def _python_loop(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(loop, "compiled_plan", lambda b: "compiled loop off (test)")


def _both(scenario, cond, mode, models, monkeypatch):
    gains = scenario.modes[mode] if mode else None
    fast = loop.simulate(scenario, CONDITIONS[cond], gains, models)
    with monkeypatch.context() as m:
        _python_loop(m)
        slow = loop.simulate(scenario, CONDITIONS[cond], gains, models)
    return fast, slow


def _assert_same(fast, slow) -> None:
    assert fast.signals.keys() == slow.signals.keys()
    for name, a in fast.signals.items():
        b = slow.signals[name]
        scale = max(1.0, float(np.nanmax(np.abs(b)))) if np.isfinite(b).any() else 1.0
        np.testing.assert_allclose(a, b, rtol=0, atol=TOL * scale, err_msg=name)
        assert np.array_equal(np.isnan(a), np.isnan(b)), name


def _assert_same_metrics(fast, slow) -> None:
    mf, ms = compute_metrics(fast), compute_metrics(slow)
    assert mf.keys() == ms.keys()
    for k, v in ms.items():
        if isinstance(v, bool) or not math.isfinite(v):
            assert mf[k] == v or (mf[k] != mf[k] and v != v), k
        else:
            assert mf[k] == pytest.approx(v, rel=TOL, abs=TOL), k


@pytest.mark.parametrize("cond", ["mc", "no_conflict", "conflict1", "conflict2"])
@pytest.mark.parametrize("mode", ["tense", "relaxed"])
def test_every_signal_equals_the_block_by_block_loop(
    default_scenario, models, cond, mode, monkeypatch
):
    fast, slow = _both(default_scenario, cond, mode, models, monkeypatch)
    assert fast.blocks["loop"].endswith("compiled end to end (sim/compiled_loop.py)")
    assert "OuterLoop" in slow.blocks["loop"]
    _assert_same(fast, slow)
    _assert_same_metrics(fast, slow)


@pytest.fixture(scope="module")
def eps_scenario(default_scenario):
    """The overtaking study with the EPS (scenarios/overtake_eps.toml)."""
    return dataclasses.replace(
        default_scenario, steering=dataclasses.replace(default_scenario.steering, model="eps")
    )


@pytest.fixture(scope="module")
def eps_models(eps_scenario):
    return Models(eps_scenario)


@pytest.mark.parametrize("cond", ["mc", "no_conflict", "conflict1", "conflict2"])
@pytest.mark.parametrize("mode", ["tense", "relaxed"])
def test_the_eps_equals_the_block_by_block_loop(eps_scenario, eps_models, cond, mode, monkeypatch):
    """The EPS: the aligning load held each outer step, the car steered by the pinion angle."""
    fast, slow = _both(eps_scenario, cond, mode, eps_models, monkeypatch)
    assert "compiled end to end" in fast.blocks["loop"]
    _assert_same(fast, slow)
    _assert_same_metrics(fast, slow)
    # The pinion is not the wheel and the tyres load it (else the test would not test the EPS).
    sig = fast.signals
    assert np.abs(sig["pinion_angle"] - sig["steering_angle"]).max() > 1e-3
    assert np.abs(sig["aligning_torque"]).max() > 0.1


@pytest.mark.parametrize(("cond", "mode", "eps"), [("conflict1", "tense", False),
                                                  ("conflict2", "relaxed", True)])  # fmt: skip
def test_cabin_loads_equal_the_block_by_block_loop(default_scenario, cond, mode, eps, monkeypatch):
    """The car's motion held as the cabin's each outer step, its generalized force on the arms
    each physics step (numba's RNEA against Pinocchio's free-flyer twin), with either column."""
    sc = dataclasses.replace(
        default_scenario, cabin=dataclasses.replace(default_scenario.cabin, inertial_loads=True)
    )
    if eps:
        sc = dataclasses.replace(sc, steering=dataclasses.replace(sc.steering, model="eps"))
    fast, slow = _both(sc, cond, mode, Models(sc), monkeypatch)
    assert "compiled end to end" in fast.blocks["loop"]
    _assert_same(fast, slow)
    _assert_same_metrics(fast, slow)
    # The cabin's loads moved the arms (else the test would not test them).
    fixed = dataclasses.replace(sc, cabin=default_scenario.cabin)
    still = loop.simulate(fixed, CONDITIONS[cond], sc.modes[mode], Models(fixed))
    assert np.abs(fast.signals["joint_torque"] - still.signals["joint_torque"]).max() > 0.1


def _single_track(sc, tyre: str = "magic_formula", eps: bool = False):
    veh = dataclasses.replace(
        sc.vehicle, model="single_track", tyre=dataclasses.replace(sc.vehicle.tyre, model=tyre)
    )
    sc = dataclasses.replace(sc, vehicle=veh)
    if eps:
        sc = dataclasses.replace(sc, steering=dataclasses.replace(sc.steering, model="eps"))
    return sc


@pytest.mark.parametrize(
    ("cond", "mode", "tyre", "eps"),
    [
        ("mc", "tense", "magic_formula", False),
        ("mc", "relaxed", "magic_formula", False),
        ("conflict1", "tense", "magic_formula", False),
        ("conflict1", "relaxed", "fiala", False),
        ("conflict1", "tense", "magic_formula", True),
    ],
)
def test_the_single_track_car_equals_the_block_by_block_loop(
    default_scenario, cond, mode, tyre, eps, monkeypatch
):
    """The single-track car: its sub-stepped RK4 with the lagged slips, its lateral
    acceleration with the pedal of its last step, its front force under the EPS."""
    sc = _single_track(default_scenario, tyre, eps)
    fast, slow = _both(sc, cond, mode, Models(sc), monkeypatch)
    assert "compiled end to end" in fast.blocks["loop"]
    _assert_same(fast, slow)
    _assert_same_metrics(fast, slow)
    # The nonlinear car is not the linear one (else the test would not test it).
    linear = loop.simulate(default_scenario, CONDITIONS[cond], sc.modes[mode], Models(sc))
    assert np.abs(fast.signals["y"] - linear.signals["y"]).max() > 1e-4  # 1e5 TOL


def test_the_single_track_car_is_left_as_the_block_loop_leaves_it(default_scenario):
    """Its lagged slips, clock, last pedal and peaks, after the run and after a failed one."""
    sc = _single_track(default_scenario)
    models = Models(sc)
    ends = []
    for compiled in (True, False):
        b = build(sc, CONDITIONS["conflict1"], sc.modes["tense"], models)
        lp = loop.OuterLoop(b)
        plan = compiled_loop.compiled_plan(b)
        assert not isinstance(plan, str)
        if compiled:
            assert lp.run_compiled(plan)
        else:
            for j in range(lp.n_outer):
                lp.begin(j)
                lp.advance(j)
        car = b.vehicle
        peaks = car.peak_lateral_acceleration_mps2, car.peak_tyre_lateral_acceleration_mps2
        ends.append((np.array(car.full_state), car.t_s, car.last_pedal_pct, *peaks))
    (s1, t1, p1, a1, b1), (s2, t2, p2, a2, b2) = ends
    np.testing.assert_allclose(s1, s2, atol=TOL, rtol=TOL)
    assert t1 == t2 and a1 > 1.0
    assert (p1, a1, b1) == pytest.approx((p2, a2, b2), rel=TOL, abs=TOL)
    b = build(sc, CONDITIONS["mc"], sc.modes["tense"], models)
    b.arm.plant.v[0] = 1e4  # diverges: the car goes back to its start
    start = b.vehicle.full_state
    assert not loop.OuterLoop(b).run_compiled(compiled_loop.compiled_plan(b))
    assert b.vehicle.full_state == start and b.vehicle.last_pedal_pct == 0.0


def test_yielding_assist_and_a_delay_off_the_grid(default_scenario, models, monkeypatch):
    """The yielding assist (its state advanced in the kernel) and a population's steering delay
    that is no whole number of outer steps (the delay lines interpolate)."""
    sc = dataclasses.replace(
        default_scenario,
        ads=dataclasses.replace(default_scenario.ads, controller="yielding"),
        driver=dataclasses.replace(default_scenario.driver, steering_delay_s=0.137),
    )
    fast, slow = _both(sc, "conflict1", "tense", models, monkeypatch)
    assert "compiled end to end" in fast.blocks["loop"]
    _assert_same(fast, slow)
    # The assist yielded in this conflict (else the test would not test the law).
    assert np.abs(fast.signals["ads_torque"]).min() < 0.5 < np.abs(fast.signals["ads_torque"]).max()


@pytest.mark.parametrize("eps_and_cabin", [False, True])
def test_the_final_states_are_left_as_the_block_loop_leaves_them(
    default_scenario, models, eps_and_cabin
):
    """The plant (with the EPS's lower column and the last step's cabin force), the car's
    state and clock and the actuator's flag, as after the block-by-block run."""
    sc = default_scenario
    if eps_and_cabin:
        sc = dataclasses.replace(
            sc,
            steering=dataclasses.replace(sc.steering, model="eps"),
            cabin=dataclasses.replace(sc.cabin, inertial_loads=True),
        )
        models = Models(sc)
    gains = sc.modes["tense"]
    ends = []
    for compiled in (True, False):
        b = build(sc, CONDITIONS["conflict1"], gains, models)
        lp = loop.OuterLoop(b)
        plan = compiled_loop.compiled_plan(b)
        assert not isinstance(plan, str)
        if compiled:
            assert lp.run_compiled(plan)
        else:
            for j in range(lp.n_outer):
                lp.begin(j)
                lp.advance(j)
        p = b.arm.plant
        car, sat = (b.vehicle.state, b.vehicle.t_s), b.ads.actuator.saturated
        ends.append((p.q.copy(), p.v.copy(), p.steer.copy(), p.cabin_gen_force.copy(), p.t_s,
                     p.step_count, *car, sat))  # fmt: skip
    (q1, v1, st1, f1, t1, n1, s1, vt1, sat1), (q2, v2, st2, f2, t2, n2, s2, vt2, sat2) = ends
    np.testing.assert_allclose(q1, q2, atol=TOL)
    np.testing.assert_allclose(v1, v2, atol=TOL)
    np.testing.assert_allclose(st1, st2, atol=TOL * max(1.0, float(np.abs(st2).max())))
    np.testing.assert_allclose(f1, f2, atol=TOL * max(1.0, float(np.abs(f2).max())))
    assert (np.abs(st1).max() > 0.0) == eps_and_cabin == (np.abs(f1).max() > 0.0)
    np.testing.assert_allclose(s1, s2, atol=TOL, rtol=TOL)
    assert (t1, n1, vt1, sat1) == (t2, n2, vt2, sat2)


@pytest.mark.parametrize(
    ("change", "reason"),
    [
        (lambda s: {"simulation": dataclasses.replace(s.simulation, engine="reference")},
         "not the compiled one"),
        (lambda s: {"driver": dataclasses.replace(s.driver, steering="two_point")},
         "depends on the car's speed"),
        (lambda s: {"driver": dataclasses.replace(s.driver, steering="two_point_2004")},
         "depends on the car's speed"),
        (lambda s: {"driver": dataclasses.replace(s.driver, steering="macadam")}, "steering law"),
        (lambda s: {"cabin": dataclasses.replace(s.cabin, inertial_loads=True),
                    "vehicle": dataclasses.replace(s.vehicle, model="single_track")},
         "single-track"),
    ],
)  # fmt: skip
def test_the_plan_says_why_a_run_is_not_compiled(default_scenario, models, change, reason):
    sc = dataclasses.replace(default_scenario, **change(default_scenario))
    b = build(sc, CONDITIONS["conflict1"], sc.modes["tense"], models)
    plan = compiled_loop.compiled_plan(b)
    assert isinstance(plan, str) and reason in plan
    b_off = build(sc, CONDITIONS["ads_only"], None, models)
    assert isinstance(compiled_loop.compiled_plan(b_off), str)  # hands off


def test_a_failing_run_is_replayed_by_the_block_loop_with_its_message(default_scenario, models):
    """A run that diverges stops the compiled run; the block loop replays it from the start and
    raises the plant's own message, exactly as without the compiled loop."""
    gains = default_scenario.modes["tense"]
    messages = []
    for compiled in (True, False):
        b = build(default_scenario, CONDITIONS["mc"], gains, models)
        b.arm.plant.v[0] = 1e4  # beyond the divergence bound: the check at step 64 stops it
        v0 = b.arm.plant.v.copy()
        lp = loop.OuterLoop(b)
        plan = compiled_loop.compiled_plan(b)
        assert not isinstance(plan, str)
        if compiled:
            assert not lp.run_compiled(plan)
            np.testing.assert_array_equal(b.arm.plant.v, v0)  # back at the start
            assert b.arm.plant.t_s == 0.0 and b.arm.plant.step_count == 0
        with pytest.raises(SimulationError) as err:
            for j in range(lp.n_outer):
                lp.begin(j)
                lp.advance(j)
        messages.append(str(err.value))
    assert messages[0] == messages[1] and "diverged" in messages[0]


def test_the_delay_line_kernel_equals_delay_line_sample_for_sample():
    rng = np.random.default_rng(7)
    for dt, hist in [(0.02, 0.4), (0.02, 0.274), (0.013, 0.1), (0.02, 0.0)]:
        ref = DelayLine(dt, hist)
        ker = rk.new_delay(dt, hist)
        for _ in range(60):
            x = float(rng.standard_normal())
            ref.push(x)
            rk.delay_push(ker, x)
            for d in [0.0, hist, *rng.uniform(0.0, hist, 5)]:
                assert rk.delay_at(ker, d) == ref.delayed(d)
            if hist > 0.0:
                hw = hist / 3.0
                assert rk.delay_derivatives(ker, hist / 2.0, hw) == ref.delayed_derivatives(
                    hist / 2.0, hw
                )


def test_eq1_and_eq2_kernels_are_the_blocks_arithmetic():
    """Eq. 1 vanishes on the reference, eq. 2 on the predicted path (closed forms)."""
    assert rk.pedal_command(20.0, 20.0, 0.5, 100.0, 100.0, 20.0, 20.0) == 0.0
    # 1 m behind at the right speed: H_D per metre
    assert rk.pedal_command(20.0, 20.0, 0.5, 101.0, 100.0, 20.0, 20.0) == 20.0
    # 1 m/s slow: (H_D T_hw + H_V) per m/s
    assert rk.pedal_command(20.0, 20.0, 0.5, 100.0, 100.0, 20.0, 19.0) == 30.0
    y_star = rk.predicted_offset(1.0, 0.5, 20.0, 0.01, 0.02)
    assert y_star == pytest.approx(1.0 + 0.5 * 20.0 * 0.03)
    assert rk.gaze_steering(1.5, y_star, y_star) == 0.0
    with pytest.raises(ZeroDivisionError):  # rk.new_delay validates nothing: the blocks do
        rk.new_delay(0.0, 0.1)


def test_a_run_in_chunks_is_the_run_in_one_piece(default_scenario, models, monkeypatch):
    """Between chunks of outer steps Python runs (a Ctrl-C or SIGTERM is acted on within one
    chunk): any chunking gives the same run to the last bit."""
    gains = default_scenario.modes["tense"]
    whole = loop.simulate(default_scenario, CONDITIONS["conflict1"], gains, models)
    calls = []
    real = compiled_loop._run

    def counted(*args):
        calls.append(1)
        return real(*args)

    monkeypatch.setattr(compiled_loop, "_run", counted)
    monkeypatch.setattr(compiled_loop, "CHUNK_OUTER_STEPS", 7)
    chunked = loop.simulate(default_scenario, CONDITIONS["conflict1"], gains, models)
    tm = default_scenario.timing
    n_outer = math.ceil((round(tm.duration_s / default_scenario.simulation.dt_s)) / 4 + 1e-9)
    assert len(calls) >= n_outer // 7 > 100
    for name, a in whole.signals.items():
        assert np.array_equal(a, chunked.signals[name], equal_nan=True), name
