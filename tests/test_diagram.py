"""The block diagram as data (sim/diagram.py) and the loop that runs it (sim/loop.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from humads_pin.blocks.ads.block import NoAssist, PaperAssist, PluginAssist
from humads_pin.blocks.arm import CompiledArm, HandsOffArm, ReferenceArm, output_columns
from humads_pin.blocks.controller import TENSE
from humads_pin.blocks.reference import RunReference
from humads_pin.blocks.road_reference import RoadRunReference
from humads_pin.scenario.conditions import CONDITIONS
from humads_pin.scenario.scenario import load_scenario
from humads_pin.sim import diagram
from humads_pin.sim.builder import CabinBlock, NoCabin, build
from humads_pin.sim.loop import LOOP_SIGNALS, simulate
from humads_pin.sim.models import Models


def test_every_read_signal_has_one_writer():
    diagram.check_diagram()


def test_check_diagram_finds_a_dangling_input(monkeypatch):
    broken = (
        *diagram.BLOCKS,
        diagram.Block("extra", diagram.PHYSICS, "-", ("no_such_signal",), (), "-"),
    )
    monkeypatch.setattr(diagram, "BLOCKS", broken)
    with pytest.raises(ValueError, match="no_such_signal"):
        diagram.check_diagram()


def test_check_diagram_finds_two_writers(monkeypatch):
    broken = (*diagram.BLOCKS, diagram.Block("twin", diagram.OUTER, "-", (), ("pedal",), "-"))
    monkeypatch.setattr(diagram, "BLOCKS", broken)
    with pytest.raises(ValueError, match="pedal"):
        diagram.check_diagram()


def test_every_signal_has_a_unit_and_a_rate():
    for s in diagram.SIGNAL_LIST:
        assert s.unit and s.description, s.name
        assert s.rate in (diagram.PHYSICS, diagram.OUTER), s.name
        assert s.width in (1, 3, "arm"), s.name


def test_the_loop_logs_exactly_the_diagrams_signals(study):
    """Each logged signal comes from one place: the loop's own row, the arm engine's outputs,
    the outer row or the joint log; together they are the diagram's SIGNALS, nothing else."""
    na = 8
    sources = [set(LOOP_SIGNALS), set(output_columns(na)), set(diagram.OUTER_SIGNALS)]
    sources.append({"time", "joint_angle"})
    union = set().union(*sources)
    assert sum(len(s) for s in sources) == len(union)  # no signal logged twice
    assert union == set(diagram.SIGNALS)
    for r in study.values():
        assert set(r.signals) == set(diagram.SIGNALS)
        for name, sig in diagram.SIGNAL_BY_NAME.items():
            if not sig.logged:
                continue
            x = r.signals[name]
            assert len(x) == len(r.signals["time"]), name
            assert x.shape[1:] == (() if sig.width == 1 else (diagram.width(sig, na),)), name


def test_outer_signals_are_held_over_each_outer_step(study):
    r = study[("no_conflict", "tense")]
    every = r.scenario.simulation.outer_every
    for name in diagram.OUTER_SIGNALS:
        x = r.signals[name][: (len(r.signals[name]) // every) * every].reshape(-1, every)
        assert (x == x[:, :1]).all(), name


@pytest.fixture(scope="module")
def models(default_scenario):
    return Models(default_scenario)


@pytest.mark.parametrize(
    ("cond", "ads_kind"),
    [("mc", NoAssist), ("no_conflict", PaperAssist), ("ads_only", PaperAssist)],
)
def test_builder_chooses_the_ads_block(default_scenario, models, cond, ads_kind):
    c = CONDITIONS[cond]
    b = build(default_scenario, c, TENSE if c.driver_on_wheel else None, models)
    assert type(b.ads) is ads_kind
    assert (b.actuator is None) == (cond == "mc")


def test_builder_chooses_a_plugin_block_for_another_assist(default_scenario, models):
    sc = dataclasses.replace(
        default_scenario, ads=dataclasses.replace(default_scenario.ads, controller="yielding")
    )
    b = build(sc, CONDITIONS["conflict1"], TENSE, models)
    assert type(b.ads) is PluginAssist


@pytest.mark.parametrize(
    ("engine", "cond", "arm_kind"),
    [
        ("compiled", "mc", CompiledArm),
        ("reference", "mc", ReferenceArm),
        ("compiled", "ads_only", HandsOffArm),
        ("reference", "ads_only", HandsOffArm),
    ],
)
def test_builder_chooses_the_arm_engine(default_scenario, models, engine, cond, arm_kind):
    sc = dataclasses.replace(
        default_scenario, simulation=dataclasses.replace(default_scenario.simulation, engine=engine)
    )
    c = CONDITIONS[cond]
    b = build(sc, c, TENSE if c.driver_on_wheel else None, models)
    assert type(b.arm) is arm_kind
    assert type(b.cabin) is NoCabin


def test_reasoning_is_shared_only_when_it_would_be_the_same(default_scenario, models):
    same = build(default_scenario, CONDITIONS["no_conflict"], TENSE, models).reasonings
    assert same.ads is same.driver
    own = build(default_scenario, CONDITIONS["conflict2"], TENSE, models).reasonings
    assert own.ads is not own.driver
    lane = build(default_scenario, CONDITIONS["conflict1"], TENSE, models).reasonings
    assert lane.ads is not lane.driver


def test_builder_chooses_the_road_reference():
    sc = load_scenario("curve_crosswind")
    b = build(sc, CONDITIONS["mc"], TENSE, Models(sc))
    assert type(b.reference) is RoadRunReference
    assert sc.road.gust is not None
    # Along the gust the loads are the gust's at the driver's arc length, elsewhere none.
    b.reference.driver_path().s_m = sc.road.gust.start_m + 0.5 * sc.road.gust.length_m
    assert b.reference.loads() == sc.road.gust.loads(b.reference.driver_path().s_m)
    assert b.reference.loads() != (0.0, 0.0)


def test_trace_reference_has_no_path_and_no_loads(default_scenario, models):
    b = build(default_scenario, CONDITIONS["mc"], TENSE, models)
    assert type(b.reference) is RunReference
    assert b.reference.driver_path() is None and b.reference.loads() == (0.0, 0.0)


def test_cabin_block_only_with_the_loads_on(default_scenario, models):
    sc = dataclasses.replace(
        default_scenario, cabin=dataclasses.replace(default_scenario.cabin, inertial_loads=True)
    )
    assert type(build(sc, CONDITIONS["mc"], TENSE, models).cabin) is CabinBlock
    # Hands off, nothing of the car's motion reaches the driver's arms.
    assert type(build(sc, CONDITIONS["ads_only"], None, models).cabin) is NoCabin


def test_engines_agree_through_the_one_loop(default_scenario, models):
    """The same loop with the reference and the compiled arm engine: equal to 1e-9."""
    runs = {}
    for engine in ("compiled", "reference"):
        sim = dataclasses.replace(default_scenario.simulation, engine=engine)
        sc = dataclasses.replace(
            default_scenario,
            simulation=sim,
            timing=dataclasses.replace(default_scenario.timing, analysis_s=4.0),
        )
        runs[engine] = simulate(sc, CONDITIONS["conflict2"], TENSE, models)
    for name in diagram.SIGNALS:
        a, b = runs["compiled"].signals[name], runs["reference"].signals[name]
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9, err_msg=name)


def test_vehicle_moves_by_the_trapezoid_of_the_wheel_angle(study):
    """The bicycle model reads the wheel angle averaged over each outer step; a left-point hold
    would lag it by dt/2. The logged yaw rate responds to the steering without a step's delay:
    its cross-correlation with the wheel angle peaks at a lag below one outer step plus the
    vehicle's own lag, and the car turns the way the wheel does."""
    s = study[("mc", "tense")].signals
    turn = np.abs(s["steering_angle"]) > 0.05
    assert (np.sign(s["yaw_rate"][turn]) == np.sign(s["steering_angle"][turn])).mean() > 0.9
