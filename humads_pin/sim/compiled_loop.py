"""The closed loop compiled end to end for the built-in blocks: a few numba calls per run.

:class:`~humads_pin.sim.loop.OuterLoop` runs the diagram (sim/diagram.py) block by block from
Python; a run's ~1100 outer steps and ~4400 physics steps then cost ~60 % of its time in
Python calls between fast kernels (docs/performance.md). This module runs the *same* loop body,
in the same order with the same kernels, inside one compiled function, :func:`_run` (called
once per chunk of :data:`CHUNK_OUTER_STEPS` outer steps), whenever
every block of the run is one it knows (:func:`compiled_plan` says which and why not):

- reference: the time-based trace (the overtaking study), sampled on the outer grid in Python
  before the run, by the reference block itself (``RunReference``'s grid samples);
- reasoning: eqs. 1-2 (kernels/reasoning.py) for the driver (the paper's law, or frozen) and
  the ADS, each with its pedal and steering delay lines;
- loads: none;
- cabin: none, or the car's motion as the cabin's (kernels/cabin.py ``cabin_acceleration`` on
  the car's rates, as blocks/cabin.py ``motion_from_vehicle``) held over the outer step, and
  its generalized force on the arms (kernels/rigid_body.py ``cabin_force``, as
  ``CabinLoads.generalized_force``) at each physics step's state before the arm step;
- steering: the paper's column, or the EPS: its aligning load (kernels/steering.py
  ``aligning_load``, as blocks/steering.py ``EpsSteering.load``) held in the plant's ``steer``
  vector each outer step, the car steered by the pinion angle (the core step integrates the
  lower column);
- ADS: none, the paper's eq. 9 or the yielding assist (kernels/ads.py), behind the actuator's
  limit;
- arm: the compiled engine's fused step (blocks/compiled.py ``core_step``) on the rigid-body
  terms of kernels/rigid_body.py (instead of Pinocchio's ``crba`` and ``nonLinearEffects``
  called from Python);
- vehicle: the linear bicycle model's RK4 (kernels/bicycle.py), or the single-track car's
  (kernels/single_track.py: its sub-stepped RK4, its lateral acceleration with the pedal of
  its last step, its front force for the EPS, as blocks/single_track.py has them).

Anything else (a road, a gust, a plug-in law or assist, the two-point or MacAdam's steering law,
cabin loads on the single-track car, the reference engine, a step-wise session, hands off) runs
in ``OuterLoop``: Python is then called for those blocks only where they are. The two-point law
(blocks/driver/laws.py ``TwoPointLaw``) stays there because its near point is the reference at t
+ D / V, a time off the outer grid that depends on the car's speed V, so it cannot be sampled
before the run (its far point, at t + T_f while T_f V is beyond the near distance, could);
compiling it would take the reference's cubic spline evaluated inside the run. The logs have the
same layout either way (the loop allocates them), and ``tests/test_compiled_loop.py`` checks
every signal of every condition against ``OuterLoop`` on the compiled engine (1e-9; they differ
only by the rigid-body terms' rounding); ``tests/test_compiled.py`` checks the reference engine
against the compiled one.

Errors: the compiled run stops at the first failure (a reasoning output or a vehicle input not
finite, the vehicle's RK4 limit or speed floor, the planner leaving its table, a singular step,
the divergence bound) and hands the run back to ``OuterLoop`` from its initial state, which
reproduces it and raises the readable blocks' own message (exit 3): a failing run costs two
runs, a passing one nothing.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit, typeof

from humads_pin.blocks.ads.block import NoAssist, PaperAssist, PluginAssist
from humads_pin.blocks.ads.yielding import YieldingAds
from humads_pin.blocks.arm import CompiledArm
from humads_pin.blocks.cabin import CabinMotion
from humads_pin.blocks.compiled import OUTPUT, PAR, RC_OK, WORK, core_step
from humads_pin.blocks.crosswind import NoLoads
from humads_pin.blocks.reasoning import StraightRoadSpec
from humads_pin.blocks.reference import RunReference, sample_times
from humads_pin.blocks.rigid_tree import tree_vector
from humads_pin.blocks.single_track import SingleTrackVehicle
from humads_pin.blocks.steering import EpsSteering, PaperColumn
from humads_pin.blocks.vehicle import MIN_SPEED_MPS, RK4_STABILITY_LIMIT, Vehicle
from humads_pin.kernels import source_digest
from humads_pin.kernels.ads import eq9_torque, new_yield_state, saturate, yielding_authority
from humads_pin.kernels.bicycle import pedal_force, rates, rk4_step, tyre_forces
from humads_pin.kernels.cabin import cabin_acceleration
from humads_pin.kernels.grip import GRIP_STATE
from humads_pin.kernels.layout import Layout
from humads_pin.kernels.reasoning import (
    delay_at,
    delay_derivatives,
    delay_push,
    gaze_steering,
    new_delay,
    pedal_command,
    predicted_offset,
)
from humads_pin.kernels.rigid_body import WORK_COLS, YO_COLS, cabin_force, dynamics
from humads_pin.kernels.single_track import acceleration_x, axle_drive_forces, axle_forces, substeps
from humads_pin.kernels.single_track import rates as single_track_rates
from humads_pin.kernels.single_track import rk4_step as single_track_step
from humads_pin.kernels.steering import ALIGNING_STEP_RAD, STEER, aligning_load
from humads_pin.sim.builder import Blocks, CabinBlock, NoCabin

__all__ = ["CompiledPlan", "compiled_plan", "run_compiled"]

#: An agent's reasoning parameters (blocks/reasoning.py ReasoningParams): T_hw^d [s], H_D,
#: H_V, tau_p [s], h [rad/m], T_p [s], tau_sw [s], the derivative half width [s], whether its
#: steering is frozen (1.0) and at which angle [rad].
REASON = Layout(
    (
        ("thw", 1),
        ("hd", 1),
        ("hv", 1),
        ("tau_p", 1),
        ("h", 1),
        ("tp", 1),
        ("tau_sw", 1),
        ("hw", 1),
        ("frozen", 1),
        ("frozen_rad", 1),
    )
)
#: The assist (kind 0 none, 1 eq. 9, 2 yielding): K_GADS [N m/rad], the actuator's limit [N m],
#: then the yielding law's onset and full-yield torques [N m], minimum authority, yield and
#: recovery time constants [s].
ASSIST = Layout(
    (
        ("kind", 1),
        ("gain", 1),
        ("limit", 1),
        ("onset", 1),
        ("full", 1),
        ("amin", 1),
        ("tau_yield", 1),
        ("tau_recover", 1),
    )
)
#: The car: its model (0 the linear bicycle, blocks/vehicle.py ``Vehicle``; 1 the single-track
#: car, blocks/single_track.py ``SingleTrackVehicle``), 1/i_s, the RK4 bound |trace A| V
#: [m/s^2], the pedal map's drive and brake accelerations [m/s^2] and the mass [kg]; the linear
#: car's kernel tuple (2 K_f, 2 K_r, l_f, l_r, m, I_z, F_rr, k_a; kernels/bicycle.py); the
#: single-track car's kernel tuple and tyre tuple (kernels/single_track.py ``p``, ``tp``), its
#: tyre model id, 1 / sigma [1/m] and the drive and brake front shares [1].
CAR = Layout(
    (
        ("model", 1),
        ("inv_ratio", 1),
        ("lam_per_v", 1),
        ("max_drive", 1),
        ("max_brake", 1),
        ("mass", 1),
        ("p", 8),
        ("st_p", 15),
        ("st_tp", 10),
        ("tyre_kind", 1),
        ("inv_sigma", 1),
        ("drive_front", 1),
        ("brake_front", 1),
    )
)
#: The cabin: its loads on (1.0) or off, the cabin origin's x and y from the car's CG, body
#: axes [m] (blocks/cabin.py ``CabinParams.driver_position_m``).
CABIN = Layout((("on", 1), ("px", 1), ("py", 1)))
#: The steering system (kind 0 the paper's column, 1 the EPS) and the EPS's trail: mechanical
#: and zero-slip pneumatic [m], the sliding slip angle [rad] (blocks/steering.py
#: ``SteeringParams``).
STEERING = Layout(
    (("kind", 1), ("mechanical_trail", 1), ("pneumatic_trail", 1), ("sliding_slip", 1))
)
#: What the run leaves: its return code (0, else why it stopped), the outer step it reached,
#: the physics steps taken and the plant's clock [s] (both from their values at the start),
#: the actuator's saturated flag of the last step (1.0) and the pedal of the car's last step
#: [%] (from its value at the start: the single-track car's lateral acceleration reads it).
STATUS = Layout(
    (
        ("rc", 1),
        ("outer", 1),
        ("steps", 1),
        ("t_s", 1),
        ("saturated", 1),
        ("pedal", 1),
        ("j0", 1),
        ("j1", 1),
        ("sensor", 1),
    )
)
#: Outer steps per call of :func:`_run` (5 s of a run at 20 ms, a few ms of computing): between
#: calls Python runs, so a Ctrl-C or SIGTERM is acted on within one chunk, not after the run.
CHUNK_OUTER_STEPS = 250
_RE = REASON.offsets
_AS = ASSIST.offsets
_CA = CAR.offsets
_SS = STATUS.offsets
_SG = STEERING.offsets
_CB = CABIN.offsets
_ST = STEER.offsets
_W_OUT = OUTPUT.size
_W_SENSOR = OUTPUT.offsets.sensor_torque

#: Return codes of the run beyond the core's (blocks/compiled.py _RC_*, LAPACK-style > 0).
_RC_REASONING = -10
_RC_VEHICLE_INPUT = -11
_RC_VEHICLE_RK4 = -12
_RC_VEHICLE_STATE = -13


@njit(cache=True, inline="always")
def _reason(
    rp: np.ndarray,
    pedal_line: np.ndarray,
    steer_line: np.ndarray,
    x_ref: float,
    v_ref: float,
    target: float,
    x: float,
    y: float,
    psi: float,
    beta: float,
    speed: float,
    out: np.ndarray,
) -> bool:
    """One update of an agent's eqs. 1-2 (TaskReasoning.update on the straight road): fills
    ``out`` with (pedal [%], delta_sw^r [rad], its continuation r0, r1, r2); False when the
    outputs are not finite."""
    cmd = pedal_command(rp[_RE.hd], rp[_RE.hv], rp[_RE.thw], x_ref, x, v_ref, speed)
    delay_push(pedal_line, cmd)
    raw = delay_at(pedal_line, rp[_RE.tau_p])
    pedal = min(100.0, max(-100.0, raw))
    if rp[_RE.frozen] > 0.5:
        delay_push(steer_line, rp[_RE.frozen_rad])
    else:
        y_star = predicted_offset(y, rp[_RE.tp], speed, beta, psi)
        delay_push(steer_line, gaze_steering(rp[_RE.h], target, y_star))
    tau = rp[_RE.tau_sw]
    steer = delay_at(steer_line, tau)
    if not math.isfinite(raw + steer):
        return False
    r0, r1, r2 = delay_derivatives(steer_line, tau, rp[_RE.hw])
    out[0], out[1], out[2], out[3], out[4] = pedal, steer, r0, r1, r2
    return True


@njit(cache=True, inline="always")
def _road_angle(eps: bool, q: np.ndarray, st: np.ndarray) -> float:
    """The angle that steers the car [rad, hand-wheel units]: the wheel's with the paper's
    column, the pinion's with the EPS (blocks/plant.py ``ArmWheelPlant.road_angle``)."""
    return st[_ST.theta] if eps else q[q.shape[0] - 1]


@njit(cache=True, inline="always")
def _pedal_force(car: np.ndarray, pedal: float) -> float:
    """The pedal's longitudinal force [N] (blocks/vehicle.py ``pedal_force_n``)."""
    return pedal_force(car[_CA.mass], car[_CA.max_drive], car[_CA.max_brake], pedal)


@njit(cache=True, inline="always")
def _single_track(car: np.ndarray) -> tuple[Any, Any, int]:
    """The single-track kernels' ``p``, ``tp`` and tyre model id from :data:`CAR`."""
    a, t = car[_CA.st_p : _CA.st_p + 15], car[_CA.st_tp : _CA.st_tp + 10]
    p = (a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10], a[11], a[12], a[13],
         a[14])  # fmt: skip
    tp = (t[0], t[1], t[2], t[3], t[4], t[5], t[6], t[7], t[8], t[9])
    return p, tp, int(car[_CA.tyre_kind])


@njit(cache=True, inline="always")
def _axle_drive(car: np.ndarray, pedal: float) -> tuple[float, float]:
    """The single-track car's axle forces asked by the pedal [N] (its ``_long_forces``)."""
    return axle_drive_forces(_pedal_force(car, pedal), car[_CA.drive_front], car[_CA.brake_front])


@njit(cache=True, inline="always")
def _front_force(car: np.ndarray, vs: np.ndarray, steer: float) -> tuple[float, float]:
    """Both front tyres' lateral force [N] and the front slip angle [rad] at the held state with
    the angle ``steer`` [rad, hand-wheel units]: the car's ``front_lateral_force_n`` and
    ``front_slip_angle_rad`` (what the EPS's aligning load reads)."""
    beta, r, v, delta_f = vs[3], vs[4], vs[5], steer * car[_CA.inv_ratio]
    if car[_CA.model] < 0.5:
        p = car[_CA.p : _CA.p + 8]
        fyf, _ = tyre_forces(beta, r, v, delta_f, p[0], p[1], p[2], p[3])
        return fyf, delta_f - beta - p[2] * r / v
    sp, tp, tk = _single_track(car)
    f = axle_forces(
        beta, r, v, delta_f, vs[6], vs[7], 0.0, 0.0, acceleration_x(v, 0.0, 0.0, sp), sp, tp, tk
    )  # coasting, as the car's query (it does not know the pedal)
    return f[0], f[4]


@njit(cache=True, inline="always")
def _lateral_acceleration(car: np.ndarray, vs: np.ndarray, delta: float, pedal: float) -> float:
    """The car's lateral acceleration now [m/s^2] with the angle ``delta`` [rad] held over its
    next step and, for the single-track car, the pedal of its last step [%] (the car's
    ``lateral_acceleration_mps2``, no external force)."""
    beta, r, v, delta_f = vs[3], vs[4], vs[5], delta * car[_CA.inv_ratio]
    if car[_CA.model] < 0.5:
        p = car[_CA.p : _CA.p + 8]
        fyf, fyr = tyre_forces(beta, r, v, delta_f, p[0], p[1], p[2], p[3])
        return (fyf + fyr + 0.0) / p[4]
    sp, tp, tk = _single_track(car)
    fxf, fxr = _axle_drive(car, pedal)
    d = single_track_rates(
        (vs[0], vs[1], vs[2], beta, r, v, vs[6], vs[7]), delta_f, fxf, fxr, 0.0, 0.0,
        acceleration_x(v, fxf, fxr, sp), sp, tp, tk,
    )  # fmt: skip
    return v * (d[3] + r)


@njit(cache=True, inline="always")
def _vehicle_step(car: np.ndarray, vs: np.ndarray, h: float, delta: float, pedal: float) -> int:
    """The car over ``h`` [s] with the angle ``delta`` [rad] and the pedal [%] held (the car's
    ``step``): the linear car's one RK4 step (refused where unstable), the single-track car's
    equal sub-steps where one would be; 0, else the return code of the failure."""
    v, delta_f = vs[5], delta * car[_CA.inv_ratio]
    if car[_CA.model] < 0.5:
        if h * car[_CA.lam_per_v] > RK4_STABILITY_LIMIT * v:
            return _RC_VEHICLE_RK4
        p = car[_CA.p : _CA.p + 8]
        nx = rk4_step(
            (vs[0], vs[1], vs[2], vs[3], vs[4], v), h, delta_f, _pedal_force(car, pedal), 0.0,
            0.0, (p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7]),
        )  # fmt: skip
        vs[0], vs[1], vs[2], vs[3], vs[4], vs[5] = nx
    else:
        sp, tp, tk = _single_track(car)
        n_sub = substeps(h, car[_CA.lam_per_v], v, car[_CA.inv_sigma], RK4_STABILITY_LIMIT)
        h_sub = h / n_sub
        fxf, fxr = _axle_drive(car, pedal)
        s = (vs[0], vs[1], vs[2], vs[3], vs[4], v, vs[6], vs[7])
        for _ in range(n_sub):
            s = single_track_step(s, h_sub, delta_f, fxf, fxr, 0.0, 0.0, sp, tp, tk)
        vs[0], vs[1], vs[2], vs[3], vs[4], vs[5], vs[6], vs[7] = s
    total = vs[0] + vs[1] + vs[2] + vs[3] + vs[4] + vs[5] + vs[6] + vs[7]
    if not math.isfinite(total) or not vs[5] > MIN_SPEED_MPS:
        return _RC_VEHICLE_STATE
    return 0


@njit(cache=True)
def _dynamics(
    tree: np.ndarray,
    q: np.ndarray,
    v: np.ndarray,
    omi: np.ndarray,
    jac: np.ndarray,
    yo: np.ndarray,
    ycrb: np.ndarray,
    m_mat: np.ndarray,
    nle: np.ndarray,
    work: np.ndarray,
) -> None:
    """The rigid-body terms of a step (kernels/rigid_body.py ``dynamics``) as a function of its
    own: compiled once, called by :func:`_run` (inlining it there would triple the compile
    time for no measurable speed)."""
    dynamics(tree, q, v, omi, jac, yo, ycrb, m_mat, nle, work)


@njit(cache=True)
def _cabin_force(
    tree: np.ndarray,
    jac: np.ndarray,
    yo: np.ndarray,
    v: np.ndarray,
    nle: np.ndarray,
    base_v: np.ndarray,
    base_a: np.ndarray,
    tau: np.ndarray,
    work: np.ndarray,
) -> None:
    """f_cabin of a step (kernels/rigid_body.py ``cabin_force``) as a function of its own, as
    :func:`_dynamics`."""
    cabin_force(tree, jac, yo, v, nle, base_v, base_a, tau, work)


def _make_run(kernels_digest: str) -> Any:
    """The run, its numba cache keyed by the kernels' source as the core's is."""

    @njit(cache=True)
    def _run(
        dt: float,
        every: int,
        n: int,
        t0: float,
        ref: np.ndarray,
        drv: np.ndarray,
        drv_pedal: np.ndarray,
        drv_steer: np.ndarray,
        ads_own: bool,
        ads: np.ndarray,
        ads_pedal: np.ndarray,
        ads_steer: np.ndarray,
        assist: np.ndarray,
        cabin: np.ndarray,
        base_v: np.ndarray,
        base_a: np.ndarray,
        steering: np.ndarray,
        vs: np.ndarray,
        car: np.ndarray,
        tree: np.ndarray,
        q: np.ndarray,
        v: np.ndarray,
        par: np.ndarray,
        coef: np.ndarray,
        w: np.ndarray,
        m_up: np.ndarray,
        nle: np.ndarray,
        jac: np.ndarray,
        omi: np.ndarray,
        yo: np.ndarray,
        ycrb: np.ndarray,
        rb_work: np.ndarray,
        f_cab: np.ndarray,
        st: np.ndarray,
        gst: np.ndarray,
        outer_log: np.ndarray,
        outer_idx: np.ndarray,
        loop_log: np.ndarray,
        loop_idx: np.ndarray,
        arm_log: np.ndarray,
        joint_log: np.ndarray,
        ystate: np.ndarray,
        status: np.ndarray,
    ) -> None:
        """Outer steps ``status[j0]`` up to ``status[j1]`` of the run (module docstring; the
        caller calls it chunk after chunk); ``status`` (:data:`STATUS`) carries what one chunk
        hands the next and says how it ended."""
        _ = kernels_digest  # part of the cache key only
        na = q.shape[0] - 1
        wi = na
        n_outer = (n - 1) // every + 1
        x_c, y_c, psi_c, r_c, v_c = (
            outer_idx[0], outer_idx[1], outer_idx[2], outer_idx[3], outer_idx[4]
        )  # fmt: skip
        ay_c, yref_c, vref_c, pedal_c = outer_idx[5], outer_idx[6], outer_idx[7], outer_idx[8]
        steer_c, pin_c, draw_c, yads_c, tads_c = (
            loop_idx[0], loop_idx[1], loop_idx[2], loop_idx[3], loop_idx[4]
        )  # fmt: skip
        kind = int(assist[_AS.kind])
        cabin_on = cabin[_CB.on] > 0.5
        eps = steering[_SG.kind] > 0.5
        t_m, t_p = steering[_SG.mechanical_trail], steering[_SG.pneumatic_trail]
        alpha_sl = steering[_SG.sliding_slip]
        gain, limit = assist[_AS.gain], assist[_AS.limit]
        p = car[_CA.p : _CA.p + 8]
        inv_ratio = car[_CA.inv_ratio]
        pedal_last = status[_SS.pedal]
        steps = int(status[_SS.steps])
        t_plant = status[_SS.t_s]
        saturated = status[_SS.saturated] > 0.5
        drv_out = np.zeros(5)
        ads_out = np.zeros(5)
        sensor_nm = status[_SS.sensor]
        status[_SS.rc] = 0.0
        for j in range(int(status[_SS.j0]), min(int(status[_SS.j1]), n_outer)):
            status[_SS.outer] = j
            # begin: reference (sampled at t0 + j every dt before the run) -> reasoning ->
            # loads (none) -> cabin -> steering, at the outer rate
            delta = _road_angle(eps, q, st)
            x, y, psi, beta, r, speed = vs[0], vs[1], vs[2], vs[3], vs[4], vs[5]
            row = outer_log[j]
            row[yref_c], row[vref_c] = ref[j, 0], ref[j, 1]
            if not _reason(drv, drv_pedal, drv_steer, ref[j, 2], ref[j, 1], ref[j, 3],
                           x, y, psi, beta, speed, drv_out):  # fmt: skip
                status[_SS.rc] = _RC_REASONING
                return
            pedal = drv_out[0]
            if ads_own:
                if not _reason(ads, ads_pedal, ads_steer, ref[j, 2], ref[j, 1], ref[j, 4],
                               x, y, psi, beta, speed, ads_out):  # fmt: skip
                    status[_SS.rc] = _RC_REASONING
                    return
            else:
                for i in range(5):
                    ads_out[i] = drv_out[i]
            if not math.isfinite(delta):
                status[_SS.rc] = _RC_VEHICLE_INPUT
                return
            a_y = _lateral_acceleration(car, vs, delta, pedal_last)
            if cabin_on:  # the car's motion, held over the outer step (hold_cabin_motion); the
                # linear car's rates: the plan keeps cabin loads on the single-track car out
                d = rates(
                    psi, beta, r, speed, delta * inv_ratio, _pedal_force(car, pedal), 0.0, 0.0,
                    p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7],
                )  # fmt: skip
                ax, ay = cabin_acceleration(
                    beta, r, d[4], d[5], speed * (d[3] + r), cabin[_CB.px], cabin[_CB.py]
                )
                base_v[5], base_a[0], base_a[1], base_a[5] = r, ax, ay, d[4]
            if eps:  # the aligning load, held over the outer step (hold_aligning_load)
                fy0, alpha_f = _front_force(car, vs, delta)
                fy1, _ = _front_force(car, vs, delta + ALIGNING_STEP_RAD)
                st[_ST.aligning0], st[_ST.aligning_slope] = aligning_load(
                    fy0, fy1, alpha_f, inv_ratio, t_m, t_p, alpha_sl
                )
                st[_ST.theta0], st[_ST.speed] = delta, speed
            row[x_c], row[y_c], row[psi_c], row[r_c], row[v_c] = x, y, psi, r, speed
            row[ay_c], row[pedal_c] = a_y, pedal
            # advance: ads -> arm, at the physics rate
            k0 = j * every
            delta_sum = 0.0
            d0, d1, d2 = drv_out[2], drv_out[3], drv_out[4]
            a0, a1, a2 = ads_out[2], ads_out[3], ads_out[4]
            for k in range(k0, min(k0 + every, n)):
                since = (k - k0) * dt
                delta, steer0 = q[wi], _road_angle(eps, q, st)
                for i in range(na):
                    joint_log[k, i] = q[i]
                d_raw = d0 + since * (d1 + 0.5 * since * d2)
                d_raw_dot = d1 + since * d2
                t_k = k * dt
                if kind == 0:
                    t_ads, y_ads = 0.0, math.nan
                else:
                    y_ads = a0 + since * (a1 + 0.5 * since * a2)
                    t9 = eq9_torque(gain, delta, y_ads)
                    if kind == 2:
                        t9 = yielding_authority(
                            ystate, assist[_AS.onset], assist[_AS.full], assist[_AS.amin],
                            assist[_AS.tau_yield], assist[_AS.tau_recover], t9, sensor_nm, t_k,
                        ) * t9  # fmt: skip
                    t_ads, saturated = saturate(t9, limit)
                _dynamics(tree, q, v, omi, jac, yo, ycrb, m_up, nle, rb_work)
                if cabin_on:  # f_cabin at this step's (q, v)
                    _cabin_force(tree, jac, yo, v, nle, base_v, base_a, f_cab, rb_work)
                steps += 1
                rc = core_step(
                    m_up, nle, jac, omi, q, v, par, coef, w, d_raw, d_raw_dot, d2, t_ads,
                    steps, f_cab, st, gst,
                )  # fmt: skip
                if rc != RC_OK:
                    status[_SS.rc] = rc
                    return
                t_plant += dt
                for i in range(_W_OUT):
                    arm_log[k, i] = w[i]
                sensor_nm = w[_W_SENSOR]
                lrow = loop_log[k]
                lrow[steer_c], lrow[draw_c], lrow[yads_c], lrow[tads_c] = delta, d_raw, y_ads, t_ads
                lrow[pin_c] = steer0
                delta_sum += 0.5 * (steer0 + _road_angle(eps, q, st))
            status[_SS.steps], status[_SS.t_s] = steps, t_plant
            status[_SS.saturated] = 1.0 if saturated else 0.0
            status[_SS.sensor] = sensor_nm
            # vehicle, over the outer step that just ran (none after the last logged step)
            if k0 + every < n:
                delta_mean = delta_sum / every
                if not (math.isfinite(delta_mean) and math.isfinite(pedal)):
                    status[_SS.rc] = _RC_VEHICLE_INPUT
                    return
                pedal_last = status[_SS.pedal] = pedal
                rc = _vehicle_step(car, vs, dt * every, delta_mean, pedal)
                if rc != 0:
                    status[_SS.rc] = rc
                    return

    return _run


_run = _make_run(source_digest())


def _reasoning_vector(spec: StraightRoadSpec) -> np.ndarray:
    """An agent's :data:`REASON` vector from its spec."""
    p = spec.params
    out = np.zeros(REASON.size)
    out[REASON.thw], out[REASON.hd] = p.headway_time_s, p.headway_gain_pct_per_m
    out[REASON.hv], out[REASON.tau_p] = p.velocity_gain_pct_per_mps, p.pedal_delay_s
    out[REASON.h], out[REASON.tp] = spec.gain_rad_per_m, spec.gaze_time_s
    out[REASON.tau_sw], out[REASON.hw] = p.steering_delay_s, spec.half_width_s
    if spec.frozen_steering_rad is not None:
        out[REASON.frozen], out[REASON.frozen_rad] = 1.0, spec.frozen_steering_rad
    return out


def _delay_lines(spec: StraightRoadSpec) -> tuple[np.ndarray, np.ndarray]:
    """An agent's empty pedal and steering delay lines (as TaskReasoning's)."""
    p = spec.params
    return (
        new_delay(spec.dt_s, p.pedal_delay_s),
        new_delay(spec.dt_s, 2.0 * p.steering_delay_s),
    )


@dataclass
class CompiledPlan:
    """What :func:`run_compiled` needs of a run's blocks, gathered by :func:`compiled_plan`."""

    driver: StraightRoadSpec
    ads: StraightRoadSpec | None  # the ADS's own reasoning, None when shared or off
    assist_kind: int  # 0 none, 1 eq. 9, 2 yielding
    yielding: YieldingAds | None


def compiled_plan(b: Blocks) -> CompiledPlan | str:
    """The plan of the compiled run of ``b``, or why it runs in ``OuterLoop`` (a sentence)."""
    arm = b.arm
    if not isinstance(arm, CompiledArm):
        return "the arm engine is not the compiled one (reference engine or hands off)"
    cabin_on = type(b.cabin) is CabinBlock
    if not (cabin_on or type(b.cabin) is NoCabin) or cabin_on != (arm.cabin is not None):
        return "the cabin block is not a built-in one"
    steering = type(b.steering)
    if steering not in (PaperColumn, EpsSteering) or arm.plant.eps != (steering is EpsSteering):
        return "the steering system is not the paper's column or the built-in EPS"
    if type(b.reference) is not RunReference:
        return "the reference is a road"
    if not isinstance(b.loads, NoLoads):
        return "loads act on the car"
    veh = b.vehicle
    if not ((type(veh) is Vehicle and veh.compiled) or type(veh) is SingleTrackVehicle):
        return "the vehicle is not a built-in model (the linear or the single-track car)"
    if cabin_on and type(veh) is not Vehicle:
        return "cabin loads on the single-track car (blocks/cabin.py takes the linear car's motion)"
    rs = b.reasoning
    driver = rs.driver.straight_road_spec()
    if driver is None:
        return (
            "the driver's steering law is not the paper's eq. 2 on the straight road (a road, a "
            "plug-in, MacAdam's preview, or the two-point law, whose near point samples the "
            "reference at t + D / V: a time off the outer grid that depends on the car's speed, "
            "which only OuterLoop's reference block evaluates)"
        )
    ads_block = b.ads
    own = rs.ads is not rs.driver
    yielding: YieldingAds | None = None
    if isinstance(ads_block, NoAssist):
        kind, own = 0, False
    elif isinstance(ads_block, PaperAssist):
        kind = 1
    elif isinstance(ads_block, PluginAssist) and type(ads_block.actuator.assist) is YieldingAds:
        kind, yielding = 2, ads_block.actuator.assist
    else:
        return "the assist is a plug-in"
    ads = rs.ads.straight_road_spec() if own else None
    if own and ads is None:
        return "the ADS's reasoning is not eq. 2 on the straight road"
    if rs.ads_drives_pedal:
        return "the ADS drives the pedal (hands off)"
    return CompiledPlan(driver, ads, kind, yielding)


def _reference_samples(b: Blocks, plan: CompiledPlan, n_outer: int) -> np.ndarray:
    """Per outer step j: y_ref, V_ref (logged), x_ref, and the driver's and the ADS's eq. 2
    targets T_p ahead, from the reference block's own functions at the loop's own times."""
    tm = b.timing
    ref = b.reference
    d, a = plan.driver, plan.ads
    # Elementwise exactly OuterLoop.begin's t_out = t0 + j * every * dt.
    t = tm.t0_s + (np.arange(n_outer) * tm.every) * tm.dt_s
    out = np.zeros((n_outer, 5))
    out[:, 0], out[:, 1] = sample_times(ref.lateral, t), sample_times(ref.speed, t)
    out[:, 2] = sample_times(d.x_of_t, t)
    if d.frozen_steering_rad is None:
        out[:, 3] = sample_times(d.target_of_t, t + d.gaze_time_s)
    if a is not None:
        out[:, 4] = sample_times(a.target_of_t, t + a.gaze_time_s)
    return out


def run_compiled(
    b: Blocks,
    plan: CompiledPlan,
    outer_log: np.ndarray,
    outer_idx: np.ndarray,
    loop_log: np.ndarray,
    loop_idx: np.ndarray,
    arm_log: np.ndarray,
    joint_log: np.ndarray,
) -> bool:
    """Run ``b`` compiled into the loop's logs (``OuterLoop``'s arrays and column indices);
    leaves the plant, vehicle and assist in their final states. Returns False when the run
    failed: the blocks are then back in their initial states (and the logs to be refilled),
    for ``OuterLoop`` to reproduce the failure with its own message."""
    warm_up()
    tm = b.timing
    arm = b.arm
    assert isinstance(arm, CompiledArm)
    assert isinstance(b.vehicle, Vehicle | SingleTrackVehicle)
    core, plant, veh = arm.core, arm.plant, b.vehicle
    n_outer = (tm.n_steps - 1) // tm.every + 1
    ref = _reference_samples(b, plan, n_outer)
    drv = _reasoning_vector(plan.driver)
    drv_pedal, drv_steer = _delay_lines(plan.driver)
    if plan.ads is not None:
        ads = _reasoning_vector(plan.ads)
        ads_pedal, ads_steer = _delay_lines(plan.ads)
    else:
        ads, ads_pedal, ads_steer = drv, drv_pedal, drv_steer  # unused
    assist = np.zeros(ASSIST.size)
    assist[ASSIST.kind] = plan.assist_kind
    actuator = b.ads.actuator
    if actuator is not None:
        assist[ASSIST.limit] = actuator.limit_nm
        y = plan.yielding
        if y is None:
            assist[ASSIST.gain] = actuator.paper_gain
        else:
            assist[ASSIST.gain] = y.gain_nm_per_rad
            assist[ASSIST.onset], assist[ASSIST.full] = y.onset_torque_nm, y.full_yield_torque_nm
            assist[ASSIST.amin] = y.min_authority
            assist[ASSIST.tau_yield] = y.yield_time_s
            assist[ASSIST.tau_recover] = y.recover_time_s
    cabin = np.zeros(CABIN.size)
    if arm.cabin is not None:
        assert isinstance(b.cabin, CabinBlock)
        cabin[CABIN.on] = 1.0
        cabin[CABIN.px], cabin[CABIN.py] = b.cabin.params.driver_position_m[:2]
    base_v, base_a = np.zeros(6), np.zeros(6)  # the cabin's (0, omega) and (a_O, alpha)
    steering = np.zeros(STEERING.size)
    if plant.eps:
        sp = b.steering.params
        steering[STEERING.kind] = 1.0
        steering[STEERING.mechanical_trail] = sp.mechanical_trail_m
        steering[STEERING.pneumatic_trail] = sp.pneumatic_trail_m
        steering[STEERING.sliding_slip] = sp.sliding_slip_angle_rad
    ystate = plan.yielding.state if plan.yielding is not None else new_yield_state()
    car, vs = _car(veh)
    nv, nj = plant.nv, plant.model.njoints
    tree = tree_vector(plant.model)
    status = np.zeros(STATUS.size)
    status[STATUS.steps], status[STATUS.t_s] = plant.step_count, plant.t_s
    status[STATUS.pedal], peaks = _car_pedal_and_peaks(veh)
    # What a failed run restores (the replay starts where this run started).
    start = (plant.q.copy(), plant.v.copy(), plant.t_s, vs.copy(), veh.t_s, ystate.copy(),
             core.work.copy(), plant.steer.copy(), plant.cabin_gen_force.copy(),
             float(status[STATUS.pedal]))  # fmt: skip
    scratch = (
        np.asfortranarray(np.zeros((nv, nv))), np.zeros(nv), np.asfortranarray(np.zeros((6, nv))),
        np.zeros((nj, 12)), np.zeros((nj, YO_COLS)), np.zeros((nj, YO_COLS)),
        np.zeros((nj, WORK_COLS)),
    )  # fmt: skip
    for j0 in range(0, n_outer, CHUNK_OUTER_STEPS):
        status[STATUS.j0], status[STATUS.j1] = j0, j0 + CHUNK_OUTER_STEPS
        _run(
            tm.dt_s, tm.every, tm.n_steps, tm.t0_s, ref,
            drv, drv_pedal, drv_steer, plan.ads is not None, ads, ads_pedal, ads_steer,
            assist, cabin, base_v, base_a, steering, vs, car,
            tree, plant.q, plant.v, core.parameters, core.coefficients, core.work, *scratch,
            plant.cabin_gen_force, plant.steer, plant.grip_state,
            outer_log, outer_idx, loop_log, loop_idx, arm_log, joint_log, ystate, status,
        )  # fmt: skip
        if status[STATUS.rc] != 0.0:
            break
    if status[STATUS.rc] != 0.0:
        q0, v0, pt0, vs0, vt0, y0, w0, st0, f0, pedal0 = start
        plant.set_state(q0, v0, t_s=pt0)
        plant.steer[:], plant.cabin_gen_force[:] = st0, f0
        _set_car(veh, vs0, vt0, pedal0, peaks)
        ystate[:] = y0
        core.work[:] = w0
        return False
    plant.set_clock(float(status[STATUS.t_s]), int(status[STATUS.steps]))
    t_v = veh.t_s
    h = tm.dt_s * tm.every
    for j in range(n_outer):
        if (j + 1) * tm.every < tm.n_steps:  # the outer steps after which the car stepped
            t_v += h  # as Vehicle.step advances its clock, step by step
    a_y = np.abs(outer_log[:n_outer, outer_idx[5]])  # what the car's lateral acceleration gave
    peak = max(peaks[0], float(a_y.max())), max(peaks[1], float(a_y.max()))  # no external force
    _set_car(veh, vs, t_v, float(status[STATUS.pedal]), peak)
    if actuator is not None:
        actuator.saturated = bool(status[STATUS.saturated])
    if plan.yielding is not None:
        plan.yielding.authority = float(ystate[0])
    if arm.cabin is not None:  # the motion of the last outer step, as hold_cabin_motion leaves it
        a, w = base_a.tolist(), base_v.tolist()
        arm.cabin.set_motion(
            CabinMotion((a[0], a[1], a[2]), (w[3], w[4], w[5]), (a[3], a[4], a[5]))
        )
    return True


def _car(veh: Vehicle | SingleTrackVehicle) -> tuple[np.ndarray, np.ndarray]:
    """The car's :data:`CAR` vector and its state (x, y, psi, beta, r, V, then the single-track
    car's lagged slip angles; 0 for the linear car's)."""
    vp = veh.params
    car, vs = np.zeros(CAR.size), np.zeros(8)
    car[CAR.inv_ratio] = 1.0 / vp.steering_ratio
    car[CAR.max_drive], car[CAR.max_brake] = vp.max_drive_accel_mps2, vp.max_brake_accel_mps2
    car[CAR.mass] = vp.mass_kg
    if isinstance(veh, Vehicle):
        car[CAR.span("p")] = veh.kernel_parameters
        car[CAR.lam_per_v] = veh.rk4_bound_per_speed
        vs[:6] = veh.state
    else:
        car[CAR.model] = 1.0
        car[CAR.span("st_p")] = veh.kernel_parameters
        tp, kind = veh.tyre
        car[CAR.span("st_tp")], car[CAR.tyre_kind] = tp, kind
        car[CAR.lam_per_v], car[CAR.inv_sigma] = veh.substep_rates_per_speed
        car[CAR.drive_front], car[CAR.brake_front] = vp.drive_front_share, vp.brake_front_share
        vs[:] = veh.full_state
    return car, vs


def _car_pedal_and_peaks(veh: Vehicle | SingleTrackVehicle) -> tuple[float, tuple[float, float]]:
    """The single-track car's pedal of its last step [%] and its two lateral-acceleration peaks
    [m/s^2] (0 for the linear car, which has neither)."""
    if isinstance(veh, Vehicle):
        return 0.0, (0.0, 0.0)
    peaks = veh.peak_lateral_acceleration_mps2, veh.peak_tyre_lateral_acceleration_mps2
    return veh.last_pedal_pct, peaks


def _set_car(
    veh: Vehicle | SingleTrackVehicle,
    vs: np.ndarray,
    t_s: float,
    pedal: float,
    peaks: tuple[float, float],
) -> None:
    """Leave the car in the state ``vs`` (:func:`_car`'s order) at ``t_s`` [s], with the
    single-track car's last pedal [%] and peaks [m/s^2]."""
    if isinstance(veh, Vehicle):
        veh.set_state(vs[:6], t_s=t_s)
    else:
        veh.restore(tuple(vs.tolist()), t_s=t_s, pedal_pct=pedal, peaks=peaks)


def _dummy_args() -> tuple[Any, ...]:
    """Arguments of :func:`_run` for a run of no steps, with the types every real call has
    (compiling it for them compiles the function a real run calls)."""
    nv, nj = 9, 10
    f64 = np.zeros
    return (
        0.005, 4, 0, 0.0, f64((1, 5)),
        f64(REASON.size), new_delay(0.02, 0.4), new_delay(0.02, 0.2), False,
        f64(REASON.size), new_delay(0.02, 0.4), new_delay(0.02, 0.2),
        f64(ASSIST.size), f64(CABIN.size), f64(6), f64(6), f64(STEERING.size), f64(8),
        f64(CAR.size),
        f64(10), f64(nv), f64(nv), f64(PAR.size), f64((200, 4, nv - 1)), f64(WORK.size),
        np.asfortranarray(f64((nv, nv))), f64(nv), np.asfortranarray(f64((6, nv))),
        f64((nj, 12)), f64((nj, YO_COLS)), f64((nj, YO_COLS)), f64((nj, WORK_COLS)),
        f64(nv), f64(STEER.size), f64(GRIP_STATE.size),
        f64((1, 9)), np.zeros(9, dtype=np.int64), f64((1, 5)), np.zeros(5, dtype=np.int64),
        f64((1, OUTPUT.size)), f64((1, nv - 1)), new_yield_state(), f64(STATUS.size),
    )  # fmt: skip


def _dummy_run() -> None:
    """Compile (or load) :func:`_run` by running it for no steps."""
    _run(*_dummy_args())


def _cache_is_warm() -> bool | None:
    """Whether numba's on-disk cache holds :func:`_run` for these types (None: unknown)."""
    try:
        sig = tuple(typeof(a) for a in _dummy_args())
        disp: Any = _run
        cache = disp._cache
        return bool(
            cache._index_key(sig, disp.targetctx.codegen()) in cache._cache_file._load_index()
        )
    except Exception:  # numba's internals differ: say nothing rather than guess
        return None


_WARM = False


def warm_up(verbose: bool = True) -> None:
    """Compile (or load from numba's cache) the compiled run once per process; prints one line
    to stderr when it has to compile."""
    global _WARM
    if _WARM:
        return
    if verbose and _cache_is_warm() is False:
        print("compiling the closed loop (first use only, ~20 s)...", file=sys.stderr)
    _dummy_run()
    _WARM = True
