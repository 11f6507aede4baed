"""The step-wise simulation API: one run advanced one outer step (20 ms) at a time by the caller.

A :class:`Session` builds the same blocks :func:`~humads_pin.experiments.run.run` does and runs
the same outer step (sim/loop.py ``OuterLoop``, the one loop body), so stepping a whole run
through it and calling :meth:`Session.result` gives the run's :class:`RunResult` (signals,
metrics, score) equal to ``run``'s (tested to 1e-12; it is the same arithmetic). Between steps
the caller may stand in for two blocks (``external``, sim/builder.py ``EXTERNAL_BLOCKS``):

- ``"vehicle"``: the caller simulates the car; each :meth:`Session.step` takes the vehicle state
  at the step's start (:data:`~humads_pin.blocks.external.VEHICLE_STATE_KEYS`) and returns the
  wheel angle averaged over the step (what the bicycle model would be stepped with), the pedal
  and the loads, and the wheel, hand and column quantities at the step's end.
- ``"ads"``: the caller is the assist; each step takes ``ads_torque_nm``, held over the step's
  physics steps behind the scenario's actuator limit; :meth:`Session.observation` gives the
  :class:`~humads_pin.blocks.ads.protocol.AdsObservation` a plug-in would see at the step's
  start.

docs/api.md ("Step-wise simulation") has a worked example with a user's own vehicle model.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from humads_pin.blocks.ads.protocol import AdsObservation
from humads_pin.blocks.arm import output_columns
from humads_pin.blocks.external import VEHICLE_STATE_KEYS, ExternalVehicle, HeldTorque
from humads_pin.blocks.road_reference import RoadRunReference
from humads_pin.blocks.vehicle import MIN_SPEED_MPS
from humads_pin.core.config import quote, unknown_key
from humads_pin.core.errors import InputError
from humads_pin.experiments.run import finish_run, gains_for, models_for
from humads_pin.scenario.conditions import CONDITIONS
from humads_pin.scenario.conditions import condition as lookup_condition
from humads_pin.scenario.scenario import Scenario, load_scenario
from humads_pin.sim.builder import EXTERNAL_BLOCKS, Blocks, build
from humads_pin.sim.loop import OuterLoop, run_result
from humads_pin.sim.models import Models
from humads_pin.sim.result import RunResult

__all__ = ["ADS_TORQUE_KEY", "OUTPUT_KEYS", "Session"]

#: The input key of an external assist's column torque [N m].
ADS_TORQUE_KEY = "ads_torque_nm"

#: What :meth:`Session.step` returns (units in the names): the time at the step's end; the
#: wheel angle and rate at its end; the wheel angle averaged over it (trapezoidal: the bicycle
#: model's input over the step), the pedal and the external loads held over it; the torques of
#: the step's last physics step (the hands', the column sensor's, the column's self-aligning,
#: the ADS's after its limit); and the magnitude of the rim's force on each hand.
OUTPUT_KEYS: tuple[str, ...] = (
    "time_s",
    "steering_angle_rad",
    "steering_rate_radps",
    "steering_angle_mean_rad",
    "pedal_pct",
    "lateral_force_n",
    "yaw_moment_nm",
    "driver_torque_nm",
    "sensor_torque_nm",
    "column_torque_nm",
    "ads_torque_nm",
    "right_hand_force_n",
    "left_hand_force_n",
)

_ARM = output_columns()


class Session:
    """One run, stepped by the caller at the outer rate.

    Args:
        scenario: a :class:`Scenario`, a TOML path or bundled name, or None (the paper's).
        condition: a shared-control condition (a key of ``CONDITIONS`` or an alias).
        mode: a driver mode of the scenario (ignored hands-off).
        external: the blocks the caller drives, a subset of ``{"vehicle", "ads"}``.
        models: prebuilt models (default: this process's cache).

    Raises:
        InputError: an unknown condition, mode or external block; an external assist in a
            condition with the ADS off; cabin loads with an external vehicle.
    """

    def __init__(
        self,
        scenario: Scenario | str | Path | None = None,
        condition: str = "no_conflict",
        mode: str | None = None,
        *,
        external: Iterable[str] = (),
        models: Models | None = None,
    ) -> None:
        self.scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        name = lookup_condition(condition).name
        self.condition = CONDITIONS[name]
        self.gains = gains_for(self.scenario, name, mode)
        # One name is one block (iterating a str would check its letters).
        ext = frozenset([external] if isinstance(external, str) else external)
        for block in sorted(ext):
            if block not in EXTERNAL_BLOCKS:
                raise unknown_key("external", block, EXTERNAL_BLOCKS, what="external block")
        self.external = ext
        self.models = models or models_for(self.scenario)
        #: The keys :meth:`step` takes, all required.
        self.input_keys: tuple[str, ...] = (
            *(VEHICLE_STATE_KEYS if "vehicle" in ext else ()),
            *((ADS_TORQUE_KEY,) if "ads" in ext else ()),
        )
        self._blocks: Blocks | None = None
        self.reset()

    # ------------------------------------------------------------------------ the run --

    def reset(self) -> dict[str, float]:
        """Start the run again from its first step; returns the outputs at the start (the
        wheel at rest, no loads; the averaged angle NaN)."""
        b = build(self.scenario, self.condition, self.gains, self.models, self.external)
        self._blocks = b
        b.loop = "OuterLoop, step by step (a session: the caller acts between outer steps)"
        self._loop = OuterLoop(b)
        self._j = 0
        self._begun = False
        self._wall_s = 0.0
        self._outputs = self._read_outputs(t_s=0.0, k=None)
        if "vehicle" not in self.external:
            self._begin()  # the outer-rate blocks of the first step: the observation is ready
        return dict(self._outputs)

    @property
    def blocks(self) -> Blocks:
        """The run's built blocks (sim/builder.py)."""
        assert self._blocks is not None
        return self._blocks

    @property
    def dt_out_s(self) -> float:
        """The outer step [s]: the time one :meth:`step` advances."""
        return self.blocks.timing.dt_out_s

    @property
    def n_steps(self) -> int:
        """Outer steps in the run (the last may be shorter: it ends at the run's duration)."""
        return self._loop.n_outer

    @property
    def steps_done(self) -> int:
        """Outer steps run since the last :meth:`reset`."""
        return self._j

    @property
    def done(self) -> bool:
        """Whether every outer step has run (then :meth:`result`)."""
        return self._j >= self._loop.n_outer

    @property
    def start_state(self) -> dict[str, float]:
        """The run's start as a vehicle state (:data:`VEHICLE_STATE_KEYS`): the reference's
        start pose and speed, no side slip, yaw rate or lateral acceleration."""
        start = self.blocks.reference.initial_state()
        return {
            "x_m": start.get("x_m", 0.0),
            "y_m": start.get("y_m", 0.0),
            "psi_rad": start.get("psi_rad", 0.0),
            "sideslip_rad": 0.0,
            "yaw_rate_radps": 0.0,
            "speed_mps": start["speed_mps"],
            "lateral_accel_mps2": 0.0,
        }

    def step(self, inputs: Mapping[str, float] | None = None) -> dict[str, float]:
        """Advance one outer step.

        Args:
            inputs: the external blocks' inputs (:attr:`input_keys`, all of them): the vehicle
                state at this step's start and/or the assist's torque [N m]; None or {} when
                nothing is external.

        Returns:
            The outputs at the step's end (:data:`OUTPUT_KEYS`).

        Raises:
            InputError: a wrong, missing or non-finite input, or a step past the run's end.
            SimulationError: the run diverged or a plug-in failed.
        """
        if self.done:
            raise InputError(
                f"step {self._j + 1} is past the run's end: it has {self._loop.n_outer} outer "
                "steps; allowed: result(), or reset() to run it again"
            )
        values = self._check_inputs(inputs)
        b = self.blocks
        wall0 = time.perf_counter()
        if "vehicle" in self.external:
            assert isinstance(b.vehicle, ExternalVehicle)
            b.vehicle.set(values)
        if "ads" in self.external:
            self._held().torque_nm = values[ADS_TORQUE_KEY]
        if not self._begun:
            self._begin()
        j = self._j
        self._loop.advance(j)
        self._j, self._begun = j + 1, False
        tm = b.timing
        k_last = min((j + 1) * tm.every, tm.n_steps) - 1
        self._outputs = self._read_outputs(t_s=(k_last + 1) * tm.dt_s, k=k_last)
        if self.done:
            self._loop.finish()
        elif "vehicle" not in self.external:
            self._begin()
        self._wall_s += time.perf_counter() - wall0
        return dict(self._outputs)

    def observation(self) -> AdsObservation:
        """The observation an assist sees at the next step's first physics step (what the
        torque given to the next :meth:`step` acts on), every field of
        :class:`AdsObservation`. Needs an external assist and the built-in vehicle (an external
        vehicle's state arrives with the step).

        Raises:
            InputError: no external assist, an external vehicle, or the run is over.
        """
        if "ads" not in self.external or "vehicle" in self.external or self.done:
            why = (
                "the run is over"
                if self.done
                else "it needs external={'ads'} with the built-in vehicle"
            )
            raise InputError(f"observation() is not available: {why}")
        b, loop = self.blocks, self._loop
        tm = b.timing
        k0 = loop.first_step(self._j)
        held = self._held()
        q, v = b.arm.plant.q, b.arm.plant.v
        # The ADS block builds the observation as it will at the step's first physics step (the
        # same arguments); the held torque it returns is not applied.
        b.ads.torque(k0 * tm.dt_s, tm.t0_s + k0 * tm.dt_s, 0.0, q[-1], v[-1], loop.sensor_nm,
                     loop.vs, loop.a_y)  # fmt: skip
        assert held.last is not None
        return held.last

    def lateral_error_m(self) -> float:
        """The car's lateral error [m] at the last outer step begun (the next step's start, or
        the last step's when the run is over), as the metrics define it: y - y_ref on the
        time-based reference, the Frenet offset minus the driver's desired offset on a road."""
        loop = self._loop
        j = self._j if self._begun else self._j - 1
        if j < 0:
            raise InputError("lateral_error_m() before the first step: allowed after a step")
        row, cols = loop.outer_log[j], loop.outer_cols
        x, y = row[cols["x"]], row[cols["y"]]
        reference = self.blocks.reference
        if isinstance(reference, RoadRunReference):
            _, err = reference.road.frenet_error(np.array([x]), np.array([y]))
            return float(err[0])
        return float(y - row[cols["y_ref"]])

    def result(self) -> RunResult:
        """The finished run: signals, metrics and score, as :func:`run` gives them.

        Raises:
            InputError: the run is not finished.
            SimulationError: the log left the plant's divergence bound.
        """
        if not self.done:
            raise InputError(
                f"result() before the run's end: {self._j} of {self._loop.n_outer} outer steps "
                "run; allowed: step() until done"
            )
        r = run_result(
            self.scenario, self.condition, self.gains, self.blocks, self._loop.signals(),
            self._wall_s,
        )  # fmt: skip
        return finish_run(r)

    # ---------------------------------------------------------------------- internals --

    def _begin(self) -> None:
        self._loop.begin(self._j)
        self._begun = True

    def _held(self) -> HeldTorque:
        act = self.blocks.ads.actuator
        assert act is not None and isinstance(act.assist, HeldTorque)
        return act.assist

    def _check_inputs(self, inputs: Mapping[str, float] | None) -> dict[str, float]:
        given = {} if inputs is None else inputs
        if not isinstance(given, Mapping):
            raise InputError(
                f"step inputs {quote(given)} are invalid: allowed: a mapping of "
                f"{', '.join(self.input_keys) or 'nothing (no external block)'}"
            )
        for key in given:
            if key not in self.input_keys:
                raise unknown_key("step inputs", str(key), self.input_keys, what="input")
        out: dict[str, float] = {}
        for key in self.input_keys:
            if key not in given:
                raise InputError(
                    f"step inputs: missing {key!r}; required with external="
                    f"{sorted(self.external)}: {', '.join(self.input_keys)}"
                )
            value = given[key]
            ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
                value, (bool, np.bool_)
            )
            if not ok or not math.isfinite(float(value)):
                raise InputError(f"step inputs: {key}={quote(value)} is invalid: allowed: finite")
            out[key] = float(value)
        if "speed_mps" in out and out["speed_mps"] <= MIN_SPEED_MPS:
            raise InputError(
                f"step inputs: speed_mps={out['speed_mps']!r} is invalid: allowed > "
                f"{MIN_SPEED_MPS} m/s"
            )
        return out

    def _read_outputs(self, t_s: float, k: int | None) -> dict[str, float]:
        b, loop = self.blocks, self._loop
        plant = b.arm.plant
        out = dict.fromkeys(OUTPUT_KEYS, 0.0)
        out["time_s"] = t_s
        out["steering_angle_rad"], out["steering_rate_radps"] = (
            float(plant.q[-1]),
            float(plant.v[-1]),
        )
        out["steering_angle_mean_rad"] = loop.delta_mean if k is not None else math.nan
        if k is None:
            return out
        out["pedal_pct"], out["lateral_force_n"], out["yaw_moment_nm"] = (
            loop.pedal, loop.f_ext, loop.m_ext,
        )  # fmt: skip
        row = loop.arm_log[k]
        for key, name in (
            ("driver_torque_nm", "driver_torque"),
            ("sensor_torque_nm", "sensor_torque"),
            ("column_torque_nm", "column_torque"),
        ):
            out[key] = float(row[_ARM[name].start])
        out["ads_torque_nm"] = float(loop.loop_log[k, loop.ads_torque_col])
        out["right_hand_force_n"] = float(np.linalg.norm(row[_ARM["right_hand_force_world"]]))
        out["left_hand_force_n"] = float(np.linalg.norm(row[_ARM["left_hand_force_world"]]))
        return out

    def __repr__(self) -> str:
        return (
            f"Session({self.scenario.name!r}, {self.condition.name!r}, external="
            f"{sorted(self.external)}, step {self._j}/{self._loop.n_outer})"
        )
