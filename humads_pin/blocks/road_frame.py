"""The road frame of one agent (the driver or the ADS), computed once per outer step for its
task reasoning, its steering law and the ADS plug-in's observation.

Two frames, one interface (:class:`RoadFrameSource`):

- :class:`PathRoadFrame`: a road scenario's path (blocks/road.py). The arc length ``s`` is the
  foot of the perpendicular from the car's CG to the path, the offset ``d`` is signed along the
  path's left normal, the heading error is the car's heading minus the path's at ``s``, and the
  curvature is the path's at ``s`` and at a preview distance ahead along it. The agent's desired
  line is the path shifted by a constant offset (``[road] driver_offset_m``, or the ADS's).
- :class:`StraightRoadFrame`: the paper's overtaking study, whose road is straight along the
  world x axis with its reference line at y = 0 (the lane the car starts in): ``s = x``,
  ``d = y``, the heading error is the heading, the curvature 0, and the desired line is the
  time-based lateral reference y_d(t) (the overtaking manoeuvre), not a fixed offset.

Frames and units: *world* is the fixed road plane (x forward at the start, y to the left, heading
psi counter-clockwise from x); *road* is (s [m] along the path, d [m] to its left). Every angle is
in rad, left positive.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple, Protocol

from humads_pin.blocks.road import Path
from humads_pin.kernels.reasoning import predicted_offset as _predicted_kernel

__all__ = [
    "NAN_FRAME",
    "PathRoadFrame",
    "RoadFrame",
    "RoadFrameSource",
    "StraightRoadFrame",
    "wrap_angle",
]

# Eq. 2's y* kernel's Python source (the compiled loop inlines the kernel itself).
_predicted_offset = _predicted_kernel.py_func


class RoadFrame(NamedTuple):
    """Where the car is in the road frame at one outer step (floats only)."""

    #: Arc length of the CG's foot point along the agent's path (road frame) [m].
    s_m: float
    #: Signed lateral offset of the CG from the path's reference line, left positive [m].
    offset_m: float
    #: Heading error: the car's heading minus the path's tangent at ``s``, in (-pi, pi] [rad].
    heading_error_rad: float
    #: Path curvature at ``s`` [1/m], left positive.
    curvature_per_m: float
    #: The preview distance ahead along the path [m] (the agent's gaze time T_p times speed).
    preview_distance_m: float
    #: Path curvature at ``s + preview_distance_m`` [1/m].
    preview_curvature_per_m: float
    #: The agent's desired lateral offset from the reference line now [m] (road frame).
    target_offset_m: float


#: Before the first update, and for agents without a frame.
NAN_FRAME = RoadFrame(*(math.nan,) * 7)


def wrap_angle(a: float) -> float:
    """``a`` [rad] wrapped to (-pi, pi]."""
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


class RoadFrameSource(Protocol):
    """What a road frame gives the task reasoning and the steering laws."""

    #: The last frame computed (:data:`NAN_FRAME` before the first update).
    frame: RoadFrame

    def update(
        self,
        t_ref_s: float,
        x_m: float,
        y_m: float,
        psi_rad: float,
        speed_mps: float,
        preview_s: float,
    ) -> RoadFrame:
        """The frame of the car at reference time ``t_ref_s`` [s] from its world pose (x, y
        [m], heading psi [rad]) and speed [m/s]; ``preview_s`` [s] times the speed is the
        preview distance. Stores it (``frame``) and the pose for the queries below."""
        ...

    def target_offset_m(self, t_ref_s: float) -> float:
        """The desired lateral offset from the reference line [m] at reference time [s]."""
        ...

    def predicted_offset_m(self, beta_rad: float, gaze_s: float) -> float:
        """Road-frame offset [m] of the point ``gaze_s`` [s] ahead on the car's current course
        (heading plus side slip ``beta_rad``) at its speed: eq. 2's y*."""
        ...

    def desired_point(self, distance_m: float, t_ref_s: float) -> tuple[float, float]:
        """World (x, y) [m] of the desired line ``distance_m`` [m] ahead of the car's foot
        point along the path, at reference time ``t_ref_s`` [s]."""
        ...

    def curvature_ahead(self, distance_m: float) -> float:
        """Path curvature [1/m] ``distance_m`` [m] ahead of the car's foot point."""
        ...


class StraightRoadFrame:
    """The overtaking study's straight road along world x (reference line y = 0).

    Args:
        target_of_t: the desired lateral position y_d [m] against reference time [s].
    """

    __slots__ = ("_psi", "_target", "_v", "_x", "_y", "frame")

    def __init__(self, target_of_t: Callable[[float], float]) -> None:
        self._target = target_of_t
        self.frame = NAN_FRAME
        self._x = self._y = self._psi = self._v = math.nan

    def update(
        self,
        t_ref_s: float,
        x_m: float,
        y_m: float,
        psi_rad: float,
        speed_mps: float,
        preview_s: float,
    ) -> RoadFrame:
        """The frame (:class:`RoadFrameSource`): s = x, d = y, heading error = psi."""
        self._x, self._y, self._psi, self._v = x_m, y_m, psi_rad, speed_mps
        self.frame = RoadFrame(
            x_m,
            y_m,
            wrap_angle(psi_rad),
            0.0,
            preview_s * speed_mps,
            0.0,
            float(self._target(t_ref_s)),
        )
        return self.frame

    @property
    def target_of_t(self) -> Callable[[float], float]:
        """The desired lateral position y_d [m] against reference time [s] it was given."""
        return self._target

    def target_offset_m(self, t_ref_s: float) -> float:
        """y_d(t) [m] (:class:`RoadFrameSource`)."""
        return float(self._target(t_ref_s))

    def predicted_offset_m(self, beta_rad: float, gaze_s: float) -> float:
        """Abe's small-angle form of eq. 2, ``y + T_p V (beta + psi)`` [m] (the paper's)."""
        return float(_predicted_offset(self._y, gaze_s, self._v, beta_rad, self._psi))

    def desired_point(self, distance_m: float, t_ref_s: float) -> tuple[float, float]:
        """(x + D, y_d(t + D / V)) [m]: the time-based reference reached at the car's speed."""
        v = max(self._v, 1e-6)
        return self._x + distance_m, float(self._target(t_ref_s + distance_m / v))

    def curvature_ahead(self, distance_m: float) -> float:
        """0: the road is straight."""
        return 0.0


class PathRoadFrame:
    """An agent's road frame on a path, its desired line ``offset_m`` to the path's left.

    Keeps the last arc length of the CG as the guess for the next projection (the reasoning is
    updated every outer step, 20 ms), so the projection stays on the right branch.

    Args:
        path: the path.
        offset_m: the agent's desired offset from the path [m], left positive.
        s0_m: the arc length the car starts at [m].
    """

    __slots__ = ("_psi", "_v", "_x", "_y", "frame", "offset_m", "path", "s_m")

    def __init__(self, path: Path, offset_m: float, s0_m: float) -> None:
        self.path, self.offset_m = path, float(offset_m)
        #: Arc length of the vehicle's CG at the last update [m].
        self.s_m = float(s0_m)
        self.frame = NAN_FRAME
        self._x = self._y = self._psi = self._v = math.nan

    def update(
        self,
        t_ref_s: float,
        x_m: float,
        y_m: float,
        psi_rad: float,
        speed_mps: float,
        preview_s: float,
    ) -> RoadFrame:
        """The frame (:class:`RoadFrameSource`) from the CG's Frenet projection."""
        path = self.path
        s, d = path.frenet(x_m, y_m, self.s_m)
        s = self.s_m = float(s)
        self._x, self._y, self._psi, self._v = x_m, y_m, psi_rad, speed_mps
        _, _, psi_p, kappa = path.pose_at(s)
        preview = preview_s * speed_mps
        self.frame = RoadFrame(
            s,
            float(d),
            wrap_angle(psi_rad - psi_p),
            kappa,
            preview,
            path.pose_at(s + preview)[3],
            self.offset_m,
        )
        return self.frame

    def target_offset_m(self, t_ref_s: float) -> float:
        """The constant desired offset [m] (:class:`RoadFrameSource`)."""
        return self.offset_m

    def predicted_offset_m(self, beta_rad: float, gaze_s: float) -> float:
        """Frenet offset d* [m] of the gaze point ``(x, y) + T_p V (cos, sin)(psi + beta)``,
        the exact form of Abe's ``y* = y + T_p V (beta + psi)`` (blocks/road.py
        ``predicted_deviation``, the same arithmetic)."""
        reach = gaze_s * self._v
        course = self._psi + beta_rad
        gx = self._x + reach * math.cos(course)
        gy = self._y + reach * math.sin(course)
        _, d = self.path.frenet(gx, gy, self.s_m + reach)
        return float(d)

    def desired_point(self, distance_m: float, t_ref_s: float) -> tuple[float, float]:
        """The desired line's point ``distance_m`` ahead of the foot point (world, m)."""
        x, y, psi, _ = self.path.pose_at(self.s_m + distance_m)
        d = self.offset_m
        return x - d * math.sin(psi), y + d * math.cos(psi)

    def curvature_ahead(self, distance_m: float) -> float:
        """Path curvature [1/m] ``distance_m`` ahead of the foot point."""
        return self.path.pose_at(self.s_m + distance_m)[3]

    def deviation(
        self,
        x_m: float,
        y_m: float,
        psi_rad: float,
        beta_rad: float,
        speed_mps: float,
        gaze_s: float,
    ) -> tuple[float, float]:
        """(the CG's arc length [m], eq. 2's y_srm = offset - d* [m]) for the vehicle state
        (the frame's update and :meth:`predicted_offset_m` in one call)."""
        self.update(math.nan, x_m, y_m, psi_rad, speed_mps, gaze_s)
        return self.s_m, self.offset_m - self.predicted_offset_m(beta_rad, gaze_s)
