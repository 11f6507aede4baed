"""Road geometry, Frenet projection, ISO 3888-1 scoring, external loads: closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import fresnel

from humads_pin.blocks.crosswind import CrosswindGust
from humads_pin.blocks.iso3888 import (
    Footprint,
    Iso3888Params,
    LaneSupportLimits,
    double_lane_change,
    lane_crossing_m,
    score_double_lane_change,
)
from humads_pin.blocks.road import (
    Arc,
    Clothoid,
    SpeedProfile,
    Straight,
    build_path,
    load_path_csv,
    path_from_points,
    predicted_deviation,
)
from humads_pin.blocks.vehicle import Vehicle, VehicleParams, cruise_pedal_pct
from humads_pin.core.errors import InputError

# ---------------------------------------------------------------------------------- paths


def test_straight_x_axis_frenet_is_exactly_x_y():
    path = build_path([Straight(200.0)], speed=20.0)
    rng = np.random.default_rng(1)
    x, y = rng.uniform(0.0, 200.0, 500), rng.uniform(-4.0, 4.0, 500)
    s, d = path.frenet(x, y)
    assert np.array_equal(s, x) and np.array_equal(d, y)  # bit for bit: today's lateral error
    assert path.frenet(12.3, -0.7) == (12.3, -0.7)
    # Beyond the ends the path continues straight.
    s, d = path.frenet(np.array([-20.0, 230.0]), np.array([1.0, -2.0]))
    assert np.allclose(s, [-20.0, 230.0], atol=1e-12) and np.array_equal(d, [1.0, -2.0])


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_arc_frenet_closed_form(sign):
    r_m = 40.0
    path = build_path([Arc(120.0, sign / r_m)], speed=15.0)
    centre = np.array([0.0, sign * r_m])  # start at the origin heading +x
    th = np.linspace(0.02, 120.0 / r_m - 0.02, 40)
    for rad in (35.0, 40.3, 46.0):
        p = centre[:, None] + rad * np.vstack([np.sin(th), -sign * np.cos(th)])
        s, d = path.frenet(p[0], p[1])
        # Left arc: d = R - |p - c|; right arc (centre on the right): d = |p - c| - R.
        assert np.allclose(d, sign * (r_m - np.hypot(*(p - centre[:, None]))), atol=1e-9)
        assert np.allclose(s, r_m * th, atol=1e-9)
    x, y, psi, kappa = path.pose(60.0)
    assert psi == pytest.approx(sign * 60.0 / r_m, abs=1e-14) and kappa == sign / r_m
    assert (x, y) == pytest.approx((r_m * math.sin(1.5), sign * r_m * (1 - math.cos(1.5))))


def test_clothoid_endpoint_fresnel_and_quadrature():
    # Pure clothoid from a straight: x + i y = sqrt(pi/c) (C + i S)(L sqrt(c/pi)).
    length, k1 = 60.0, 0.05
    c = k1 / length
    path = build_path([Clothoid(length, 0.0, k1)], speed=20.0)
    s_f, c_f = fresnel(length * math.sqrt(c / math.pi))
    x, y, psi, kappa = path.pose(length)
    assert x == pytest.approx(math.sqrt(math.pi / c) * c_f, abs=1e-10)
    assert y == pytest.approx(math.sqrt(math.pi / c) * s_f, abs=1e-10)
    assert psi == pytest.approx(0.5 * c * length**2, abs=1e-14) and kappa == pytest.approx(k1)
    # General clothoid (non-zero start curvature, sign change) against adaptive quadrature.
    k0, k1, length, psi0 = 0.03, -0.02, 80.0, 0.4
    path = build_path([Clothoid(length, k0, k1)], speed=20.0, x0_m=5.0, y0_m=-2.0, psi0_rad=psi0)
    cc = (k1 - k0) / length

    def ang(u):
        return psi0 + k0 * u + 0.5 * cc * u * u

    qx = 5.0 + quad(lambda u: math.cos(ang(u)), 0, length, epsabs=1e-14, limit=200)[0]
    qy = -2.0 + quad(lambda u: math.sin(ang(u)), 0, length, epsabs=1e-14, limit=200)[0]
    x, y, _, _ = path.pose(length)
    assert abs(x - qx) < 1e-10 and abs(y - qy) < 1e-10


def test_joints_are_continuous_and_round_trip():
    segs = [
        Straight(20.0),
        Clothoid(30.0, 0.0, 0.02),
        Arc(40.0, 0.02),
        Clothoid(25.0, 0.02, -0.015),
        Arc(30.0, -0.015, lane_width_m=3.0),
        Straight(10.0),
    ]
    path = build_path(segs, speed=SpeedProfile((0.0, 100.0), (10.0, 20.0)), lane_width_m=3.75)
    joints = np.cumsum([g.length_m for g in segs])[:-1]
    eps = 1e-9
    before = np.array(path.pose(joints - eps))
    after = np.array(path.pose(joints + eps))
    assert np.allclose(before[:3], after[:3], atol=1e-8)  # position and heading continuous
    # Curvature continuous at the clothoid joints (the last joint, arc -> straight, jumps).
    assert np.allclose(before[3][:4], after[3][:4], atol=1e-9)
    assert before[3][4] == -0.015 and after[3][4] == 0.0
    # Heading is the integral of curvature: psi(L) = sum of k0 L + (k1 - k0) L / 2.
    total = sum(0.5 * (g.start_curvature_per_m + g.end_curvature_per_m) * g.length_m for g in segs)
    assert path.heading(path.length_m) == pytest.approx(total, abs=1e-13)
    # d(position)/ds is the unit heading vector (finite differences).
    s = np.linspace(1.0, path.length_m - 1.0, 200)
    h = 1e-5
    xp, yp = path.point(s + h)
    xm, ym = path.point(s - h)
    psi = path.heading(s)
    assert np.allclose((xp - xm) / (2 * h), np.cos(psi), atol=1e-8)
    assert np.allclose((yp - ym) / (2 * h), np.sin(psi), atol=1e-8)
    # Round trip (s, d) -> point -> frenet.
    d = np.linspace(-2.0, 2.0, s.size)
    s2, d2 = path.frenet(*path.point(s, d))
    assert np.allclose(s2, s, atol=1e-9) and np.allclose(d2, d, atol=1e-9)
    # With a guess, one point at a time (the 20 ms use).
    for sk, dk in zip(s[::20], d[::20], strict=True):
        sg, dg = path.frenet(*path.point(sk, dk), sk + 0.3)
        assert sg == pytest.approx(sk, abs=1e-9) and dg == pytest.approx(dk, abs=1e-9)
    assert path.lane_width(10.0) == 3.75 and path.lane_width(130.0) == 3.0
    assert path.speed(50.0) == pytest.approx(15.0) and path.speed(500.0) == 20.0


def test_guess_keeps_the_branch_on_a_hairpin():
    # A U-turn: points between the two legs are closer to the other leg than to the guess's.
    path = build_path([Straight(50.0), Arc(math.pi * 5.0, 0.2), Straight(50.0)], speed=10.0)
    # On the first leg at s = 10, d = +4.9: the return leg (y = 10) is only 5.1 m away.
    s, d = path.frenet(10.0, 4.9, 10.0)
    assert s == pytest.approx(10.0) and d == pytest.approx(4.9)
    s, d = path.frenet(10.0, 5.2)  # no guess: the nearest leg is the return leg (heading pi)
    assert s == pytest.approx(50.0 + 5.0 * math.pi + 40.0) and d == pytest.approx(4.8)


def test_spline_path_of_a_circle_recovers_radius_and_arc_length():
    r_m = 30.0
    th = np.linspace(0.0, 2.5, 301)
    path = path_from_points(r_m * np.sin(th), r_m * (1 - np.cos(th)), speed=12.0)
    assert path.length_m == pytest.approx(2.5 * r_m, rel=1e-8)
    s = np.linspace(2.0, path.length_m - 2.0, 50)
    assert np.allclose(path.curvature(s), 1.0 / r_m, rtol=1e-5)
    assert np.allclose(path.heading(s), s / r_m, atol=1e-7)
    p = np.vstack([27.0 * np.sin(th[20:-20]), r_m - 27.0 * np.cos(th[20:-20])])
    _, d = path.frenet(p[0], p[1])
    assert np.allclose(d, 3.0, atol=1e-7)


def test_csv_path_and_bad_csvs(tmp_path):
    good = tmp_path / "p.csv"
    x = np.linspace(0.0, 50.0, 26)
    rows = "\n".join(f"{a!r},{0.01 * a * a!r},{10.0 + 0.1 * a!r}" for a in x.tolist())
    good.write_text("x_m,y_m,speed_mps\n" + rows + "\n", encoding="utf-8")
    path = load_path_csv(good)
    assert path.speed(0.0) == pytest.approx(10.0)
    # y = 0.01 x^2: curvature 0.02 / (1 + (0.02 x)^2)^1.5 at the foot of x = 20.
    s, _ = path.frenet(20.0, 4.0)
    assert path.curvature(s) == pytest.approx(0.02 / (1 + 0.4**2) ** 1.5, rel=1e-3)
    cases = {
        "x_m,speed_mps\n1,2\n": "missing column(s) y_m",
        "x_m,y_m\n0,0\n1,abc\n": "line 3 column y_m: 'abc'",
        "x_m,y_m\n0,0\n0,0\n": "line 3 repeats the point of line 2",
        "x_m,y_m,speed_mps\n0,0,1\n1,0,-2\n": "line 3 column speed_mps",
        "x_m,y_m\n0,0\n": "1 data row(s)",
    }
    for k, (text, msg) in enumerate(cases.items()):
        f = tmp_path / f"bad{k}.csv"
        f.write_text(text, encoding="utf-8")
        with pytest.raises(InputError, match=msg.replace("(", r"\(").replace(")", r"\)")) as e:
            load_path_csv(f, speed_mps=10.0)
        assert str(f) in str(e.value) and "\n" not in str(e.value)
    nospeed = tmp_path / "nospeed.csv"
    nospeed.write_text("x_m,y_m\n0,0\n1,0\n", encoding="utf-8")
    with pytest.raises(InputError, match="no speed_mps column"):
        load_path_csv(nospeed)
    assert load_path_csv(nospeed, speed_mps=7.0).speed(0.5) == 7.0
    with pytest.raises(InputError, match="not found"):
        load_path_csv(tmp_path / "missing.csv", speed_mps=1.0)


def test_predicted_deviation_reduces_to_abe_form_on_a_straight():
    y_ref = 1.3
    path = build_path([Straight(500.0)], speed=20.0, y0_m=y_ref)
    tp, v = 0.5, 20.0
    rng = np.random.default_rng(3)
    for _ in range(200):
        x, y = rng.uniform(50, 400), rng.uniform(-1, 3)
        psi, beta = rng.uniform(-0.1, 0.1), rng.uniform(-0.03, 0.03)
        theta = psi + beta
        today = y_ref - (y + tp * v * (beta + psi))
        got = predicted_deviation(path, x, y, psi, beta, v, tp)
        assert abs(got - today) <= tp * v * abs(theta) ** 3 / 6.0 + 1e-12
    # A desired offset shifts it one for one.
    assert predicted_deviation(path, 100.0, 0.0, 0.0, 0.0, v, tp, offset_m=0.5) == pytest.approx(
        y_ref + 0.5
    )


def test_predicted_deviation_on_an_arc_is_the_gaze_point_offset():
    r_m = 50.0
    path = build_path([Arc(150.0, 1.0 / r_m)], speed=15.0)
    # On the path, tangent to it: the gaze point is T_p V along the tangent, outside the circle.
    s0 = 40.0
    x, y, psi, _ = path.pose(s0)
    reach = 0.5 * 15.0
    got = predicted_deviation(path, x, y, psi, 0.0, 15.0, 0.5, s_guess_m=s0 + reach)
    assert got == pytest.approx(math.hypot(r_m, reach) - r_m, abs=1e-9)  # steer left, > 0


def test_bad_segments():
    with pytest.raises(InputError):
        Straight(0.0)
    with pytest.raises(InputError):
        Arc(10.0, math.inf)
    with pytest.raises(InputError):
        build_path([], speed=10.0)
    with pytest.raises(InputError):
        SpeedProfile((0.0, 0.0), (1.0, 2.0))


# ---------------------------------------------------------------------------------- ISO 3888-1


B = 1.8
TRACK = double_lane_change(B, speed_mps=80 / 3.6)


def test_track_dimensions():
    g1, g3, g5 = TRACK.gates
    assert (g1.width_m, g3.width_m, g5.width_m) == pytest.approx(
        (1.1 * B + 0.25, 1.2 * B + 0.25, 1.3 * B + 0.25)
    )
    assert g1.x_end_m - g1.x_start_m == 15 and g3.x_start_m - g1.x_end_m == 30
    assert g3.x_end_m - g3.x_start_m == 25 and g5.x_start_m - g3.x_end_m == 25
    assert g5.x_end_m - g5.x_start_m == 15
    assert g3.right_limit_m == pytest.approx(3.5) and g5.right_limit_m == g1.right_limit_m
    assert TRACK.cones_xy_m.shape == (18, 2)
    # The centreline is straight through each gate's middle.
    for g in TRACK.gates:
        s, _ = TRACK.centreline.frenet(np.array([g.x_start_m, g.x_end_m]), np.zeros(2))
        _, y, psi, _ = TRACK.centreline.pose(s)
        assert np.allclose(y, g.centre_y_m, atol=1e-6) and np.allclose(psi, 0.0, atol=1e-6)


_AGREE_PATHS = {
    "straight": lambda: build_path([Straight(50.0)], speed=10.0, x0_m=1.0, y0_m=-2.0, psi0_rad=0.3),
    "arc_left": lambda: build_path([Arc(40.0, 1 / 25)], speed=10.0),
    "arc_right": lambda: build_path([Arc(40.0, -1 / 15)], speed=10.0, psi0_rad=1.0),
    "clothoid": lambda: build_path([Clothoid(60.0, -0.02, 0.05)], speed=10.0, psi0_rad=-0.4),
    "mixed": lambda: build_path(
        [
            Straight(20.0),
            Clothoid(15.0, 0.0, 0.04),
            Arc(30.0, 0.04),
            Clothoid(15.0, 0.04, -0.02),
            Arc(10.0, -0.02),
            Straight(10.0),
        ],
        speed=10.0,
        x0_m=3.0,
        psi0_rad=0.2,
    ),
    "spline": lambda: path_from_points(
        np.linspace(0.0, 60.0, 25), 5.0 * np.sin(np.linspace(0.0, 60.0, 25) / 10.0), speed=10.0
    ),
    "iso3888": lambda: TRACK.centreline,
}


@pytest.mark.parametrize("name", sorted(_AGREE_PATHS))
def test_scalar_frenet_agrees_with_the_array_path(name):
    # The scalar fast path (Python floats) must reproduce the array path (the reference) to
    # 1e-9 m near and far from the path and beyond both ends, with and without a guess.
    path = _AGREE_PATHS[name]()
    rng = np.random.default_rng(sorted(_AGREE_PATHS).index(name))
    n = 150
    length = path.length_m
    s = rng.uniform(-0.3 * length, 1.3 * length, n)
    d = np.concatenate([rng.uniform(-1.0, 1.0, n // 2), rng.uniform(-8.0, 8.0, n - n // 2)])
    x, y = path.point(s, d)
    guesses = (None, s + rng.normal(0.0, 1.0, n), s + rng.uniform(-30.0, 30.0, n))
    worst = 0.0
    for g in guesses:
        sa, da = path.frenet(x, y, g)
        for k in range(n):
            gk = None if g is None else float(g[k])
            s1, d1 = path.frenet(float(x[k]), float(y[k]), gk)
            assert type(s1) is float and type(d1) is float
            worst = max(worst, abs(s1 - sa[k]), abs(d1 - da[k]))
    assert worst < 1e-9
    # NumPy scalars take the same fast path.
    assert path.frenet(np.float64(x[0]), np.float64(y[0]), np.float64(s[0])) == path.frenet(
        float(x[0]), float(y[0]), float(s[0])
    )


def test_narrow_car_on_gate_centres_passes_with_closed_form_margins():
    car = Footprint(length_m=1.0, width_m=1.0, cg_to_front_m=0.5)
    xs, ys = [], []
    for g in TRACK.gates:  # samples with the whole footprint inside each gate, heading 0
        x = np.linspace(g.x_start_m + 0.5, g.x_end_m - 0.5, 30)
        xs.append(x)
        ys.append(np.full_like(x, g.centre_y_m))
    x, y = np.concatenate(xs), np.concatenate(ys)
    score = score_double_lane_change(TRACK, x, y, np.zeros_like(x), car)
    expected = [(g.width_m - 1.0) / 2.0 for g in TRACK.gates]
    assert score.passed and score.cones_touched == 0
    assert score.gate_margins_m == pytest.approx(expected, abs=1e-12)
    # Nearest cone: the end cones of gate 1, lateral gap (w1 - 1)/2 (limits tangent to cones).
    assert score.min_cone_margin_m == pytest.approx(expected[0], abs=1e-12)
    # Driving the whole centreline (heading = path heading) a rotated body cuts in a little.
    s = np.arange(0.0, TRACK.centreline.length_m, 0.1)
    cx, cy, cpsi, _ = TRACK.centreline.pose(s)
    full = score_double_lane_change(TRACK, cx, cy, cpsi, car)
    assert full.passed and 0.9 * expected[0] < full.min_corridor_margin_m <= expected[0] + 1e-9


def test_straight_through_car_fails_at_the_offset_gate():
    car = Footprint.from_vehicle(VehicleParams())
    x = np.arange(0.0, 200.0, 0.2)
    score = score_double_lane_change(TRACK, x, np.zeros_like(x), np.zeros_like(x), car)
    assert not score.passed
    g3 = TRACK.gates[1]
    assert score.gate_margins_m[1] == pytest.approx(-(g3.right_limit_m + 0.9))
    # A car whose path runs through section 3's right cone row knocks those cones down.
    y = np.where((x > 60) & (x < 110), 3.5, 0.0)
    hit = score_double_lane_change(TRACK, x, y, np.zeros_like(x), car)
    assert hit.cones_touched == 3 and set(TRACK.cone_gate[list(hit.touched_indices)]) == {1}


def test_lane_crossing_closed_form():
    p = VehicleParams()
    lim = LaneSupportLimits()
    path = build_path([Straight(300.0)], speed=20.0, lane_width_m=3.5)
    half_tyre = 0.5 * p.width_m - lim.tyre_inset_from_body_m
    # Straight ahead at lateral offset y: crossing = y + half_tyre - 1.75.
    for y in (0.0, 0.5, 1.2):
        assert lane_crossing_m(path, 100.0, y, 0.0, p) == pytest.approx(y + half_tyre - 1.75)
    # Yawed by psi: front tyre at y + lf sin psi + half_tyre cos psi.
    psi = 0.05
    expect = 0.3 + p.lf_m * math.sin(psi) + half_tyre * math.cos(psi) - 1.75
    assert lane_crossing_m(path, 100.0, 0.3, psi, p) == pytest.approx(expect, abs=1e-12)
    assert lim.lka_max_crossing_m == 0.3


# ---------------------------------------------------------------------------------- vehicle


def test_zero_gust_reproduces_the_old_trajectory_bit_for_bit():
    # Final state after this manoeuvre, from bicycle.py before external loads existed (d89b377).
    old = [
        "0x1.e0689e4313b92p+6",
        "0x1.2a3edc280eaa3p+4",
        "0x1.e4182558e668dp-3",
        "-0x1.2a7ca61b28478p-16",
        "0x1.71270c396de22p-3",
        "0x1.0cb71eabb49f4p+4",
    ]
    for kw in ({}, {"lateral_force_n": 0.0, "yaw_moment_nm": 0.0}):
        veh = Vehicle(VehicleParams(), speed_mps=15.0, psi_rad=0.05)
        for k in range(1500):
            t = k * 0.005
            veh.step(0.005, 0.8 * math.sin(2.0 * t), 20.0 * math.sin(0.5 * t) + 5.0, **kw)
        assert [v.hex() for v in veh.state.tolist()] == old


@pytest.mark.parametrize(("force", "moment"), [(800.0, 0.0), (0.0, 500.0), (-600.0, 240.0)])
def test_steady_lateral_force_closed_form(force, moment):
    p = VehicleParams()
    v = 20.0
    m, lf, lr = p.mass_kg, p.lf_m, p.lr_m  # I_z drops out of the steady state
    kf, kr = 2 * p.cornering_stiffness_front_n_per_rad, 2 * p.cornering_stiffness_rear_n_per_rad
    # Steady state of m V (beta' + r) = -Kf (beta + lf r/V) - Kr (beta - lr r/V) + F and
    # Iz r' = -lf Kf (beta + lf r/V) + lr Kr (beta - lr r/V) + M, with beta' = r' = 0:
    a = np.array(
        [
            [kf + kr, m * v + (lf * kf - lr * kr) / v],
            [lf * kf - lr * kr, (lf * lf * kf + lr * lr * kr) / v],
        ]
    )
    beta_ss, r_ss = np.linalg.solve(a, [force, moment])
    veh = Vehicle(p, speed_mps=v)
    pedal = cruise_pedal_pct(p, v)
    for _ in range(3000):
        veh.step(0.002, 0.0, pedal, lateral_force_n=force, yaw_moment_nm=moment)
    assert veh.speed_mps == pytest.approx(v, rel=1e-9)
    assert veh.beta_rad == pytest.approx(beta_ss, rel=1e-6, abs=1e-12)
    assert veh.yaw_rate_radps == pytest.approx(r_ss, rel=1e-6, abs=1e-12)
    # Steady: beta' = 0 so a_y = V r.
    assert veh.lateral_acceleration_mps2(0.0, lateral_force_n=force) == pytest.approx(
        v * r_ss, rel=1e-6, abs=1e-9
    )


def test_lateral_acceleration_is_v_times_beta_dot_plus_r():
    p = VehicleParams()
    veh = Vehicle(p, speed_mps=18.0, beta_rad=0.01, yaw_rate_radps=0.1)
    rates = veh.derivatives(veh.state, 0.5, 10.0, lateral_force_n=300.0)
    expected = 18.0 * (rates[3] + 0.1)
    assert veh.lateral_acceleration_mps2(0.5, lateral_force_n=300.0) == pytest.approx(expected)


def test_gust_envelope():
    g = CrosswindGust(start_m=10.0, length_m=20.0, lateral_force_n=500.0, yaw_moment_nm=100.0)
    assert g.loads(9.9) == (0.0, 0.0) and g.loads(30.1) == (0.0, 0.0)
    assert g.loads(20.0) == (500.0, 100.0)
    assert g.envelope(11.0) == pytest.approx(0.5) and g.envelope(29.0) == pytest.approx(0.5)
    # C1 ramp: slope zero at both ramp ends.
    h = 1e-6
    assert (g.envelope(12.0 + h) - g.envelope(12.0 - h)) / (2 * h) == pytest.approx(0, abs=1e-5)
    with pytest.raises(InputError):
        CrosswindGust(length_m=3.0, ramp_m=2.0)
    _ = Iso3888Params()  # defaults construct
