"""The HuMADS closed loop (paper Fig. 2): reasoning, planner, controller, arm-wheel dynamics with
the ADS and column torques, vehicle. One call of :func:`simulate` is one overtaking run.

Order within a physics step k (all layers at the physics rate dt):
  1. rigid-body terms and grip forces at (q_k, v_k);
  2. driver and ADS reasoning from the vehicle state at t_k (each with its own delays);
  3. planner: q_d, q_d_dot, q_d_ddot from the driver's delayed steering reference;
  4. controller: arm torques (eqs. 3-6); ADS actuator torque (eq. 9);
  5. log; advance the arms and wheel, then the vehicle with the wheel angle delta_sw(t_k).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from humads_pin.ads import SteeringActuator
from humads_pin.conditions import Condition
from humads_pin.controller import DriverGains, MotionController
from humads_pin.dynamics import ArmWheelPlant, load_model
from humads_pin.planner import PostureTable
from humads_pin.reasoning import TaskReasoning
from humads_pin.scenario import Scenario
from humads_pin.vehicle import Vehicle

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
    "steering_ref_driver": ("rad", "driver's delayed steering reference delta_sw^r"),
    "steering_ref_ads": ("rad", "ADS steering reference delta_sw^r_ADS"),
    "ads_torque": ("N m", "ADS actuator torque on the column, eq. 9, saturated"),
    "driver_torque": ("N m", "torque the hands put on the wheel, T_hm (column torque sensor)"),
    "column_torque": ("N m", "column self-aligning torque, eq. 7"),
    "right_hand_force_world": ("N", "force of the rim on the right hand, world frame, (n, 3)"),
    "left_hand_force_world": ("N", "force of the rim on the left hand, world frame, (n, 3)"),
    "joint_torque": ("N m", "arm joint torques, (n, 8), order in attribute joint_names"),
    "joint_angle": ("rad", "arm joint angles, (n, 8)"),
    "joint_angle_desired": ("rad", "planner's desired arm joint angles, (n, 8)"),
}


#: Mode label of runs without the driver on the wheel (the driver's gains play no role).
HANDS_OFF_MODE = "hands_off"


@dataclass
class RunResult:
    condition: str
    mode: str
    scenario: Scenario
    joint_names: tuple[str, ...]
    #: Joint torques that hold the nominal posture still against gravity [N m] (metrics.py).
    nominal_joint_torque_nm: np.ndarray
    signals: dict[str, np.ndarray]
    dt_s: float
    sim_time_s: float
    wall_time_s: float
    metrics: dict[str, float | bool] = field(default_factory=dict)

    @property
    def real_time_factor(self) -> float:
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else math.inf


class Models:
    """The expensive, reusable parts of a run: the Pinocchio model and the posture table."""

    def __init__(self, scenario: Scenario) -> None:
        self.model = load_model("driver_wheel.urdf")
        plant = ArmWheelPlant(self.model, scenario.grip, scenario.column,
                              scenario.simulation.dt_s)
        self.table = PostureTable(plant)


def simulate(scenario: Scenario, cond: Condition, gains: DriverGains,
             models: Models | None = None) -> RunResult:
    """Run one overtaking simulation; returns every signal at the physics rate."""
    models = models or Models(scenario)
    sim = scenario.simulation
    dt = sim.dt_s
    t0 = scenario.timing.sim_start_s
    n = round(scenario.timing.duration_s / dt) + 1
    trace = scenario.reference_trace()
    plant = ArmWheelPlant(models.model, scenario.grip, scenario.column, dt,
                          hands_on=cond.driver_on_wheel)
    table = models.table
    plant.set_state(np.r_[table.q_nominal, 0.0])
    ctrl = MotionController(plant, gains)
    vehicle = Vehicle(scenario.vehicle, speed_mps=trace.speed(t0), x_m=trace.position(t0),
                      y_m=trace.lateral(t0))
    driver = TaskReasoning(scenario.driver, dt, trace.lateral, trace.position, trace.speed)
    y_lane = trace.lateral(t0)
    ads_path = (lambda _t: y_lane) if cond.ads_keeps_lane else trace.lateral
    ads_reason = TaskReasoning(cond.ads_reasoning(scenario), dt, ads_path, trace.position,
                               trace.speed)
    actuator = SteeringActuator(scenario.ads)
    hw = sim.reference_derivative_half_width_s

    log = {k: np.zeros((n, 3) if k.endswith("_world") else
                       (n, plant.n_arm) if k.startswith("joint_") else n) for k in SIGNALS}
    nominal = plant_nominal_torque(plant, table)
    zero = np.zeros(plant.n_arm)
    q_nom = table.q_nominal
    na = plant.n_arm
    lg_t, lg_x, lg_y, lg_yr = log["time"], log["x"], log["y"], log["y_ref"]
    lg_v, lg_vr, lg_psi, lg_r = log["speed"], log["speed_ref"], log["psi"], log["yaw_rate"]
    lg_ped, lg_d, lg_dr, lg_da = (log["pedal"], log["steering_angle"],
                                  log["steering_ref_driver"], log["steering_ref_ads"])
    lg_ta, lg_thm, lg_tc = log["ads_torque"], log["driver_torque"], log["column_torque"]
    lg_fr, lg_fl = log["right_hand_force_world"], log["left_hand_force_world"]
    lg_tau, lg_q, lg_qd = log["joint_torque"], log["joint_angle"], log["joint_angle_desired"]
    fr_row, fl_row = 0, 1  # HAND_FRAMES order: right, left

    wall0 = time.perf_counter()
    for k in range(n):
        t = t0 + k * dt
        plant.compute()
        vx, vy, vpsi, vbeta = vehicle.x_m, vehicle.y_m, vehicle.psi_rad, vehicle.beta_rad
        vv = vehicle.speed_mps
        pedal, _ = driver.update(t, vx, vy, vpsi, vbeta, vv)
        ads_pedal, d_ads = ads_reason.update(t, vx, vy, vpsi, vbeta, vv)
        delta = plant.q[-1]
        if cond.driver_on_wheel:
            d_r, d_r_dot, d_r_ddot = driver.steering_reference_derivatives(hw)
            d_reach = table.clamp(d_r)
            if d_reach != d_r:
                # Beyond the hands' reach the reference is held at the limit (docs/model.md).
                d_r, d_r_dot, d_r_ddot = d_reach, 0.0, 0.0
            q_d, v_d, a_d = table.desired(d_r, d_r_dot, d_r_ddot)
            tau = ctrl.torque(q_d, v_d, a_d, d_r)
        else:
            d_r = driver.delta_sw_r_rad
            q_d = q_nom
            tau = ctrl.torque(q_nom, zero, zero, 0.0)
            pedal = ads_pedal
        t_ads = actuator.torque(delta, d_ads) if cond.ads_active else 0.0

        lg_t[k] = t - t0
        lg_x[k], lg_y[k], lg_yr[k] = vx, vy, trace.lateral(t)
        lg_v[k], lg_vr[k], lg_psi[k], lg_r[k] = vv, trace.speed(t), vpsi, vehicle.yaw_rate_radps
        lg_ped[k], lg_d[k], lg_dr[k], lg_da[k] = pedal, delta, d_r, d_ads
        lg_ta[k], lg_thm[k], lg_tc[k] = t_ads, plant.hand_torque_on_wheel_nm, \
            plant.column_torque_nm
        lg_fr[k] = plant.gs.force_on_hand_world[fr_row]
        lg_fl[k] = plant.gs.force_on_hand_world[fl_row]
        lg_tau[k], lg_q[k], lg_qd[k] = tau, plant.q[:na], q_d

        if k == n - 1:
            break
        plant.advance(tau, t_ads)
        vehicle.step(dt, delta, pedal)
    wall = time.perf_counter() - wall0
    mode = gains.name if cond.driver_on_wheel else HANDS_OFF_MODE
    return RunResult(cond.name, mode, scenario, plant.arm_joint_names, nominal, log, dt,
                     sim_time_s=(n - 1) * dt, wall_time_s=wall)


def plant_nominal_torque(plant: ArmWheelPlant, table: PostureTable) -> np.ndarray:
    """Gravity torques of the nominal posture (zero steering, at rest, hands unloaded)."""
    import pinocchio as pin

    q = np.r_[table.q_nominal, 0.0]
    return pin.computeGeneralizedGravity(plant.model, plant.model.createData(), q)[: plant.n_arm]
