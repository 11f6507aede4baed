"""Driving task reasoning (paper Sec. II.A, eqs. 1 and 2), shared by the driver and the ADS.

Each of the two agents owns a :class:`TaskReasoning` with its own :class:`ReasoningParams` and
desired lateral path; the outer loop calls :meth:`TaskReasoning.update` once per outer step (20 ms).

Longitudinal, eq. 1 (Saigo's car-following law)::

    delta_p^r = H_D (D_hw - D_hw^d) + H_V (V_p - V_h),   D_hw^d = T_hw^d V_h

Interpretation (the overtaking run has no real preceding vehicle): the "preceding vehicle" is a
virtual lead travelling at the reference speed, one desired headway ahead of the reference position:
``x_lead(t) = x_ref(t) + T_hw^d V_ref(t)``, ``V_p = V_ref(t)``, and ``D_hw = x_lead - x_host``. Then
``D_hw - D_hw^d = (x_ref - x_host) + T_hw^d (V_ref - V_host)``: the law tracks the reference
position and speed and is zero exactly on the reference. ``V_h`` is taken as the host's ACTUAL speed
(the paper's text calls it the "reference velocity of the host vehicle"; with the reference speed
the velocity term would not feed back at all). Consequence: cruising needs a non-zero accelerator
stroke p_ss against resistance, so at constant reference speed the host settles at the reference
speed but ``p_ss / H_D`` metres behind the reference position. The command is delayed by tau_p (a
pure transport delay, :class:`DelayLine`) and then clipped to [-100, 100] %.

Lateral, eq. 2 (forward-gaze model, BACKGROUND, Abe 2015): the driver predicts the lateral position
T_p ahead on the current course with Abe's small-angle form ``y* = y + T_p V (beta + psi)``, takes
the deviation from the desired path at that time ``y_srm(t) = y_d(t + T_p) - y*(t)``, and commands
``delta_sw^r(t) = h y_srm(t - tau_sw)`` (steering-wheel angle, rad). The desired path is a function
of time, so the ADS can follow a different path.

Eq. 2 is the default steering law of a plug-in slot (blocks/driver/, ``[driver] steering``):
any law's undelayed command goes through the same tau_sw delay line and update rate, and sees
the agent's road frame (blocks/road_frame.py), computed once per update.

Start-up: each delay line is back-filled with the first command computed, i.e. the commands are
taken to have been constant before the first update (the paper lets the first 2 s settle for this
reason).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any, NamedTuple, Protocol

from humads_pin.blocks.driver.laws import PaperLaw
from humads_pin.blocks.driver.protocol import call_law, observation
from humads_pin.blocks.road_frame import NAN_FRAME, RoadFrame, RoadFrameSource, StraightRoadFrame
from humads_pin.core.errors import InputError, SimulationError, check_positive
from humads_pin.kernels.reasoning import SNAP as _SNAP
from humads_pin.kernels.reasoning import delay_slots
from humads_pin.kernels.reasoning import pedal_command as _pedal_kernel

# Eq. 1's kernel's Python source (one call an outer step; the compiled loop inlines the kernel).
_pedal_command = _pedal_kernel.py_func


class DelayLine:
    """Pure transport delay of a signal sampled every ``dt_s`` (preallocated ring buffer).

    ``delayed(d)`` returns the signal at ``t - d`` (``t`` = time of the newest sample), linearly
    interpolated when ``d`` is not a whole number of samples. History is ``history_s`` long. Before
    enough samples exist, the buffer holds the initial value: ``initial_value`` if given, else the
    first pushed sample (back-filled).
    """

    __slots__ = ("_buf", "_dt", "_empty", "_head", "_history", "_inv_dt", "_n")

    def __init__(self, dt_s: float, history_s: float, initial_value: float | None = None) -> None:
        self._dt = check_positive("dt_s", dt_s)
        self._inv_dt = 1.0 / self._dt
        self._history = check_positive("history_s", history_s, allow_zero=True)
        # Two extra slots: the newest sample and the neighbour needed to interpolate at history_s.
        self._n = delay_slots(self._dt, self._history)
        self._empty = initial_value is None
        self._buf = [0.0 if initial_value is None else float(initial_value)] * self._n
        self._head = 0  # index of the newest sample

    @property
    def history_s(self) -> float:
        """Length of history kept [s]."""
        return self._history

    def push(self, value: float) -> None:
        """Append the sample of the current time step."""
        v = float(value)
        if self._empty:
            self._buf[:] = [v] * self._n
            self._empty = False
        h = self._head + 1
        if h == self._n:
            h = 0
        self._buf[h] = v
        self._head = h

    def delayed(self, delay_s: float) -> float:
        """Signal value at ``t - delay_s``, 0 <= delay_s <= history_s."""
        if not 0.0 <= delay_s <= self._history:
            raise InputError(
                f"delay_s={delay_s!r} is invalid: allowed values are in [0, {self._history}] s"
            )
        if self._empty:
            raise SimulationError("DelayLine read before any sample was pushed")
        return self._at(delay_s)

    def _at(self, delay_s: float) -> float:
        """``delayed`` without the checks (callers that checked the delay once)."""
        k = delay_s * self._inv_dt
        i = int(k)
        frac = k - i
        if frac > 1.0 - _SNAP:
            i, frac = i + 1, 0.0
        j = self._head - i
        if j < 0:
            j += self._n
        a = self._buf[j]
        if frac < _SNAP:
            return a
        # The older neighbour; j - 1 = -1 wraps to the end of the list, as the ring needs.
        return a + frac * (self._buf[j - 1] - a)

    def delayed_derivatives(
        self, delay_s: float, half_width_s: float
    ) -> tuple[float, float, float]:
        """(value, 1st, 2nd derivative) of the signal at ``t - delay_s`` by central differences.

        Uses the samples at ``t - delay_s +/- half_width_s``, which exist (are not in the future)
        because 0 < half_width_s <= delay_s; they must also lie within the history. Take
        ``half_width_s`` several samples wide: the second difference amplifies sample noise and
        interpolation error by 1/half_width^2.
        """
        if not 0.0 < half_width_s <= delay_s:
            raise InputError(
                f"half_width_s={half_width_s!r} is invalid: "
                f"allowed values are in (0, delay_s={delay_s}]"
            )
        if delay_s + half_width_s > self._history + _SNAP * self._dt:
            raise InputError(
                f"delay_s + half_width_s={delay_s + half_width_s!r} is invalid: allowed values are "
                f"<= history_s={self._history}"
            )
        if self._empty:
            raise SimulationError("DelayLine read before any sample was pushed")
        return self._derivatives(delay_s, half_width_s)

    def _derivatives(self, delay_s: float, half_width_s: float) -> tuple[float, float, float]:
        """``delayed_derivatives`` without the checks (callers that checked them once)."""
        at = self._at
        mid = at(delay_s)
        newer = at(delay_s - half_width_s)
        older = at(min(delay_s + half_width_s, self._history))
        return (
            mid,
            (newer - older) / (2.0 * half_width_s),
            (newer - 2.0 * mid + older) / (half_width_s * half_width_s),
        )


@dataclass(frozen=True)
class ReasoningParams:
    """Driving task reasoning parameters. Defaults: PAPER Table II (the driver)."""

    headway_time_s: float = 0.5  # T_hw^d, PAPER Table II; D_hw^d = T_hw^d V_h
    headway_gain_pct_per_m: float = 20.0  # H_D, PAPER Table II
    velocity_gain_pct_per_mps: float = 20.0  # H_V, PAPER Table II
    pedal_delay_s: float = 0.4  # tau_p, PAPER Table II
    steering_gain_rad_per_m: float = 1.0  # h, steering-wheel rad per metre, PAPER Table II
    gaze_time_s: float = 0.5  # T_p, PAPER Table II
    steering_delay_s: float = 0.1  # tau_sw, PAPER Table II

    def __post_init__(self) -> None:
        # Zero is allowed everywhere: it switches a term or a delay off (useful for ablations).
        for f in fields(ReasoningParams):
            check_positive(f.name, getattr(self, f.name), allow_zero=True)

    def reasoning_params(self) -> ReasoningParams:
        """These parameters as plain :class:`ReasoningParams` (without a steering law)."""
        return ReasoningParams(**{f.name: getattr(self, f.name) for f in fields(ReasoningParams)})


@dataclass(frozen=True)
class DriverParams(ReasoningParams):
    """The driver's task reasoning (``[driver]``): eqs. 1-2's parameters (PAPER Table II) and
    the steering law that replaces eq. 2's path following when it is not the paper's.

    ``steering`` names the law (blocks/driver/registry.py): ``"paper"`` (eq. 2 with h and T_p
    above, the default), a built-in of blocks/driver/laws.toml (``"two_point"``,
    ``"macadam"``), ``"FILE.py:Class"`` (relative to the scenario's folder) or
    ``"package.module:Class"``; ``params`` (``[driver.params]``) are its constructor's
    keywords, overriding a built-in's published values. The delays tau_p and tau_sw and the
    update rate stay the framework's for every law.
    """

    steering: str = "paper"
    params: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.steering, str) or not self.steering:
            raise InputError(
                f"driver.steering={self.steering!r} is invalid: allowed: 'paper', a built-in "
                "law or a plug-in 'FILE.py:Class'"
            )


#: PAPER (Sec. IV, Conflict-II): the ADS reasoning, h = 1.5 rad/m, tau_sw = 0.05 s, rest Table II.
ADS_CONFLICT_II_PARAMS = ReasoningParams(steering_gain_rad_per_m=1.5, steering_delay_s=0.05)


class PathDeviation(RoadFrameSource, Protocol):
    """What a path-based reference gives the reasoning (blocks/road_reference.py): its road
    frame (blocks/road_frame.py ``PathRoadFrame``), whose arc length ``s_m`` also places a
    gust."""

    s_m: float


class StraightRoadSpec(NamedTuple):
    """An agent's eqs. 1-2 on the straight road with the paper's law, as plain values
    (:meth:`TaskReasoning.straight_road_spec`)."""

    params: ReasoningParams  # eqs. 1-2's parameters (tau_p, tau_sw, ...)
    dt_s: float  # update period [s]
    half_width_s: float  # the continuation's central-difference half width [s]
    frozen_steering_rad: float | None  # the frozen command [rad], or None (eq. 2)
    x_of_t: Callable[[float], float]  # reference position [m] vs reference time [s]
    v_of_t: Callable[[float], float]  # reference speed [m/s]
    target_of_t: Callable[[float], float]  # eq. 2's y_d [m]
    gain_rad_per_m: float  # eq. 2's h [rad/m] (NaN when frozen with another law)
    gaze_time_s: float  # eq. 2's T_p [s] (NaN likewise)


class ReasoningOutput(NamedTuple):
    """The two delayed references of one update: pedal stroke [%] and steering angle [rad]."""

    pedal_pct: float  # delayed, clipped pedal stroke reference delta_p^r [%]
    delta_sw_r_rad: float  # delayed steering-wheel angle reference delta_sw^r [rad]


class TaskReasoning:
    """Eqs. 1 and 2 for one agent; call :meth:`update` exactly once every ``dt_s``.

    ``y_of_t``: desired lateral position [m] vs time [s]; ``x_of_t``, ``v_of_t``: reference
    longitudinal position [m] and speed [m/s] vs time (same frame and time base as the vehicle
    state; e.g. ReferenceTrace methods). ``y_of_t`` is evaluated up to ``T_p`` beyond the current
    time.

    Road scenarios give ``path`` (a :class:`PathDeviation`, the agent's road frame on its
    path): eq. 2 then compares the gaze point with the path in its Frenet frame, and eq. 1
    compares the vehicle's arc length along the path with ``x_of_t``, then the reference arc
    length s_ref(t). Without a path the road frame is the straight road along x
    (:class:`~humads_pin.blocks.road_frame.StraightRoadFrame` of ``y_of_t``). The frame is
    computed once per update (``road_frame``) for the law and for an ADS plug-in's observation.

    ``law`` replaces eq. 2's path following: any steering law (blocks/driver/protocol.py) sees a
    :class:`~humads_pin.blocks.driver.protocol.DriverObservation` and returns the undelayed
    steering reference; None is eq. 2 itself (:class:`~humads_pin.blocks.driver.laws.PaperLaw`
    with h and T_p of ``params``). Its output goes through the same steering delay tau_sw.
    ``frozen_steering_rad`` holds the steering command at that value (a distracted driver whose
    lateral task reasoning has stopped); the longitudinal law keeps running.
    """

    __slots__ = (
        "_acc",
        "_frame",
        "_gain",
        "_h",
        "_hd",
        "_hv",
        "_hw",
        "_label",
        "_law",
        "_path",
        "_pedal",
        "_r0",
        "_r1",
        "_r2",
        "_rate",
        "_steer",
        "_t_prev",
        "_tau_p",
        "_tau_sw",
        "_frozen",
        "_thw",
        "_tp",
        "_v_of_t",
        "_x_of_t",
        "_y_of_t",
        "delta_sw_r_rad",
        "dt_s",
        "params",
        "pedal_pct",
    )

    def __init__(
        self,
        params: ReasoningParams,
        dt_s: float,
        y_of_t: Callable[[float], float],
        x_of_t: Callable[[float], float],
        v_of_t: Callable[[float], float],
        derivative_half_width_s: float | None = None,
        *,
        path: PathDeviation | None = None,
        frozen_steering_rad: float | None = None,
        law: Any = None,
        law_label: str = "paper",
        curvature_gain: Callable[[float], float] | None = None,
    ) -> None:
        self.params = params
        # Road scenarios (blocks/road_reference.py): eq. 2 on a path and eq. 1 along its arc
        # length; None keeps the time-based reference of the overtaking study.
        self._path = path
        self._frame: RoadFrameSource = path if path is not None else StraightRoadFrame(y_of_t)
        # A distracted driver: the steering command stays at this value [rad] (None: eq. 2).
        self._frozen = frozen_steering_rad
        self.dt_s = check_positive("dt_s", dt_s)
        self._y_of_t, self._x_of_t, self._v_of_t = y_of_t, x_of_t, v_of_t
        self._thw, self._hd, self._hv = (
            params.headway_time_s,
            params.headway_gain_pct_per_m,
            params.velocity_gain_pct_per_mps,
        )
        self._tau_p, self._h = params.pedal_delay_s, params.steering_gain_rad_per_m
        self._tp, self._tau_sw = params.gaze_time_s, params.steering_delay_s
        self._law = law if law is not None else PaperLaw(self._h, self._tp)
        self._label = law_label
        # The vehicle's steady-state curvature per wheel radian at a speed (the observation's).
        self._gain = curvature_gain
        self._pedal = DelayLine(dt_s, self._tau_p)
        # Twice the delay, so steering_reference_derivatives works for any half width up to tau_sw.
        self._steer = DelayLine(dt_s, 2.0 * self._tau_sw)
        # A law's own rate and acceleration, when it gives them (else central differences).
        self._rate: DelayLine | None = None
        self._acc: DelayLine | None = None
        self._t_prev: float | None = None
        self.pedal_pct = self.delta_sw_r_rad = math.nan
        # With a half width, each update also takes the reference's rate and acceleration by
        # central differences over +/- half width, for the continuation in reference_at.
        self._hw = derivative_half_width_s
        if self._hw is not None and not 0.0 < self._hw <= self._tau_sw:
            raise InputError(
                f"derivative_half_width_s={self._hw!r} is invalid: allowed values are in "
                f"(0, steering_delay_s={self._tau_sw}]"
            )
        self._r0 = self._r1 = self._r2 = math.nan

    @property
    def road_frame(self) -> RoadFrame:
        """The agent's road frame at the last update (NaN before the first)."""
        return self._frame.frame if self._t_prev is not None else NAN_FRAME

    @property
    def frame_source(self) -> RoadFrameSource:
        """The agent's road frame object (its queries: target offset, points ahead)."""
        return self._frame

    def update(
        self,
        t_s: float,
        x_m: float,
        y_m: float,
        psi_rad: float,
        beta_rad: float,
        speed_mps: float,
        yaw_rate_radps: float = math.nan,
    ) -> ReasoningOutput:
        """Push the commands for the state at ``t_s`` and return the delayed references."""
        if self._t_prev is not None and abs(t_s - self._t_prev - self.dt_s) > 1e-3 * self.dt_s:
            raise SimulationError(
                f"at t={t_s!r} s: TaskReasoning.update must be called every dt_s={self.dt_s} s "
                f"(previous call at {self._t_prev!r} s)"
            )
        self._t_prev = t_s
        v_ref = self._v_of_t(t_s)
        frame = self._frame
        # The road frame, once per update: the law's and an ADS plug-in's observation.
        f = frame.update(t_s, x_m, y_m, psi_rad, speed_mps, self._tp)
        s_m = f.s_m if self._path is not None else x_m  # eq. 1 along the path on a road
        # D_hw - D_hw^d with the virtual lead x_ref + T_hw V_ref (module docstring).
        self._pedal.push(
            _pedal_command(self._hd, self._hv, self._thw, self._x_of_t(t_s), s_m, v_ref, speed_mps)
        )
        raw = self._pedal._at(self._tau_p)  # both delays are the lines' own, checked once
        pedal = min(100.0, max(-100.0, raw))
        frozen = self._frozen
        if frozen is None:
            gain = math.nan if self._gain is None else self._gain(speed_mps)
            obs = observation(
                frame, t_s, self.dt_s, (x_m, y_m, psi_rad, beta_rad, yaw_rate_radps, speed_mps),
                gain,
            )  # fmt: skip
            cmd, rate, acc = call_law(self._law, obs, self._label)
            self._steer.push(cmd)
            if not math.isnan(rate):
                self._push_rates(rate, 0.0 if math.isnan(acc) else acc)
        else:
            self._steer.push(frozen)
        steer = self._steer._at(self._tau_sw)
        if not math.isfinite(raw + steer):  # min/max would silently turn a NaN pedal into a limit
            raise SimulationError(
                f"at t={t_s!r} s: non-finite reasoning output pedal={raw!r} %, "
                f"delta_sw_r={steer!r} rad"
            )
        self.pedal_pct, self.delta_sw_r_rad = pedal, steer
        if self._hw is not None:  # checked against tau_sw at construction
            if self._rate is not None and self._acc is not None:
                tau = self._tau_sw
                self._r0, self._r1, self._r2 = steer, self._rate._at(tau), self._acc._at(tau)
            else:
                self._r0, self._r1, self._r2 = self._steer._derivatives(self._tau_sw, self._hw)
        return ReasoningOutput(pedal, steer)

    def _push_rates(self, rate: float, acc: float) -> None:
        if self._rate is None or self._acc is None:
            # The first update with rates: their lines start at these values (back-filled).
            self._rate = DelayLine(self.dt_s, 2.0 * self._tau_sw)
            self._acc = DelayLine(self.dt_s, 2.0 * self._tau_sw)
        self._rate.push(rate)
        self._acc.push(acc)

    def straight_road_spec(self) -> StraightRoadSpec | None:
        """What the closed loop compiled end to end (sim/compiled_loop.py) needs to run this
        agent's eqs. 1-2 itself: its parameters, reference functions and eq. 2's gains, when
        the agent is fresh (not yet updated), on the straight road, with the paper's law (or
        frozen) and a derivative half width; else None (the loop then calls :meth:`update`)."""
        law, frame = self._law, self._frame
        if (
            self._t_prev is not None
            or self._path is not None
            or not isinstance(frame, StraightRoadFrame)
            or self._hw is None
            or (self._frozen is None and type(law) is not PaperLaw)
        ):
            return None
        return StraightRoadSpec(
            self.params,
            self.dt_s,
            self._hw,
            self._frozen,
            self._x_of_t,
            self._v_of_t,
            frame.target_of_t,
            law.steering_gain_rad_per_m if type(law) is PaperLaw else math.nan,
            law.gaze_time_s if type(law) is PaperLaw else math.nan,
        )

    def reference_at(self, since_update_s: float) -> tuple[float, float, float]:
        """The steering reference [rad], rate [rad/s] and acceleration [rad/s^2] a time
        ``since_update_s`` [s] after the last update, continued along its second-order Taylor
        expansion (between outer-loop samples the physics-rate blocks need a smooth reference).
        Needs ``derivative_half_width_s``."""
        s = since_update_s
        r1, r2 = self._r1, self._r2
        return self._r0 + s * (r1 + 0.5 * s * r2), r1 + s * r2, r2

    def steering_reference_derivatives(self, half_width_s: float) -> tuple[float, float, float]:
        """(delta_sw^r [rad], rate [rad/s], accel. [rad/s^2]) now; half_width_s <= tau_sw."""
        return self._steer.delayed_derivatives(self._tau_sw, half_width_s)
