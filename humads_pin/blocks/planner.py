"""Human motion planner (paper section II.B): desired joint angles from a steering angle.

Weighted least-squares inverse kinematics on virtual markers, as OpenSim's IK does in HuMADS:
hand markers (high weight) on the rim grip points at the reference steering angle, elbow markers
(low weight) at their nominal driving positions to keep a natural posture. Shoulder markers of
the paper add nothing here because our shoulder centres are fixed to the thorax.

Solving IK every control step is slow and unnecessary: q_d depends on the steering angle only, so
:class:`PostureTable` solves it once on a grid and interpolates with cubic splines, giving
q_d(delta), dq_d/d delta and d2q_d/d delta2, hence q_d_dot and q_d_ddot by the chain rule.
"""

from __future__ import annotations

import functools
import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicSpline

from humads_pin.blocks.body import ELBOW_FRAMES, HAND_FRAMES, RIM_FRAMES
from humads_pin.blocks.plant import ArmWheelPlant
from humads_pin.core import cache as disk
from humads_pin.core.errors import InputError, SimulationError, check_positive
from humads_pin.core.resources import VERSION
from humads_pin.kernels import ik as ik_kernels
from humads_pin.kernels.planner import (
    REGRIP,
    plan_reach,
    soft_saturate,
    spline_interval,
    spline_rates,
    spline_rates_side,
)

__all__ = [
    "HAND_STYLES",
    "HandsParams",
    "MarkerIK",
    "PlannerParams",
    "PostureTable",
    "nominal_posture",
    "soft_saturate",
]

#: How the hands steer (``[hands] style``): ``fixed`` never lets go of the nominal grips (the
#: paper; the wheel is then limited to the hands' reach, ~95 deg); ``hand_over_hand`` and
#: ``push_pull`` regrip (kernels.planner.plan_hands), with long and short strokes.
HAND_STYLES = ("fixed", "hand_over_hand", "push_pull")


@dataclass(frozen=True)
class HandsParams:
    """How the hands hold and regrip the rim (``[hands]`` in a scenario; docs/model.md).

    Every value is ESTIMATE: no study we found gives hand-over-hand timing on a steering wheel.
    The grip times are of the order of the unloading and loading phases of a human grasp
    (Johansson & Westling 1984, precision grip: ~0.1-0.2 s); the move time of a 0.2-0.4 m reach
    along the rim, ~0.4 s, of the order of reaching movements of that amplitude (Fitts-type
    movement times, 0.3-0.6 s). The strokes: hand-over-hand lets go near the end of the hand's
    reach (70 deg of the table's +/-100 deg) and takes hold again well past its nominal grip
    (50 deg on the other side); push-pull keeps each hand on its own side of the rim with a
    shorter stroke (45 deg, 30 deg).
    """

    #: One of :data:`HAND_STYLES`; ``fixed`` (the default) is the paper's model.
    style: str = "fixed"
    #: Time for the grip force to fall to zero (quintic ramp) [s], ESTIMATE.
    release_s: float = 0.15
    #: Time of the hand's move along the rim (quintic) [s], ESTIMATE.
    move_s: float = 0.4
    #: Time for the grip force to rise again (quintic ramp) [s], ESTIMATE.
    grip_s: float = 0.15
    #: Least time both hands hold between two regrips [s], ESTIMATE.
    hold_s: float = 0.1
    #: Least outward rate of the planned angle for a regrip [rad/s], ESTIMATE: a hand far out
    #: on a wheel held still, or turning back, does not let go.
    min_rate_rad_per_s: float = 0.05
    #: Hand angle (from its nominal grip, in steering-angle units) that starts a regrip [rad].
    hand_over_hand_trigger_rad: float = math.radians(70.0)
    #: Hand angle a regripping hand moves to, on the other side of its nominal grip [rad].
    hand_over_hand_target_rad: float = math.radians(50.0)
    push_pull_trigger_rad: float = math.radians(45.0)
    push_pull_target_rad: float = math.radians(30.0)
    #: The wheel's reach when the hands regrip [rad] (the planned angle saturates softly from
    #: 90 % of it): ESTIMATE 2.25 turns, beyond the +/-2 turns the model is asked to steer
    #: (cars lock at about 1.2-1.8 turns; the car's own lock is not modelled).
    wheel_reach_rad: float = 2.25 * 2.0 * math.pi
    #: Largest distance off the rim at which a hand takes hold [m], ESTIMATE: about a hand's
    #: half thickness; a hand the arm has not brought to the rim waits (a relaxed arm lags
    #: its planned posture by decimetres, and a grip spring stretched that far would pull
    #: ~1.5 kN).
    capture_m: float = 0.03

    def __post_init__(self) -> None:
        if self.style not in HAND_STYLES:
            raise InputError(
                f"hands.style={self.style!r} is invalid: allowed: {', '.join(HAND_STYLES)}"
            )
        for f in ("release_s", "move_s", "grip_s", "wheel_reach_rad", "capture_m"):
            check_positive(f"hands.{f}", getattr(self, f))
        for f in ("hold_s", "min_rate_rad_per_s"):
            check_positive(f"hands.{f}", getattr(self, f), allow_zero=True)
        for st in HAND_STYLES[1:]:
            trig, targ = getattr(self, f"{st}_trigger_rad"), getattr(self, f"{st}_target_rad")
            if not (0.0 < trig < math.radians(95.0) and 0.0 <= targ < math.radians(95.0)):
                raise InputError(
                    f"hands.{st}_trigger_rad={trig!r} / _target_rad={targ!r} are invalid: "
                    "allowed 0 < trigger < 95 deg (the hands' reach) and 0 <= target < 95 deg"
                )

    @property
    def regrips(self) -> bool:
        """Whether the hands let go of the rim (any style but ``fixed``)."""
        return self.style != "fixed"

    def vector(self, hand_reach: tuple[float, float]) -> np.ndarray:
        """The regrip planner's parameter vector (kernels.planner ``REGRIP``) for this style,
        with the hand's reach (start, limit) [rad] (the posture table's)."""
        st = self.style if self.regrips else HAND_STYLES[1]
        out = np.zeros(REGRIP.size)
        out[REGRIP.release_s], out[REGRIP.move_s], out[REGRIP.grip_s] = (
            self.release_s, self.move_s, self.grip_s,
        )  # fmt: skip
        out[REGRIP.hold_s], out[REGRIP.min_rate] = self.hold_s, self.min_rate_rad_per_s
        out[REGRIP.trigger_rad] = getattr(self, f"{st}_trigger_rad")
        out[REGRIP.target_rad] = getattr(self, f"{st}_target_rad")
        out[REGRIP.reach_start], out[REGRIP.reach_limit] = hand_reach
        out[REGRIP.capture_m] = self.capture_m
        return out


@dataclass(frozen=True)
class PlannerParams:
    """Virtual-marker weights and the posture grid.

    Weights are ESTIMATE: the paper's Fig. 3 values are not legible in the source; we follow its
    heuristic (extremities weighted far above the posture markers).
    """

    hand_weight: float = 1000.0
    elbow_weight: float = 1.0
    #: Elbow "hint" used once to pick the nominal swivel: below and outside the shoulder-grip
    #: line, as a relaxed driver lets the elbows hang [m], thorax frame, right arm (mirrored
    #: left). ESTIMATE: only its direction matters; it selects the swivel, not the posture.
    elbow_hint_right_m: tuple[float, float, float] = (0.15, -0.30, -0.60)
    #: Grid of steering angles [rad]. Beyond about +/-100 deg a 3+1-DOF arm can no longer keep
    #: its hand on the rim without letting go (regrips: HandsParams).
    grid_min_rad: float = -math.radians(100.0)
    grid_max_rad: float = math.radians(100.0)
    grid_step_rad: float = math.radians(1.0)
    #: Largest hand-to-rim distance accepted on the grid [m].
    hand_tolerance_m: float = 1.0e-3
    #: How far ahead of the current wheel angle the planner plans [rad]: the driver's reference
    #: error saturates smoothly (C2, tanh) towards it. A joint-space PD towards a posture far
    #: from the current one stops pushing the rim the right way: with these arms the static push
    #: on a held wheel grows up to ~80 deg of error and reverses beyond ~90 deg
    #: (tests/test_planner.py). ESTIMATE: 60 deg, with the saturation starting at 75 % (45 deg),
    #: beyond what an overtaking needs (~30 deg of wheel).
    error_reach_rad: float = math.radians(60.0)
    error_soft_fraction: float = 0.75
    #: Absolute reach of the planned angle [rad], saturating from 90 % of it: keeps q_d inside
    #: the posture table (+/-100 deg).
    reach_rad: float = math.radians(95.0)
    reach_soft_fraction: float = 0.9

    def __post_init__(self) -> None:
        if not (self.hand_weight > 0 and self.elbow_weight > 0):
            raise InputError("planner weights must be > 0")
        if not (self.grid_min_rad < 0.0 < self.grid_max_rad and self.grid_step_rad > 0):
            raise InputError("planner grid must span 0 with a positive step")
        for reach, frac in (
            (self.reach_rad, self.reach_soft_fraction),
            (self.error_reach_rad, self.error_soft_fraction),
        ):
            if not (0.0 < frac < 1.0 and reach > 0.0):
                raise InputError("planner reaches must be > 0 with soft fractions in (0, 1)")


#: Unit axis of each Pinocchio revolute joint type, in the joint's frame.
_AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0),
         "JointModelRZ": (0.0, 0.0, 1.0)}  # fmt: skip


def chain_arrays(model: pin.Model) -> tuple[np.ndarray, ...]:
    """The kinematic chain of a driver model as the arrays of kernels/ik.py: per joint its
    parent, ``q`` index, placement in its parent (rotation, translation [m]) and unit axis;
    per marker frame (the hands, the rim grip points, the elbows: HAND_FRAMES, RIM_FRAMES,
    ELBOW_FRAMES) its parent joint and its offset in that joint's frame [m]. Every joint must
    be a one-angle revolute (the URDFs of blocks/body.py are)."""
    nj = model.njoints
    parents = np.array(list(model.parents), dtype=np.int64)
    idx_q = np.zeros(nj, dtype=np.int64)
    rot, pos, axes = np.zeros((nj, 3, 3)), np.zeros((nj, 3)), np.zeros((nj, 3))
    rot[0] = np.eye(3)
    for j in range(1, nj):
        joint = model.joints[j]
        kind = joint.shortname()
        if kind == "JointModelRevoluteUnaligned":
            axes[j] = np.asarray(joint.extract().axis, dtype=float)
        elif kind in _AXES:
            axes[j] = _AXES[kind]
        else:
            raise InputError(f"joint {model.names[j]!r} is a {kind}: the IK needs revolute joints")
        idx_q[j] = joint.idx_q
        rot[j] = model.jointPlacements[j].rotation
        pos[j] = model.jointPlacements[j].translation
    names = (*HAND_FRAMES, *RIM_FRAMES, *ELBOW_FRAMES)
    frames = [model.frames[model.getFrameId(n)] for n in names]
    frame_joint = np.array([f.parentJoint for f in frames], dtype=np.int64)
    frame_pos = np.array([f.placement.translation for f in frames], dtype=float)
    return parents, idx_q, rot, pos, axes, frame_joint, frame_pos


class MarkerIK:
    """Weighted least-squares IK on the arm joints at a given wheel angle (Levenberg-Marquardt).

    ``compiled`` (the default) runs the solve and the hand errors in kernels/ik.py, the same
    algorithm step for step on its own kinematics; ``compiled=False`` runs them here on
    Pinocchio's frame placements and Jacobians (the reference the tests hold it to).
    """

    def __init__(self, plant: ArmWheelPlant, params: PlannerParams, compiled: bool = True) -> None:
        self.plant = plant
        self.params = params
        m = plant.model
        self.hand = [m.getFrameId(n) for n in HAND_FRAMES]
        self.rim = [m.getFrameId(n) for n in RIM_FRAMES]
        self.elbow = [m.getFrameId(n) for n in ELBOW_FRAMES]
        self.elbow_targets = np.zeros((2, 3))
        self.compiled = compiled
        self.chain = chain_arrays(m) if compiled else ()

    def residual(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The markers' weighted residual (12,) [m weighted] and its Jacobian (12, n_arm) at
        ``q``: compiled, or Pinocchio's (as ``compiled``)."""
        if self.compiled:
            p = self.params
            return ik_kernels.marker_residual(
                np.asarray(q, dtype=float), self.chain, self.plant.n_arm, p.hand_weight,
                p.elbow_weight, self.elbow_targets,
            )  # fmt: skip
        return self._residual(q)

    def _residual(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        m, d, p = self.plant.model, self.plant.data, self.params
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        na = self.plant.n_arm
        res, jac = [], []
        wh, we = math.sqrt(p.hand_weight), math.sqrt(p.elbow_weight)
        lwa = pin.LOCAL_WORLD_ALIGNED
        for h in range(2):
            res.append(wh * (d.oMf[self.hand[h]].translation - d.oMf[self.rim[h]].translation))
            jac.append(wh * pin.getFrameJacobian(m, d, self.hand[h], lwa)[:3, :na])
            res.append(we * (d.oMf[self.elbow[h]].translation - self.elbow_targets[h]))
            jac.append(we * pin.getFrameJacobian(m, d, self.elbow[h], lwa)[:3, :na])
        return np.concatenate(res), np.vstack(jac)

    def solve(self, wheel_rad: float, q0: np.ndarray, iters: int = 200) -> np.ndarray:
        """Levenberg-Marquardt from ``q0`` with the wheel held at ``wheel_rad``."""
        if self.compiled:
            p = self.params
            return ik_kernels.marker_solve(
                np.asarray(q0, dtype=float), self.plant.wheel_idx, float(wheel_rad), self.chain,
                self.plant.n_arm, p.hand_weight, p.elbow_weight, self.elbow_targets, iters,
            )  # fmt: skip
        q = q0.copy()
        q[self.plant.wheel_idx] = wheel_rad
        na = self.plant.n_arm
        r, j = self._residual(q)
        cost = float(r @ r)
        lam = 1e-3
        eye = np.eye(na)
        for _ in range(iters):
            jtj, g = j.T @ j, j.T @ r
            step = np.linalg.solve(jtj + lam * (np.diag(np.diag(jtj)) + 1e-9 * eye), -g)
            trial = q.copy()
            trial[:na] += step
            r_t, j_t = self._residual(trial)
            cost_t = float(r_t @ r_t)
            if cost_t < cost:
                q, r, j, cost = trial, r_t, j_t, cost_t
                lam = max(lam / 3.0, 1e-12)
                if np.linalg.norm(step) < 1e-12:
                    break
            else:
                lam *= 4.0
                if lam > 1e12:
                    break
        return q

    def hand_errors_m(self, q: np.ndarray) -> np.ndarray:
        """Distance of each hand from its rim grip point at configuration ``q`` [m]."""
        if self.compiled:
            return ik_kernels.hand_errors(np.asarray(q, dtype=float), self.chain, self.plant.n_arm)
        m, d = self.plant.model, self.plant.data
        pin.forwardKinematics(m, d, q)
        pin.updateFramePlacements(m, d)
        return np.array(
            [
                np.linalg.norm(d.oMf[h].translation - d.oMf[r].translation)
                for h, r in zip(self.hand, self.rim, strict=True)
            ]
        )


def nominal_posture(
    plant: ArmWheelPlant, params: PlannerParams | None = None, compiled: bool = True
) -> np.ndarray:
    """Driving posture at zero steering: hands on the grips, elbows towards the hint
    (``compiled``: the IK of kernels/ik.py, else Pinocchio's, as :class:`MarkerIK`)."""
    p = params or PlannerParams()
    ik = MarkerIK(plant, p, compiled)
    hx, hy, hz = p.elbow_hint_right_m
    ik.elbow_targets[:] = [(hx, hy, hz), (hx, -hy, hz)]
    # Start from arms reaching forward with bent elbows.
    q0 = pin.neutral(plant.model)
    for i, name in enumerate(plant.arm_joint_names):
        if name.endswith("shoulder_flexion"):
            q0[i] = math.radians(40.0)
        elif name.endswith("elbow_flexion"):
            q0[i] = math.radians(60.0)
    return ik.solve(0.0, q0)


#: Largest |J^T r| of the marker cost at a cached posture (``PostureTable._valid``) [m^2/rad
#: weighted]: 175 times what the solver leaves (5.7e-7 at worst on the bundled arm).
_STATIONARY_TOL = 1e-4


def _table_key(plant: ArmWheelPlant, p: PlannerParams) -> tuple[str, dict[str, str]]:
    """The cache name of a posture table and what it is made from: the model's full
    serialisation (kinematics, inertias, frames), the planner parameters, this module's source
    and the libraries that compute it."""
    about = {
        "planner_params": repr(p),
        "humads_pin": VERSION,
        "pinocchio": pin.__version__,
        "numpy": np.__version__,
        "planner_source_sha256": _source_sha256(),
        # The solver's source too: a change of its arithmetic changes the table's last digits.
        "ik_source_sha256": _ik_source_sha256(),
        "model_sha256": hashlib.sha256(plant.model.saveToString().encode()).hexdigest(),
        "wheel_idx": str(plant.wheel_idx),
        "n_arm": str(plant.n_arm),
    }
    return disk.digest(about), about


@functools.cache
def _source_sha256() -> str:
    return hashlib.sha256(Path(__file__).read_bytes()).hexdigest()


@functools.cache
def _ik_source_sha256() -> str:
    return hashlib.sha256(Path(ik_kernels.__file__).read_bytes()).hexdigest()


class PostureTable:
    """q_d(delta) on a grid of steering angles, interpolated by cubic splines per joint.

    The solved grid is cached on disk (humads_pin.core.cache) under a hash of the model, the
    parameters and this code, so a later process loads it instead of repeating the IK (~10 ms
    compiled, kernels/ik.py; ~2 s on Pinocchio from Python); ``cache=False`` always solves.
    ``compiled_ik=False`` solves on Pinocchio from Python (:class:`MarkerIK`), the reference
    the compiled IK is tested against (tests/test_posture_fast.py); it is never cached.
    """

    def __init__(
        self,
        plant: ArmWheelPlant,
        params: PlannerParams | None = None,
        cache: bool = True,
        compiled_ik: bool = True,
    ) -> None:
        cache = cache and compiled_ik
        self.params = p = params or PlannerParams()
        self.n_arm = plant.n_arm
        n_half_lo = round(-p.grid_min_rad / p.grid_step_rad)
        n_half_hi = round(p.grid_max_rad / p.grid_step_rad)
        grid = p.grid_step_rad * np.arange(-n_half_lo, n_half_hi + 1)
        i0 = n_half_lo
        key, about = _table_key(plant, p) if cache else ("", {})
        hit = disk.load("posture", key) if cache else None
        if hit is not None and self._valid(plant, p, grid, hit):
            table, errs = hit["q_table"], hit["hand_errors_m"]
        else:
            table, errs, elbows = self._solve(plant, p, grid, i0, compiled_ik)
            if cache:
                arrays = {"grid_rad": grid, "q_table": table, "hand_errors_m": errs}
                disk.save("posture", key, {**arrays, "elbow_targets_m": elbows}, about)
        if errs.max() > p.hand_tolerance_m:
            bad = int(np.argmax(errs))
            raise SimulationError(
                f"posture IK leaves a hand {errs[bad] * 1e3:.2f} mm off the rim "
                f"at {math.degrees(grid[bad]):.0f} deg (tolerance "
                f"{p.hand_tolerance_m * 1e3:.1f} mm)"
            )
        self.grid_rad = grid
        self.q_table = table
        self.max_hand_error_m = float(errs.max())
        # The zero-angle row, with the elbow markers exactly at their targets.
        self.q_nominal = table[i0].copy()
        spline = CubicSpline(grid, table, axis=0, bc_type="natural")
        # Piecewise coefficients c[k, interval, joint] of (x - x_i)^(3-k), for a fast evaluator.
        # Per interval, a (4 x n) block of the cubic's coefficients (x^3, x^2, x, 1).
        self._coef = np.ascontiguousarray(np.transpose(spline.c, (1, 0, 2)))
        self._x0 = float(grid[0])
        self._h = float(p.grid_step_rad)
        self._nint = grid.size - 1
        reach = min(p.reach_rad, -grid[0], grid[-1])
        #: Saturations of the planned angle (start, limit) [rad]: absolute, and relative to the
        #: current wheel angle.
        self.reach = (p.reach_soft_fraction * reach, reach)
        self.error_reach = (p.error_soft_fraction * p.error_reach_rad, p.error_reach_rad)

    @staticmethod
    def _valid(
        plant: ArmWheelPlant, p: PlannerParams, grid: np.ndarray, hit: dict[str, np.ndarray]
    ) -> bool:
        """Whether a cached table is one the solver gives here (~9 ms for the whole grid).

        The shapes and the grid must match, and every row must be where the solver stops: the
        hands within the tolerance of the rim, at the distance the entry records, and the
        marker cost stationary (``|J^T r|`` under ``_STATIONARY_TOL``; the solver leaves it
        under 6e-7, a posture moved 1e-3 rad along the arm's redundancy gives 7e-5). So a
        damaged entry, one of another arm, or a table shifted by more than ~1e-3 rad is solved
        again; a smaller deliberate edit would pass.
        """
        table = hit.get("q_table", np.empty(0))
        errs = hit.get("hand_errors_m", np.empty(0))
        elbows = hit.get("elbow_targets_m", np.empty(0))
        if not (
            table.shape == (grid.size, plant.n_arm)
            and errs.shape == (grid.size,)
            and elbows.shape == (2, 3)
            and np.array_equal(hit.get("grid_rad", np.empty(0)), grid)
            and np.all(np.isfinite(table))
            and np.all(np.isfinite(errs))
            and np.all(np.isfinite(elbows))
        ):
            return False
        ik = MarkerIK(plant, p)
        ik.elbow_targets[:] = elbows
        q = pin.neutral(plant.model)
        for i, delta in enumerate(grid):
            q[: plant.n_arm] = table[i]
            q[plant.wheel_idx] = delta
            e = ik.hand_errors_m(q).max()
            if not abs(e - errs[i]) <= 1e-9 + 1e-6 * errs[i] or e > p.hand_tolerance_m:
                return False
            r, jac = ik.residual(q)
            if not float(np.max(np.abs(jac.T @ r))) <= _STATIONARY_TOL:
                return False
        return True

    @staticmethod
    def _solve(
        plant: ArmWheelPlant, p: PlannerParams, grid: np.ndarray, i0: int, compiled: bool = True
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """IK on every grid angle: (joint table [rad], worst hand-rim distance per angle [m],
        the elbow markers' targets [m])."""
        ik = MarkerIK(plant, p, compiled)
        q_nom = nominal_posture(plant, p, compiled)
        # Elbow markers sit where the nominal posture puts the elbows; a few fixed-point passes
        # make markers and posture consistent, so the hands are exactly on the rim at zero.
        for _ in range(4):
            pin.forwardKinematics(plant.model, plant.data, q_nom)
            pin.updateFramePlacements(plant.model, plant.data)
            ik.elbow_targets[:] = [plant.data.oMf[f].translation for f in ik.elbow]
            q_nom = ik.solve(0.0, q_nom)
        if compiled:  # the same march, in one compiled call
            table, errs = ik_kernels.solve_table(
                q_nom, grid, i0, plant.wheel_idx, ik.chain, plant.n_arm, p.hand_weight,
                p.elbow_weight, ik.elbow_targets, 200,
            )  # fmt: skip
            return table, errs, ik.elbow_targets.copy()
        table = np.zeros((grid.size, plant.n_arm))
        errs = np.zeros(grid.size)
        # March outwards from zero, warm-starting each solve from its neighbour.
        for order in (range(i0, grid.size), range(i0, -1, -1)):
            q = q_nom.copy()
            for i in order:
                q = ik.solve(float(grid[i]), q)
                table[i] = q[: plant.n_arm]
                errs[i] = ik.hand_errors_m(q).max()
        return table, errs, ik.elbow_targets.copy()

    def evaluate(self, delta_rad: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, dq/d delta, d2q/d delta2) at a steering angle."""
        r = self.desired(delta_rad, 1.0, 0.0)
        return r[0], r[1], r[2]

    @property
    def spline_coefficients(self) -> np.ndarray:
        """The splines' cubic coefficients (n_intervals, 4, n_arm), per interval the rows of
        (x^3, x^2, x, 1) in x = delta - (x0 + i h) [rad^-2, rad^-1, 1, rad]; read-only view."""
        view = self._coef.view()
        view.flags.writeable = False
        return view

    @property
    def spline_grid(self) -> tuple[float, float, int]:
        """The splines' uniform grid: first knot x0 [rad], spacing h [rad], interval count."""
        return self._x0, self._h, self._nint

    def _interval(self, delta_rad: float) -> tuple[int, float]:
        i, x = spline_interval(delta_rad, self._x0, self._h, self._nint)
        if i < 0:
            lo, hi = math.degrees(self.grid_rad[0]), math.degrees(self.grid_rad[-1])
            raise SimulationError(
                f"reference steering angle {math.degrees(delta_rad):.1f} deg is "
                f"outside the posture table [{lo:.0f}, {hi:.0f}] deg"
            )
        return i, x

    def plan(
        self,
        delta_r: float,
        r_dot: float,
        r_ddot: float,
        delta: float,
        delta_dot: float,
        reach: tuple[float, float] | None = None,
        error_reach: tuple[float, float] | None = None,
    ) -> tuple[float, float, float]:
        """The angle the planner plans for, from the driver's reference and the wheel's state.

        Within reach (every normal manoeuvre) it is the reference itself. Otherwise the error to
        the current wheel angle saturates smoothly at ``error_reach`` and the result at
        ``reach``; rates and accelerations follow by the chain rule (the wheel's acceleration,
        unknown to the planner, taken as zero), so q_d_dot and q_d_ddot never jump. ``reach``
        (start, limit) [rad] replaces the table's absolute reach and ``error_reach`` its lead on
        the wheel: the regrips' (:meth:`wheel_reach`, :meth:`lead_reach`; each hand's own reach
        is then applied to it, kernels.planner.plan_hands).
        """
        (ea, el), (ra, rl) = error_reach or self.error_reach, reach or self.reach
        return plan_reach(delta_r, r_dot, r_ddot, delta, delta_dot, ea, el, ra, rl)

    def desired(self, delta_r: float, delta_r_dot: float, delta_r_ddot: float) -> np.ndarray:
        """Rows q_d, q_d_dot, q_d_ddot (3 x n) for a reference angle and its derivatives.

        Chain rule on the spline: q_d_dot = q' d_dot, q_d_ddot = q'' d_dot^2 + q' d_ddot
        (kernels.planner.spline_rates, as the compiled core).
        """
        i, x = self._interval(delta_r)
        out = np.empty((3, self.n_arm))
        spline_rates(self._coef, i, x, delta_r_dot, delta_r_ddot, out[0], out[1], out[2])
        return out

    def wheel_reach(self, hands: HandsParams) -> tuple[float, float]:
        """The planned wheel angle's saturation (start, limit) [rad] when the hands regrip:
        ``hands.wheel_reach_rad``, soft from the table's soft fraction of it."""
        return self.params.reach_soft_fraction * hands.wheel_reach_rad, hands.wheel_reach_rad

    def lead_reach(self, hands: HandsParams) -> tuple[float, float]:
        """The planned angle's lead on the wheel (start, limit) [rad] when the hands regrip:
        the wheel's reach, i.e. no lead limit. A plan limited to a lead on the wheel moves
        with the wheel once saturated: a wheel stalled at one hand's reach during a regrip
        then catches up by positive feedback (with a 20 deg lead it spun at 15 rad/s on a free
        column, a 150 N hand-force step per 5 ms). The hands' own reach, per hand on the rim
        (kernels.planner.plan_hands), bounds the plan instead."""
        return self.wheel_reach(hands)

    def desired_hands(self, hands: np.ndarray, side: np.ndarray) -> np.ndarray:
        """Rows q_d, q_d_dot, q_d_ddot (3 x n) with each arm at its own hand's angle.

        Args:
            hands: (3, 2), per hand (right, left) the planned angle [rad], rate [rad/s] and
                acceleration [rad/s^2] (kernels.planner.plan_hands).
            side: each arm joint's arm, 0.0 right, 1.0 left (n,).
        """
        out = np.empty((3, self.n_arm))
        for b in range(2):
            i, x = self._interval(float(hands[0, b]))
            spline_rates_side(
                self._coef, i, x, float(hands[1, b]), float(hands[2, b]), side, float(b),
                out[0], out[1], out[2],
            )  # fmt: skip
        return out
