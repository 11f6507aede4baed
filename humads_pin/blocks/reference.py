"""The overtaking reference trace: time, speed and lateral position of the ego vehicle.

The paper drives its model with the ego vehicle's recorded speed and lateral position from Naranjo
2008 (PAPER, Sec. IV); those figures were not available, so :func:`synthetic_overtake` builds an
ESTIMATE trace with the same structure, and :func:`load_reference_csv` reads a recorded one instead.

Interpolation: a cubic spline (scipy ``CubicSpline``, not-a-knot ends) through the samples, because
it is C2: the driver's steering reference follows the lateral path, and the motion planner
differentiates that reference twice, so a C1-only interpolant (PCHIP) would make the steering
acceleration jump at every sample. The cost is possible overshoot between noisy samples; smooth a
noisy recording before loading it. Position ``x(t)`` is the exact antiderivative of the speed
spline, so ``x' = V`` holds everywhere (x = 0 at the first sample).

Scalar queries (what the reasoning layer makes every physics step) use a pure-Python Horner
evaluation of the spline pieces, much faster than calling scipy with a scalar; array queries go
through scipy.
"""

from __future__ import annotations

import csv
import functools
import math
from bisect import bisect_right
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from scipy.interpolate import CubicSpline, PPoly

from humads_pin.blocks.reasoning import PathDeviation
from humads_pin.core.errors import InputError, check_positive
from humads_pin.core.table import read_numeric_csv

#: PAPER (Sec. IV.B): the run starts at 13 s of the reference data, 2 s settle the model,
#: 20 s are analysed.
SIM_START_S = 13.0
ANALYSIS_START_S = 15.0
ANALYSIS_END_S = 35.0

#: Column names of a reference CSV file, in this order when written.
CSV_COLUMNS = ("time_s", "speed_mps", "lateral_m")

_RANGE_TOL_S = 1e-9  # float slack at the ends of the valid time range
#: Most samples a synthetic reference may have (3 float64 arrays: 240 MB).
MAX_REFERENCE_SAMPLES = 10_000_000
#: Plausibility bounds of a reference (ESTIMATE, docs/literature.md): road speeds up to
#: 250 km/h and lateral offsets within a few lanes (8 lanes of 3.5 m) of the start lane. Beyond
#: them the driver model has no posture for the steering the trace implies.
MAX_REFERENCE_SPEED_MPS = 250.0 / 3.6
MAX_REFERENCE_LATERAL_M = 28.0


class _ScalarPPoly:
    """Evaluate a scipy PPoly at one float without NumPy overhead (bisect + Horner)."""

    __slots__ = ("_c", "_last", "_x")

    def __init__(self, pp: PPoly) -> None:
        self._x = pp.x.tolist()
        self._c = pp.c.T.tolist()  # one row per piece, highest power first
        self._last = len(self._x) - 2

    def __call__(self, t: float) -> float:
        i = min(max(bisect_right(self._x, t) - 1, 0), self._last)
        d = t - self._x[i]
        acc = 0.0
        for c in self._c[i]:
            acc = acc * d + c
        return acc


@dataclass(frozen=True, eq=False)
class ReferenceTrace:
    """Reference samples (read-only arrays) and their splines; valid on [time_s[0], time_s[-1]]."""

    time_s: np.ndarray  # [s], strictly increasing
    speed_mps: np.ndarray  # [m/s], > 0
    lateral_m: np.ndarray  # [m], left positive
    x_m: np.ndarray = field(init=False)  # [m], integral of speed from time_s[0]
    # Derived in __post_init__: splines (vector and fast scalar forms) and the valid range.
    _lat: CubicSpline = field(init=False, repr=False)
    _spd: CubicSpline = field(init=False, repr=False)
    _pos: PPoly = field(init=False, repr=False)
    _lat1: _ScalarPPoly = field(init=False, repr=False)
    _spd1: _ScalarPPoly = field(init=False, repr=False)
    _pos1: _ScalarPPoly = field(init=False, repr=False)
    _x0: float = field(init=False, repr=False)
    _t0: float = field(init=False, repr=False)
    _t1: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        arrays = {}
        for name in CSV_COLUMNS:
            a = np.array(getattr(self, name), dtype=float)  # a copy, so the caller cannot mutate it
            if a.ndim != 1 or not np.all(np.isfinite(a)):
                raise InputError(
                    f"{name} is invalid: allowed values are a 1-D array of finite numbers"
                )
            a.setflags(write=False)
            arrays[name] = a
        t, v, y = arrays["time_s"], arrays["speed_mps"], arrays["lateral_m"]
        if t.size < 2 or v.size != t.size or y.size != t.size:
            raise InputError(
                f"trace lengths time_s={t.size}, speed_mps={v.size}, lateral_m={y.size} "
                "are invalid: allowed are equal lengths >= 2"
            )
        if np.any(np.diff(t) <= 0.0):
            raise InputError("time_s is invalid: allowed values are strictly increasing")
        if np.any(v <= 0.0):
            raise InputError(f"speed_mps min={float(v.min())!r} is invalid: allowed values are > 0")
        lat, spd = CubicSpline(t, y), CubicSpline(t, v)
        pos = spd.antiderivative()
        x = pos(t) - pos(t[0])
        x.setflags(write=False)
        for name, value in (
            *arrays.items(),
            ("x_m", x),
            ("_lat", lat),
            ("_spd", spd),
            ("_pos", pos),
            ("_lat1", _ScalarPPoly(lat)),
            ("_spd1", _ScalarPPoly(spd)),
            ("_pos1", _ScalarPPoly(pos)),
            ("_x0", float(pos(t[0]))),
            ("_t0", float(t[0])),
            ("_t1", float(t[-1])),
        ):
            object.__setattr__(self, name, value)

    @property
    def t_start_s(self) -> float:
        """First time of the trace [s]."""
        return self._t0

    @property
    def t_end_s(self) -> float:
        """Last time of the trace [s]."""
        return self._t1

    def _check(self, t: float | np.ndarray) -> None:
        lo, hi = float(np.min(t)), float(np.max(t))
        if not (self._t0 - _RANGE_TOL_S <= lo and hi <= self._t1 + _RANGE_TOL_S):
            raise InputError(
                f"reference time {lo if lo < self._t0 else hi!r} s is outside the trace: "
                f"allowed [{self._t0}, {self._t1}] s"
            )

    def _query(self, t: float | np.ndarray, scalar, vector) -> float | np.ndarray:
        """Evaluate at a float (fast pure-Python spline) or an array (scipy), range-checked."""
        if isinstance(t, float | int):
            if not (self._t0 - _RANGE_TOL_S <= t <= self._t1 + _RANGE_TOL_S):
                self._check(t)
            return scalar(t)
        self._check(t)
        return vector(t)

    def lateral(self, t: float | np.ndarray) -> float | np.ndarray:
        """Desired lateral position [m] at reference time ``t`` [s]."""
        return self._query(t, self._lat1, self._lat)

    def speed(self, t: float | np.ndarray) -> float | np.ndarray:
        """Reference speed [m/s] at reference time ``t`` [s]."""
        return self._query(t, self._spd1, self._spd)

    def position(self, t: float | np.ndarray) -> float | np.ndarray:
        """Reference position [m] at ``t`` [s]: integral of speed, 0 at the first sample."""
        return self._query(t, self._pos1, self._pos) - self._x0


@dataclass(frozen=True)
class SyntheticOvertakeParams:
    """ESTIMATE overtaking manoeuvre standing in for Naranjo 2008.

    See docs/literature.md, "Overtaking reference".

    Times are reference time [s]. Durations of the two lane changes are PUBLISHED means (Toledo &
    Zohar 2007: 4.6 +/- 2.3 s left, 4.4 +/- 2.4 s right); everything else is ESTIMATE from the
    description of the run.
    """

    # ESTIMATE: standard highway lane width; the sign gives the direction (left positive).
    lane_offset_m: float = 3.5
    left_change_start_s: float = 17.0  # ESTIMATE: 2 s into the analysis window (15-35 s, PAPER)
    left_change_duration_s: float = 4.6  # PUBLISHED, Toledo & Zohar 2007
    left_lane_time_s: float = 7.0  # ESTIMATE: about 7 s in the passing lane
    right_change_duration_s: float = 4.4  # PUBLISHED, Toledo & Zohar 2007
    initial_speed_mps: float = 40.0 / 3.6  # ESTIMATE: ~40 km/h before the pass
    final_speed_mps: float = 55.0 / 3.6  # ESTIMATE: ~55 km/h after the pass
    # ESTIMATE: speed rises during the pass, from the left change start to the right change start
    # (independent fields: move them together with the lane-change times).
    speed_rise_start_s: float = 17.0
    speed_rise_duration_s: float = 4.6 + 7.0
    total_duration_s: float = 40.0  # covers the 35 s analysis end plus the 0.5 s forward gaze
    sample_period_s: float = 0.01
    #: Blend of both lane changes, a key of LANE_CHANGE_SHAPES. ESTIMATE: minimum jerk (the
    #: paper does not say; docs/validation.md "Sensitivity" compares cosine). The speed rise
    #: is always minimum jerk.
    shape: str = "minimum_jerk"

    def __post_init__(self) -> None:
        if not math.isfinite(self.lane_offset_m):
            raise InputError(
                f"lane_offset_m={self.lane_offset_m!r} is invalid: allowed values are finite"
            )
        if self.shape not in LANE_CHANGE_SHAPES:
            raise InputError(
                f"reference.shape={self.shape!r} is invalid: allowed values are "
                f"{', '.join(LANE_CHANGE_SHAPES)}"
            )
        for name in ("left_change_start_s", "left_lane_time_s", "speed_rise_start_s"):
            check_positive(name, getattr(self, name), allow_zero=True)
        for name in (
            "left_change_duration_s",
            "right_change_duration_s",
            "initial_speed_mps",
            "final_speed_mps",
            "speed_rise_duration_s",
            "total_duration_s",
            "sample_period_s",
        ):
            check_positive(name, getattr(self, name))
        for name, bound in (
            ("lane_offset_m", MAX_REFERENCE_LATERAL_M),
            ("initial_speed_mps", MAX_REFERENCE_SPEED_MPS),
            ("final_speed_mps", MAX_REFERENCE_SPEED_MPS),
        ):
            if abs(getattr(self, name)) > bound:
                raise InputError(
                    f"reference.{name}={getattr(self, name)!r} is implausible: allowed "
                    f"|{name}| <= {bound:.4g}"
                )
        n = self.total_duration_s / self.sample_period_s
        if n > MAX_REFERENCE_SAMPLES:
            raise InputError(
                f"reference.sample_period_s={self.sample_period_s!r} is invalid: "
                f"{n:.3g} samples of total_duration_s={self.total_duration_s:g} s would need "
                f"{n * 3 * 8 / 2**30:.3g} GiB; allowed: >= "
                f"{self.total_duration_s / MAX_REFERENCE_SAMPLES:.3g} s "
                f"({MAX_REFERENCE_SAMPLES:.0e} samples)"
            )
        end = self.right_change_end_s
        if (
            end > self.total_duration_s
            or self.speed_rise_start_s + self.speed_rise_duration_s > self.total_duration_s
        ):
            raise InputError(
                f"total_duration_s={self.total_duration_s!r} is invalid: "
                "allowed values are >= the end of the manoeuvre and of the speed rise"
            )

    @property
    def right_change_start_s(self) -> float:
        """Start of the lane change back to the right [s]."""
        return self.left_change_start_s + self.left_change_duration_s + self.left_lane_time_s

    @property
    def right_change_end_s(self) -> float:
        """End of the lane change back to the right [s]."""
        return self.right_change_start_s + self.right_change_duration_s


def minimum_jerk(tau: np.ndarray) -> np.ndarray:
    """Minimum-jerk blend s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5; 0 before and 1 after [0, 1].

    Zero velocity and acceleration at both ends, so a piecewise path built from it is C2.
    """
    s = np.clip(tau, 0.0, 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def cosine_blend(tau: np.ndarray) -> np.ndarray:
    """Cosine blend s(tau) = (1 - cos(pi tau)) / 2; 0 before and 1 after [0, 1].

    Zero velocity at both ends but a step of acceleration (pi^2 / 2 per unit time squared): the
    path is C1, and its peak lateral acceleration is pi^2/2 = 4.93 against minimum jerk's
    10 / sqrt(3) = 5.77 (per unit offset and duration squared).
    """
    s = np.clip(tau, 0.0, 1.0)
    return 0.5 * (1.0 - np.cos(np.pi * s))


#: Lane-change blends of the synthetic reference (``reference.shape``): name -> s(tau).
LANE_CHANGE_SHAPES = {"minimum_jerk": minimum_jerk, "cosine": cosine_blend}


def synthetic_overtake(params: SyntheticOvertakeParams | None = None) -> ReferenceTrace:
    """ESTIMATE overtaking trace: left change, hold, right change (blend ``params.shape``).

    The same parameters give the same trace object: a trace is immutable (read-only arrays)
    and building one takes ~20 ms, a third of a compiled run, so a sweep builds it once."""
    return _synthetic_overtake(SyntheticOvertakeParams() if params is None else params)


@functools.lru_cache(maxsize=16)
def _synthetic_overtake(p: SyntheticOvertakeParams) -> ReferenceTrace:
    n = round(p.total_duration_s / p.sample_period_s) + 1
    t = np.arange(n) * p.sample_period_s
    blend = LANE_CHANGE_SHAPES[p.shape]
    lateral = p.lane_offset_m * (
        blend((t - p.left_change_start_s) / p.left_change_duration_s)
        - blend((t - p.right_change_start_s) / p.right_change_duration_s)
    )
    speed = p.initial_speed_mps + (p.final_speed_mps - p.initial_speed_mps) * minimum_jerk(
        (t - p.speed_rise_start_s) / p.speed_rise_duration_s
    )
    return ReferenceTrace(time_s=t, speed_mps=speed, lateral_m=lateral)


def save_reference_csv(trace: ReferenceTrace, path: str | Path) -> None:
    """Write ``trace`` as a CSV with header time_s, speed_mps, lateral_m (full float precision)."""
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for row in zip(trace.time_s, trace.speed_mps, trace.lateral_m, strict=True):
            w.writerow([repr(float(v)) for v in row])


def load_reference_csv(path: str | Path, *, min_span_s: float) -> ReferenceTrace:
    """Read a reference trace from CSV: header with time_s, speed_mps, lateral_m; others ignored.

    ``min_span_s`` [s] is the time span the caller needs (e.g. simulated time plus forward gaze).
    Line numbers in error messages count the header as line 1.
    """
    span_needed = check_positive("min_span_s", min_span_s, allow_zero=True)
    cols, lines = read_numeric_csv(path, "reference file", CSV_COLUMNS)
    t, v, y = (cols[c] for c in CSV_COLUMNS)
    if t.size < 2:
        raise InputError(f"reference file {path}: {t.size} data row(s); at least 2 are required")
    bad = np.flatnonzero(np.diff(t) <= 0.0)
    if bad.size:
        k = int(bad[0]) + 1
        raise InputError(
            f"reference file {path}: line {lines[k]} time_s={float(t[k])!r} is not after "
            f"{float(t[k - 1])!r}; time_s must be strictly increasing"
        )
    bad = np.flatnonzero(v <= 0.0)
    if bad.size:
        k = int(bad[0])
        raise InputError(
            f"reference file {path}: line {lines[k]} speed_mps={float(v[k])!r} is invalid; "
            "allowed values are > 0"
        )
    for col, arr, bound in (
        ("speed_mps", v, MAX_REFERENCE_SPEED_MPS),
        ("lateral_m", y, MAX_REFERENCE_LATERAL_M),
    ):
        bad = np.flatnonzero(np.abs(arr) > bound)
        if bad.size:
            k = int(bad[0])
            raise InputError(
                f"reference file {path}: line {lines[k]} column {col}: {float(arr[k]):.6g} is "
                f"implausible; allowed: |{col}| <= {bound:.4g} (a road speed or lane offset)"
            )
    span = float(t[-1] - t[0])
    if span < span_needed:
        raise InputError(
            f"reference file {path}: time span {span:.6g} s is shorter than the required "
            f"{span_needed:.6g} s"
        )
    return ReferenceTrace(time_s=t, speed_mps=v, lateral_m=y)


class GridSampled:
    """A function of time tabulated on the outer-loop grid t0 + i dt; exact on grid points.

    The reasoning layers ask for the reference only at grid times (and T_p ahead, a whole number
    of outer steps for the shipped parameters), so one vectorised spline evaluation replaces
    thousands of scalar ones. Off-grid times fall back to the function itself.
    """

    __slots__ = ("_array", "_f", "_inv_dt", "_t0", "_values")

    def __init__(self, f: Callable[[Any], Any], t0_s: float, dt_s: float, t1_s: float) -> None:
        n = int(math.floor((t1_s - t0_s) / dt_s + 1e-9)) + 1
        self._array = np.asarray(f(t0_s + dt_s * np.arange(n)), dtype=float)
        self._values = self._array.tolist()
        self._f, self._t0, self._inv_dt = f, t0_s, 1.0 / dt_s

    def __call__(self, t: float) -> float:
        """The function's value at time ``t`` [s] (tabulated on grid points)."""
        u = (t - self._t0) * self._inv_dt
        i = round(u)
        if abs(u - i) < 1e-6 and 0 <= i < len(self._values):
            return self._values[i]
        return float(self._f(t))

    def samples(self, t: np.ndarray) -> np.ndarray:
        """The function at every time of ``t`` [s], each exactly as :meth:`__call__` gives it
        (the table on grid points, the function itself off them), without a call per time."""
        u = (t - self._t0) * self._inv_dt
        i = np.rint(u)  # round half to even, as round()
        on = (np.abs(u - i) < 1e-6) & (i >= 0) & (i < self._array.size)
        out = np.empty(t.shape)
        out[on] = self._array[i[on].astype(np.int64)]
        for k in np.flatnonzero(~on).tolist():
            out[k] = float(self._f(float(t[k])))
        return out


def sample_times(f: Callable[[float], float], t: np.ndarray) -> np.ndarray:
    """``f`` at every time of ``t`` [s] as float(f(t_k)) gives it; one table look-up for a
    :class:`GridSampled` (the reference blocks' functions), a call per time otherwise."""
    if isinstance(f, GridSampled):
        return f.samples(t)
    return np.array([float(f(x)) for x in t.tolist()])


class TimeReference(Protocol):
    """A reference schedule against reference time: what both reference blocks offer."""

    @property
    def t_end_s(self) -> float:
        """Last reference time covered [s]."""
        ...

    def lateral(self, t: Any) -> Any:
        """Desired lateral position [m] (or offset from the path) at reference time ``t`` [s]."""
        ...

    def position(self, t: Any) -> Any:
        """Reference longitudinal position (or arc length) [m]."""
        ...

    def speed(self, t: Any) -> Any:
        """Reference speed [m/s]."""
        ...


class RunReference:
    """The reference block of one run (sim/diagram.py ``reference``): the schedule sampled on
    the outer grid, the car's start and the reasonings' paths.

    This implementation is the paper's time-based overtaking reference: no path (eq. 2 compares
    the gaze point with y_ref(t + T_p)), the car starting on the trace.
    ``blocks/road_reference.py`` has the road implementation with the same interface.

    Args:
        schedule: the reference (a :class:`ReferenceTrace`).
        t0_s: reference time of the run's start [s].
        dt_out_s: the outer step [s] (the sampling grid).
        t_end_s: reference time of the run's end plus one outer step [s].
    """

    #: Whether the driver's lateral reasoning is frozen (a distracted driver, road scenarios).
    driver_distracted = False

    def __init__(self, schedule: TimeReference, t0_s: float, dt_out_s: float, t_end_s: float):
        self.schedule = schedule
        self.t0_s = float(t0_s)
        self.t_end_s = float(schedule.t_end_s)
        t1 = min(self.t_end_s, t_end_s + 1.0)
        self.lateral = GridSampled(schedule.lateral, t0_s, dt_out_s, t1)
        self.position = GridSampled(schedule.position, t0_s, dt_out_s, t1)
        self.speed = GridSampled(schedule.speed, t0_s, dt_out_s, t1)

    def initial_state(self) -> dict[str, float]:
        """Keyword arguments of :class:`~humads_pin.blocks.vehicle.Vehicle` at the start."""
        t0 = self.t0_s
        s = self.schedule
        return {
            "speed_mps": float(s.speed(t0)),
            "x_m": float(s.position(t0)),
            "y_m": float(s.lateral(t0)),
        }

    def driver_path(self) -> PathDeviation | None:
        """The driver's path for eq. 2, or None (the time-based reference)."""
        return None

    def ads_path(self, conflicting: bool) -> PathDeviation | None:
        """The ADS's path for eq. 2, or None (the time-based reference)."""
        return None
