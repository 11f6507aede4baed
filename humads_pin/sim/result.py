"""The result of one closed-loop run: every signal with its unit, the metrics, a key figure."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from humads_pin.scenario.scenario import Scenario

#: Logged signals: name -> (unit, description). Arrays of shape (n,) unless noted.
SIGNALS: dict[str, tuple[str, str]] = {
    "time": ("s", "simulation time; reference time = time + timing.sim_start_s"),
    "x": ("m", "vehicle longitudinal position, road frame"),
    "y": ("m", "vehicle lateral position, road frame (left positive)"),
    "y_ref": ("m", "reference lateral position"),
    "speed": ("m/s", "vehicle speed"),
    "speed_ref": ("m/s", "reference speed"),
    "psi": ("rad", "vehicle heading"),
    "yaw_rate": ("rad/s", "vehicle yaw rate"),
    "pedal": ("%", "pedal stroke command after the pedal delay (+ accelerator, - brake)"),
    "steering_angle": ("rad", "steering wheel angle delta_sw"),
    "steering_ref_driver": (
        "rad",
        "the steering angle the planner plans for: the driver's "
        "reference, saturated smoothly at the hands' reach",
    ),
    "steering_ref_driver_raw": ("rad", "driver's delayed steering reference from eq. 2"),
    "steering_ref_ads": ("rad", "ADS steering reference delta_sw^r_ADS (NaN when the ADS is off)"),
    "ads_torque": ("N m", "ADS actuator torque on the column, eq. 9, saturated"),
    "driver_torque": ("N m", "torque the hands put on the wheel, T_hm"),
    "sensor_torque": (
        "N m",
        "virtual column torque sensor between ADS actuator and wheel, "
        "T_hm - J_wheel dd(delta) (paper Fig. 3)",
    ),
    "column_torque": ("N m", "column self-aligning torque, eq. 7"),
    "right_hand_force_world": ("N", "force of the rim on the right hand, world frame, (n, 3)"),
    "left_hand_force_world": ("N", "force of the rim on the left hand, world frame, (n, 3)"),
    "joint_torque": ("N m", "arm joint torques, (n, 8), order in attribute joint_names"),
    "joint_angle": ("rad", "arm joint angles, (n, 8)"),
    "joint_angle_desired": ("rad", "planner's desired arm joint angles, (n, 8)"),
}




#: Signals of the outer loop (reasoning, vehicle), sampled at the outer rate and held.
OUTER_SIGNALS = ("x", "y", "y_ref", "speed", "speed_ref", "psi", "yaw_rate", "pedal")


@dataclass
class RunResult:
    """One run: its signals (arrays named in :data:`SIGNALS`, with units), metrics and timing.

    Like python-control's ``TimeResponseData``: data, units, and :meth:`plot`.
    """

    #: Condition (a key of study.conditions.CONDITIONS) and driver mode (a key of the scenario's
    #: modes, or ``"hands_off"``).
    condition: str
    mode: str
    scenario: Scenario
    #: Arm joint names, the column order of the ``joint_*`` signals.
    joint_names: tuple[str, ...]
    #: Joint torques that hold the nominal posture still against gravity [N m] (metrics.py).
    nominal_joint_torque_nm: np.ndarray
    #: Signal name -> samples every ``dt_s``.
    signals: dict[str, np.ndarray]
    #: Spacing of the signals' samples [s].
    dt_s: float
    #: Simulated [s] and wall-clock [s] time of the simulation.
    sim_time_s: float
    wall_time_s: float
    #: Metric name (unit in the name) -> value; see study.metrics.
    metrics: dict[str, float | bool] = field(default_factory=dict)
    #: Whether the driver's hands were on the wheel.
    hands_on: bool = True

    @property
    def real_time_factor(self) -> float:
        """Simulated time over wall-clock time."""
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else math.inf

    @property
    def units(self) -> dict[str, str]:
        """Signal name -> unit."""
        return {k: SIGNALS[k][0] for k in self.signals if k in SIGNALS}

    @property
    def time_s(self) -> np.ndarray:
        """Simulation time of the samples [s] (reference time = time_s + timing.sim_start_s)."""
        return self.signals["time"]

    def describe(self, name: str) -> str:
        """Unit and meaning of signal ``name``."""
        unit, text = SIGNALS[name]
        return f"{name} [{unit}]: {text}"

    def plot(self) -> Any:
        """The run's key figure (a Matplotlib Figure): lateral position against the reference,
        steering angles, column torques and the right-hand force over time."""
        from humads_pin.plots.study import run_figure

        return run_figure(self)
