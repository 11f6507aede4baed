"""ISO 3888-1 double lane change: cone layout, an ESTIMATE centreline, cone and lane scoring.

Track (BACKGROUND: a secondary source, the open implementation of the standard in Project
Chrono ``demo_VEH_HMMWV_DoubleLaneChange``; the standard's own text was not available), for vehicle
width b: section 1, 15 m long, lane 1.1 b + 0.25 m wide; section 2, 30 m free; section 3, 25 m,
lane 1.2 b + 0.25 m, shifted left; section 4, 25 m free; section 5, 15 m, lane 1.3 b + 0.25 m,
its right boundary in line with section 1's. The shift of section 3 follows Chrono: its right
boundary lies ``lane_offset_m`` = 3.5 m left of section 1's centreline (readings of the figure
differ; this is the one place to change it). Track limits are tangent to the cone bases (as ISO
3888-2 states for its track), so cone centres sit one cone radius outside each lane limit.

Centreline (ESTIMATE): straight through the middle of each gated section and a minimum-jerk
lateral shift ``y = y0 + dy (10 t^3 - 15 t^4 + 6 t^5)`` across each free section, t the fraction
of the section. It is C2 (curvature continuous, zero at the gate edges, so a follower enters each
gate straight), closed form, and the same blend the synthetic overtaking reference uses; its
peak curvature is 5.77 dy / L^2. A real driver cuts the corners using the lane width; the
centreline is only the reference. It is built as a :class:`~humads_pin.blocks.road.SplinePath`
through points every 0.25 m.

Scoring: a rectangular footprint per trajectory sample (cone = disc of ``cone_radius_m``):
cones touched, the smallest cone margin, and the smallest corridor margin (footprint corners to
the lane limits while inside a gated section; a missed gate, e.g. driving straight past section
3, shows as a negative corridor margin). Pass = no cone touched and no corridor violation.
Samples are discrete: at 20 ms and 80 km/h the car moves 0.44 m between samples, much less than
its length, so a cone cannot pass through the footprint unseen, but a margin is only as fine as
the sampling.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from humads_pin.blocks.road import Path, SplinePath
from humads_pin.blocks.vehicle import VehicleParams
from humads_pin.core.errors import InputError, check_positive


@dataclass(frozen=True)
class Iso3888Params:
    """ISO 3888-1 track dimensions; see the module docstring for the sources."""

    # PUBLISHED (Chrono's ISO 3888-1 helper): sections 1-5.
    section_lengths_m: tuple[float, float, float, float, float] = (15.0, 30.0, 25.0, 25.0, 15.0)
    # PUBLISHED (same): lane width = factor * b + 0.25 m in sections 1, 3, 5.
    lane_width_factors: tuple[float, float, float] = (1.1, 1.2, 1.3)
    lane_width_add_m: float = 0.25
    # PUBLISHED (Chrono's reading): section 3 shift, defined as the distance from section 1's
    # centreline to section 3's right lane limit (other readings exist, see docs/road.md).
    lane_offset_m: float = 3.5
    # ESTIMATE: contact radius of a cone base (~0.2 m diameter road cones).
    cone_radius_m: float = 0.1
    # ESTIMATE (Chrono places 3): cones per lane limit per gated section, evenly spaced.
    cones_per_line: int = 3
    # ESTIMATE: straight approach before section 1 and run-out after section 5.
    approach_m: float = 30.0
    runout_m: float = 30.0

    def __post_init__(self) -> None:
        for v in self.section_lengths_m:
            check_positive("section_lengths_m", v)
        for v in self.lane_width_factors:
            check_positive("lane_width_factors", v)
        for name in ("lane_width_add_m", "cone_radius_m", "approach_m", "runout_m"):
            check_positive(name, getattr(self, name), allow_zero=True)
        if not math.isfinite(self.lane_offset_m):
            raise InputError(f"lane_offset_m={self.lane_offset_m!r} is invalid: allowed are finite")
        if not 2 <= self.cones_per_line <= 1000:
            raise InputError(
                f"cones_per_line={self.cones_per_line!r} is invalid: allowed values are 2 to 1000"
            )


@dataclass(frozen=True)
class Gate:
    """A gated section: lane between cone rows, x from ``x_start_m`` to ``x_end_m`` [m]."""

    x_start_m: float
    x_end_m: float
    centre_y_m: float
    width_m: float

    @property
    def left_limit_m(self) -> float:
        """Lateral position of the gate's left lane limit [m]."""
        return self.centre_y_m + 0.5 * self.width_m

    @property
    def right_limit_m(self) -> float:
        """Lateral position of the gate's right lane limit [m]."""
        return self.centre_y_m - 0.5 * self.width_m


@dataclass(frozen=True, eq=False)
class DoubleLaneChange:
    """The track: gates, cone centres (n, 2) [m] with their gate index, and the centreline."""

    gates: tuple[Gate, Gate, Gate]
    cones_xy_m: np.ndarray
    cone_gate: np.ndarray
    cone_radius_m: float
    centreline: Path


@dataclass(frozen=True)
class Footprint:
    """Rectangular plan view of the vehicle body.

    Attributes:
        length_m: Overall length [m].
        width_m: Overall width [m].
        cg_to_front_m: Distance from the CG to the front bumper [m] (0 < . < length).
    """

    length_m: float
    width_m: float
    cg_to_front_m: float

    def __post_init__(self) -> None:
        check_positive("length_m", self.length_m)
        check_positive("width_m", self.width_m)
        check_positive("cg_to_front_m", self.cg_to_front_m)
        if self.cg_to_front_m >= self.length_m:
            raise InputError(
                f"cg_to_front_m={self.cg_to_front_m!r} is invalid: allowed values are < length_m"
            )

    @classmethod
    def from_vehicle(cls, params: VehicleParams) -> Footprint:
        """Footprint of ``params`` with equal front and rear overhangs (ESTIMATE)."""
        overhang = 0.5 * (params.length_m - params.wheelbase_m)
        if overhang <= 0.0:
            raise InputError("length_m is invalid: allowed values are > the wheelbase")
        return cls(params.length_m, params.width_m, params.lf_m + overhang)


def _minimum_jerk(t: np.ndarray) -> np.ndarray:
    s = np.clip(t, 0.0, 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def double_lane_change(
    vehicle_width_m: float,
    *,
    speed_mps: float,
    params: Iso3888Params | None = None,
) -> DoubleLaneChange:
    """Build the ISO 3888-1 track for a vehicle of width ``vehicle_width_m`` [m].

    Section 1 starts at x = ``params.approach_m`` on the x axis (centreline y = 0); the
    centreline starts at x = 0 and runs ``runout_m`` past section 5.

    Args:
        vehicle_width_m: Vehicle width b [m].
        speed_mps: Constant reference speed along the centreline [m/s] (80 km/h in the standard).
        params: Track dimensions.
    """
    p = Iso3888Params() if params is None else params
    b = check_positive("vehicle_width_m", vehicle_width_m)
    l1, l2, l3, l4, l5 = p.section_lengths_m
    w1, w3, w5 = (f * b + p.lane_width_add_m for f in p.lane_width_factors)
    y1 = 0.0
    y3 = p.lane_offset_m + 0.5 * w3
    y5 = -0.5 * w1 + 0.5 * w5  # right limits of sections 1 and 5 in line
    x1 = p.approach_m
    x3 = x1 + l1 + l2
    x5 = x3 + l3 + l4
    gates = (
        Gate(x1, x1 + l1, y1, w1),
        Gate(x3, x3 + l3, y3, w3),
        Gate(x5, x5 + l5, y5, w5),
    )
    cones, owner = [], []
    for k, g in enumerate(gates):
        for x in np.linspace(g.x_start_m, g.x_end_m, p.cones_per_line):
            cones.append((x, g.left_limit_m + p.cone_radius_m))
            cones.append((x, g.right_limit_m - p.cone_radius_m))
            owner += [k, k]
    x_end = x5 + l5 + p.runout_m
    n = math.ceil(x_end / 0.25) + 1
    x = np.linspace(0.0, x_end, n)
    y = (
        y1
        + (y3 - y1) * _minimum_jerk((x - (x1 + l1)) / l2)
        + (y5 - y3) * _minimum_jerk((x - (x3 + l3)) / l4)
    )
    cxy = np.array(cones)
    cxy.setflags(write=False)
    gate_of = np.array(owner)
    gate_of.setflags(write=False)
    return DoubleLaneChange(
        gates=gates,
        cones_xy_m=cxy,
        cone_gate=gate_of,
        cone_radius_m=p.cone_radius_m,
        centreline=SplinePath(x, y, speed=speed_mps, lane_width_m=w1),
    )


def _body_frame(x, y, psi, px, py):
    """Coordinates of points (px, py) in the body frame at (x, y, psi); broadcasting (T, N)."""
    c, s = np.cos(psi)[:, None], np.sin(psi)[:, None]
    dx, dy = px[None, :] - x[:, None], py[None, :] - y[:, None]
    return dx * c + dy * s, -dx * s + dy * c


def _signed_distance_to_box(bx, by, front, rear, half_w):
    """Signed distance from body-frame points to the box [-rear, front] x [-half_w, half_w]."""
    qx = np.maximum(bx - front, -rear - bx)  # > 0 outside in x
    qy = np.abs(by) - half_w
    outside = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0))
    inside = np.minimum(np.maximum(qx, qy), 0.0)
    return outside + inside


@dataclass(frozen=True)
class ConeScore:
    """Result of :func:`score_double_lane_change`.

    Attributes:
        cones_touched: Number of distinct cones the footprint touched.
        touched_indices: Their indices into ``cones_xy_m``.
        min_cone_margin_m: Smallest distance footprint-to-cone minus cone radius [m] (< 0 hit).
        min_corridor_margin_m: Smallest distance of a footprint corner inside the lane limits of
            the gated section it is in [m] (< 0: outside the lane, e.g. a missed gate).
        gate_margins_m: Smallest corridor margin per gate [m] (NaN if never inside it).
        passed: No cone touched and the corridor margin >= 0.
    """

    cones_touched: int
    touched_indices: tuple[int, ...]
    min_cone_margin_m: float
    min_corridor_margin_m: float
    gate_margins_m: tuple[float, float, float]
    passed: bool


def score_double_lane_change(
    track: DoubleLaneChange,
    x_m: np.ndarray,
    y_m: np.ndarray,
    psi_rad: np.ndarray,
    footprint: Footprint,
) -> ConeScore:
    """Score a trajectory of the CG (x, y [m], heading psi [rad]) on the track.

    Args:
        track: The track from :func:`double_lane_change`.
        x_m: CG x samples [m].
        y_m: CG y samples [m].
        psi_rad: Heading samples [rad] (body axis; side slip does not turn the body).
        footprint: Body rectangle.
    """
    x, y, psi = (np.atleast_1d(np.asarray(a, dtype=float)) for a in (x_m, y_m, psi_rad))
    if not (x.shape == y.shape == psi.shape) or x.ndim != 1 or x.size == 0:
        raise InputError("x_m, y_m, psi_rad are invalid: allowed are 1-D arrays of equal length")
    front = footprint.cg_to_front_m
    rear = footprint.length_m - front
    hw = 0.5 * footprint.width_m
    cx, cy = track.cones_xy_m[:, 0], track.cones_xy_m[:, 1]
    bx, by = _body_frame(x, y, psi, cx, cy)
    margin = _signed_distance_to_box(bx, by, front, rear, hw) - track.cone_radius_m  # (T, C)
    touched = np.flatnonzero(np.any(margin < 0.0, axis=0))
    # Corners in the road frame: (T, 4).
    lx = np.array([front, front, -rear, -rear])
    ly = np.array([hw, -hw, hw, -hw])
    c, s = np.cos(psi)[:, None], np.sin(psi)[:, None]
    kx = x[:, None] + lx * c - ly * s
    ky = y[:, None] + lx * s + ly * c
    gate_margins = []
    for g in track.gates:
        inside = (kx >= g.x_start_m) & (kx <= g.x_end_m)
        m = np.minimum(g.left_limit_m - ky, ky - g.right_limit_m)
        gate_margins.append(float(np.min(m[inside])) if np.any(inside) else math.nan)
    finite = [m for m in gate_margins if not math.isnan(m)]
    corridor = min(finite) if finite else math.inf
    return ConeScore(
        cones_touched=int(touched.size),
        touched_indices=tuple(int(i) for i in touched),
        min_cone_margin_m=float(np.min(margin)),
        min_corridor_margin_m=corridor,
        gate_margins_m=(gate_margins[0], gate_margins[1], gate_margins[2]),
        passed=touched.size == 0 and corridor >= 0.0,
    )


# --------------------------------------------------------------------------------------------
# Lane departure (Euro NCAP LSS style)


@dataclass(frozen=True)
class LaneSupportLimits:
    """Lane-departure pass limits, distance beyond the inner edge of the line [m].

    BACKGROUND (secondary sources; the Euro NCAP LSS test protocol v2/v4 itself was not read):
    lane keep assist passes if the outer edge of the front tyre does not cross the inner edge of
    the lane marking by more than 0.3 m; emergency lane keeping toward a road edge without a
    line: 0.1 m. The measurement point (outer edge of the front tyre) is as described by OxTS
    for the LSS tests.
    """

    lka_max_crossing_m: float = 0.3  # BACKGROUND, Euro NCAP LSS (secondary)
    elk_road_edge_max_crossing_m: float = 0.1  # BACKGROUND, Euro NCAP LSS (secondary)
    # ESTIMATE: outer edge of a front tyre ~0.1 m inside the body side (track ~1.6 m + tyre
    # width ~0.2 m on a ~1.8 m wide car).
    tyre_inset_from_body_m: float = 0.1


def front_tyre_points(
    x_m: np.ndarray | float,
    y_m: np.ndarray | float,
    psi_rad: np.ndarray | float,
    params: VehicleParams,
    limits: LaneSupportLimits | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Outer edges of the left and right front tyres: (x_left, y_left, x_right, y_right) [m].

    The points are at the front axle (l_f ahead of the CG) and ``width_m / 2 - tyre_inset`` to
    either side.
    """
    lim = LaneSupportLimits() if limits is None else limits
    x, y, psi = (np.asarray(a, dtype=float) for a in (x_m, y_m, psi_rad))
    a = params.lf_m
    h = 0.5 * params.width_m - lim.tyre_inset_from_body_m
    c, s = np.cos(psi), np.sin(psi)
    return x + a * c - h * s, y + a * s + h * c, x + a * c + h * s, y + a * s - h * c


def lane_crossing_m(
    path: Path,
    x_m: np.ndarray | float,
    y_m: np.ndarray | float,
    psi_rad: np.ndarray | float,
    params: VehicleParams,
    limits: LaneSupportLimits | None = None,
) -> np.ndarray | float:
    """Distance the outer front tyre edge is beyond the lane edge [m]: > 0 outside the lane.

    The lane is ``path.lane_width(s)`` wide, centred on the path; the edge is the inner edge of
    the marking. Returns the larger of the left and right crossings per sample (negative: the
    smallest clearance inside the lane). Compare with ``LaneSupportLimits.lka_max_crossing_m``.
    """
    xl, yl, xr, yr = front_tyre_points(x_m, y_m, psi_rad, params, limits)
    sl, dl = path.frenet(xl, yl)
    sr, dr = path.frenet(xr, yr)
    out = np.maximum(
        np.asarray(dl) - 0.5 * np.asarray(path.lane_width(sl)),
        -np.asarray(dr) - 0.5 * np.asarray(path.lane_width(sr)),
    )
    return float(out) if np.ndim(out) == 0 else out
