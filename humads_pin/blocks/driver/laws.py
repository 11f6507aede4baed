"""The built-in steering laws: the paper's eq. 2, the two-point visual model and an optimal
preview law. Each is a plain class with ``steering(obs)`` (blocks/driver/protocol.py); the
published parameters of the latter two are in ``laws.toml`` with their sources.

Each returns the undelayed steering-wheel angle reference [rad]; the framework applies the
driver's steering delay and update rate (blocks/reasoning.py).
"""

from __future__ import annotations

import math

from humads_pin.blocks.driver.protocol import DriverObservation
from humads_pin.core.errors import InputError, check_positive
from humads_pin.kernels.reasoning import gaze_steering as _gaze_kernel

# Eq. 2's kernel's Python source (the compiled loop inlines the kernel itself).
_gaze_steering = _gaze_kernel.py_func

__all__ = ["MacAdamLaw", "PaperLaw", "TwoPointLaw"]


class PaperLaw:
    """Eq. 2 (the paper, after Abe 2015): ``delta_sw^r = h (y_d(t + T_p) - y*)``, y* the
    road-frame offset of the point T_p V ahead on the current course.

    Args:
        steering_gain_rad_per_m: h [rad/m] (PAPER Table II: 1).
        gaze_time_s: T_p [s] (PAPER Table II: 0.5).
    """

    __slots__ = ("gaze_time_s", "steering_gain_rad_per_m")

    def __init__(self, steering_gain_rad_per_m: float, gaze_time_s: float) -> None:
        self.steering_gain_rad_per_m = steering_gain_rad_per_m
        self.gaze_time_s = gaze_time_s

    def steering(self, obs: DriverObservation) -> float:
        """h y_srm [rad]."""
        tp = self.gaze_time_s
        return float(
            _gaze_steering(
                self.steering_gain_rad_per_m, obs.lateral_target_m(tp), obs.predicted_offset_m(tp)
            )
        )


class TwoPointLaw:
    """Salvucci & Gray's (2004) two-point visual control of steering, integrated over the
    update period dt::

        phi(t) = phi(t - dt) + k_f (theta_f(t) - theta_f(t - dt))
                             + k_n (theta_n(t) - theta_n(t - dt))
                             + k_I clip(theta_n(t), +-theta_nmax) dt

    (the discrete form of ``dphi/dt = k_f dtheta_f/dt + k_n dtheta_n/dt + k_I theta_n``), phi
    the steering-wheel angle [rad], theta_n and theta_f the visual angles [rad] from the car's
    heading to the near point (the desired line ``near_distance_m`` ahead along the road) and to
    the far point (``far_time_s`` ahead at the current speed, at least the near distance). The
    first update takes both angle changes as zero: the wheel starts where it is (0 rad).

    The integral term drives theta_n to zero, so on a steady curve the car settles with the near
    point dead ahead, whatever steering that needs (tested against the steady-state steering).

    On the straight road the near point is the reference at t + D_n / V (blocks/road_frame.py
    ``StraightRoadFrame.desired_point``), a time that depends on the car's speed: the closed
    loop compiled end to end (sim/compiled_loop.py) cannot sample it before the run, so a run
    with this law goes block by block.

    Args:
        near_distance_m: distance of the near point ahead [m].
        far_time_s: time headway of the far point [s].
        k_far: k_f [rad of wheel per rad of visual angle].
        k_near: k_n [rad/rad].
        k_integral_per_s: k_I [1/s].
        near_angle_limit_rad: theta_nmax, the bound of theta_n in the integral term [rad]
            (Salvucci 2006; infinite: Salvucci & Gray 2004's unbounded form).
    """

    def __init__(
        self,
        near_distance_m: float,
        far_time_s: float,
        k_far: float,
        k_near: float,
        k_integral_per_s: float,
        near_angle_limit_rad: float = math.inf,
    ) -> None:
        self.near_distance_m = check_positive("near_distance_m", near_distance_m)
        self.far_time_s = check_positive("far_time_s", far_time_s)
        gains = {"k_far": k_far, "k_near": k_near, "k_integral_per_s": k_integral_per_s}
        for name, v in gains.items():
            check_positive(name, v, allow_zero=True)
        self.k_far, self.k_near, self.k_integral_per_s = k_far, k_near, k_integral_per_s
        lim = near_angle_limit_rad  # infinite is allowed: no bound
        if math.isinf(lim) and lim > 0:
            self.near_angle_limit_rad = lim
        else:
            self.near_angle_limit_rad = check_positive("near_angle_limit_rad", lim)
        self._phi = 0.0
        self._near = self._far = math.nan

    def angles(self, obs: DriverObservation) -> tuple[float, float]:
        """(theta_n, theta_f) [rad] of the observation."""
        far = max(self.far_time_s * obs.speed_mps, self.near_distance_m)
        return obs.point_angle_rad(self.near_distance_m), obs.point_angle_rad(far)

    def steering(self, obs: DriverObservation) -> float:
        """phi [rad] after this update."""
        tn, tf = self.angles(obs)
        lim = self.near_angle_limit_rad
        if math.isnan(self._near):
            self._near, self._far = tn, tf
        self._phi += (
            self.k_far * (tf - self._far)
            + self.k_near * (tn - self._near)
            + self.k_integral_per_s * min(max(tn, -lim), lim) * obs.dt_s
        )
        self._near, self._far = tn, tf
        return self._phi


class MacAdamLaw:
    """MacAdam's (1981) optimal preview control with a steady-state internal vehicle model.

    The driver holds the steering-wheel angle delta constant over the preview interval
    ``(0, T]`` and chooses it to minimise the squared lateral error between the desired line and
    the car's predicted path, summed over ``n_points`` equally spaced preview times
    ``eta_i = T i / n`` (MacAdam's cost, the integral of the squared previewed error, with
    uniform weighting). The internal model (a simplification of MacAdam's linear vehicle model):
    the car's path curvature is ``G delta`` at once, G the vehicle's steady-state curvature gain
    (``obs.curvature_gain_per_m_rad``), so after an arc ``l_i = V eta_i`` the car has moved
    ``G delta l_i^2 / 2`` (small angles) to the left of its current course. With ``e_i`` the
    desired line's offset from the straight-ahead course at ``l_i`` (the desired point
    ``l_i`` ahead along the road), the least-squares steering is the closed form::

        delta = 2 sum(e_i l_i^2) / (G sum(l_i^4))

    On a steady circle the desired points lie ``kappa l^2 / 2`` off the course, so
    ``delta = kappa / G``, the steady-state steering (tested).

    Args:
        preview_time_s: T [s].
        n_points: number of preview points (>= 1).
    """

    def __init__(self, preview_time_s: float, n_points: int) -> None:
        self.preview_time_s = check_positive("preview_time_s", preview_time_s)
        if not isinstance(n_points, int) or isinstance(n_points, bool) or n_points < 1:
            raise InputError(f"n_points={n_points!r} is invalid: allowed: an integer >= 1")
        self.n_points = n_points
        self._fractions = [(i + 1) / n_points for i in range(n_points)]

    def steering(self, obs: DriverObservation) -> float:
        """delta [rad], the least-squares steering over the preview."""
        v, g = obs.speed_mps, obs.curvature_gain_per_m_rad
        course = obs.heading_rad + obs.sideslip_rad
        c, s = math.cos(course), math.sin(course)
        num = den = 0.0
        for f in self._fractions:
            ell = v * self.preview_time_s * f
            px, py = obs.desired_point_m(ell)
            e = (py - obs.y_m) * c - (px - obs.x_m) * s
            ell2 = ell * ell
            num += e * ell2
            den += ell2 * ell2
        return 2.0 * num / (g * den)
