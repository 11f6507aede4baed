"""Overtaking reference trace: synthetic shape, interpolation and CSV loading."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from humads_pin.blocks.reference import (
    ANALYSIS_END_S,
    SIM_START_S,
    SyntheticOvertakeParams,
    load_reference_csv,
    save_reference_csv,
    synthetic_overtake,
)
from humads_pin.core.errors import InputError

P = SyntheticOvertakeParams()
TRACE = synthetic_overtake(P)
HEADER = "time_s,speed_mps,lateral_m\n"


def crossing(t: np.ndarray, y: np.ndarray, level: float) -> float:
    """First time a monotone segment of y crosses level (linear interpolation)."""
    i = int(np.flatnonzero((y[:-1] - level) * (y[1:] - level) <= 0)[0])
    return float(t[i] + (level - y[i]) * (t[i + 1] - t[i]) / (y[i + 1] - y[i]))


def test_offset_and_lane_hold():
    assert TRACE.lateral(P.left_change_start_s) == pytest.approx(0.0, abs=1e-9)
    hold = np.linspace(P.left_change_start_s + P.left_change_duration_s, P.right_change_start_s, 50)
    assert np.allclose(TRACE.lateral(hold), 3.5, atol=1e-9)
    assert TRACE.lateral(P.right_change_end_s + 0.5) == pytest.approx(0.0, abs=1e-9)
    assert TRACE.t_start_s == 0.0 and TRACE.t_end_s == pytest.approx(40.0)
    assert TRACE.t_end_s >= ANALYSIS_END_S + 0.5 and TRACE.t_start_s <= SIM_START_S


@pytest.mark.parametrize("side", ["left", "right"])
def test_rise_time_is_minimum_jerk(side):
    # 10-90 % of s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, solved independently of the module.
    def tau_at(level):
        roots = np.roots([6.0, -15.0, 10.0, 0.0, 0.0, -level])
        return float(next(r.real for r in roots if abs(r.imag) < 1e-12 and 0 < r.real < 1))

    fraction = tau_at(0.9) - tau_at(0.1)
    start = P.left_change_start_s if side == "left" else P.right_change_start_s
    duration = P.left_change_duration_s if side == "left" else P.right_change_duration_s
    t = np.linspace(start, start + duration, 20001)
    y = TRACE.lateral(t) / 3.5
    if side == "right":
        y = 1.0 - y
    assert crossing(t, y, 0.9) - crossing(t, y, 0.1) == pytest.approx(fraction * duration, rel=1e-4)
    assert 0.5 * duration < fraction * duration < 0.7 * duration  # ~0.58 T for minimum jerk


def test_speed_profile():
    kmh = 3.6 * TRACE.speed_mps
    assert kmh[0] == pytest.approx(40.0) and kmh[-1] == pytest.approx(55.0)
    assert np.all(np.diff(TRACE.speed_mps) >= -1e-12)
    assert TRACE.speed(P.speed_rise_start_s) == pytest.approx(40.0 / 3.6)


def test_derivatives_are_continuous():
    # A jump in acceleration would show as a jump ~ peak accel (~1 m/s^2) between samples; jerk is
    # <= ~2.2 m/s^3.
    dt = P.sample_period_s
    acc = np.diff(TRACE.lateral_m, 2) / dt**2
    assert np.max(np.abs(np.diff(acc))) < 0.05
    assert np.max(np.abs(np.diff(np.diff(TRACE.speed_mps, 2) / dt**2))) < 0.01
    t = np.linspace(0.0, 40.0, 40001)
    lat = TRACE._lat  # the spline used by lateral(): its 2nd derivative must be continuous too
    assert np.max(np.abs(np.diff(lat(t, 2)))) < 0.01


def test_position_is_integral_of_speed_and_scalar_path_matches():
    assert TRACE.x_m[0] == 0.0
    exact = quad(TRACE.speed, 13.0, 35.0, limit=200)[0]
    assert TRACE.position(35.0) - TRACE.position(13.0) == pytest.approx(exact, rel=1e-10)
    t = np.linspace(0.0, 40.0, 777)
    for f in (TRACE.lateral, TRACE.speed, TRACE.position):
        scalar = np.array([f(float(x)) for x in t])
        assert np.allclose(scalar, f(t), rtol=1e-12, atol=1e-12)
    assert isinstance(TRACE.lateral(20.0), float)


def test_out_of_range_query_raises():
    with pytest.raises(InputError, match="outside the trace"):
        TRACE.lateral(40.5)
    with pytest.raises(InputError, match="outside the trace"):
        TRACE.speed(np.array([1.0, -0.1]))


def test_bad_synthetic_params():
    with pytest.raises(InputError, match="left_change_duration_s"):
        SyntheticOvertakeParams(left_change_duration_s=0.0)
    with pytest.raises(InputError, match="total_duration_s"):
        SyntheticOvertakeParams(total_duration_s=30.0)
    keep_lane = synthetic_overtake(SyntheticOvertakeParams(lane_offset_m=0.0))
    assert np.all(keep_lane.lateral_m == 0.0)


def test_trace_arrays_are_read_only():
    with pytest.raises(ValueError):
        TRACE.lateral_m[0] = 1.0


def test_csv_round_trip(tmp_path):
    path = tmp_path / "ref.csv"
    save_reference_csv(TRACE, path)
    loaded = load_reference_csv(path, min_span_s=22.5)
    for name in ("time_s", "speed_mps", "lateral_m", "x_m"):
        assert np.array_equal(getattr(loaded, name), getattr(TRACE, name))


def test_csv_extra_columns_ignored(tmp_path):
    path = tmp_path / "ref.csv"
    path.write_text(
        "note,lateral_m,time_s,speed_mps\nx,0.0,0.0,10.0\ny,0.5,1.0,11.0\nz,1.0,2.0,12.0\n"
    )
    trace = load_reference_csv(path, min_span_s=2.0)
    assert trace.lateral_m.tolist() == [0.0, 0.5, 1.0] and trace.speed_mps.tolist() == [
        10.0,
        11.0,
        12.0,
    ]


@pytest.mark.parametrize(
    "text, fragment",
    [
        (
            "time_s,speed_mps\n0,10\n1,10\n",
            "missing column(s) lateral_m; expected a header with time_s, speed_mps",
        ),
        ("", "missing column(s) time_s, speed_mps, lateral_m"),
        (HEADER + "0,10,0\n1,abc,0\n", "line 3 column speed_mps: 'abc' is not a finite number"),
        (HEADER + "0,10,0\n1,10,nan\n", "line 3 column lateral_m: 'nan' is not a finite number"),
        (HEADER + "0,inf,0\n1,10,0\n", "line 2 column speed_mps: 'inf' is not a finite number"),
        (HEADER + "0,10,0\n1,10\n", "line 3 column lateral_m: '' is not a finite number"),
        (
            HEADER + "0,10,0\n1,10,0\n1,10,0\n",
            "line 4 time_s=1.0 is not after 1.0; time_s must be strictly increasing",
        ),
        (HEADER + "0,10,0\n", "1 data row(s); at least 2 are required"),
        (HEADER + "0,10,0\n1,0,0\n", "line 3 speed_mps=0.0 is invalid; allowed values are > 0"),
        (HEADER + "0,10,0\n1,10,0\n", "time span 1 s is shorter than the required 5 s"),
    ],
)
def test_bad_csv_raises_input_error(tmp_path, text, fragment):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        load_reference_csv(path, min_span_s=5.0 if "span" in fragment else 0.5)
    message = str(err.value)
    assert fragment in message and str(path) in message and "\n" not in message


def test_missing_file(tmp_path):
    path = tmp_path / "nope.csv"
    with pytest.raises(
        InputError, match="not found; expected a CSV file with columns time_s, speed_mps, lateral_m"
    ):
        load_reference_csv(path, min_span_s=1.0)


def test_grid_samples_are_the_calls_time_by_time():
    """GridSampled.samples (the compiled loop's reference samples) gives, time by time, exactly
    what a call gives: the table on grid points, the function off them."""
    import numpy as np

    from humads_pin.blocks.reference import GridSampled, sample_times

    def f(t):
        return np.sin(1.3 * np.asarray(t)) + 0.1 * np.asarray(t)

    g = GridSampled(f, 13.0, 0.02, 40.0)
    t = 13.0 + (np.arange(1200) * 4) * 0.005  # the loop's t_out, on the grid
    probe = np.concatenate([t, t + 0.5, t + 0.0137, [12.0, 41.0]])  # ahead, off grid, outside
    got = g.samples(probe)
    assert [float(x) for x in got] == [g(float(x)) for x in probe]
    assert [float(x) for x in sample_times(lambda _t: 0.25, probe[:5])] == [0.25] * 5
