"""Human motion controller (paper section II.C, eqs. 3-6).

    tau   = M(q) a_q + C(q, v) + N(q)                                            (3)
    a_q   = q_d_ddot - K_D (v - v_d) - K_P (q - q_d) - K_F sum_b J_b^T (F_rc,b - F_rc,b^d)  (5)
    F_rc^d = -K_GS (delta_sw - delta_sw^r)                                       (6)

Interpretation (docs/model.md): b runs over the two hands; J_b is the hand's world-aligned point
Jacobian on the arm joints; F_rc,b is the force the hand applies to the rim (minus the grip-spring
force on the hand); eq. 6 gives a scalar, which we resolve along the rim tangent at the grip
point, so F_rc,b^d = -K_GS (delta_sw - delta_sw^r) t_b: each hand pushes the rim towards the
reference angle. The J^T F_ext term of eq. 3 covers contacts other than the hands (seat, pedals);
the arms-only model has none, so the grip forces are left to the plant, as in HuMADS.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from humads_pin.dynamics import ArmWheelPlant
from humads_pin.errors import InputError


@dataclass(frozen=True)
class DriverGains:
    """One driver mode's gains (PAPER Table I). Units follow eq. 5 taken literally."""

    name: str
    #: K_P [1/s^2]
    kp_per_s2: float
    #: K_D [1/s]
    kd_per_s: float
    #: K_F [rad/(s^2 N m)]: maps a joint torque J^T F to a joint acceleration.
    kf: float
    #: K_GS [N/rad]: desired rim force per radian of steering error.
    kgs_n_per_rad: float


RELAXED = DriverGains("relaxed", kp_per_s2=30.0, kd_per_s=10.8, kf=0.0, kgs_n_per_rad=0.0)
TENSE = DriverGains("tense", kp_per_s2=225.0, kd_per_s=30.0, kf=1.0, kgs_n_per_rad=800.0)

#: Registry of driver modes.
DRIVER_MODES: dict[str, DriverGains] = {g.name: g for g in (TENSE, RELAXED)}


def driver_mode(name: str) -> DriverGains:
    try:
        return DRIVER_MODES[name]
    except KeyError:
        raise InputError(f"mode {name!r} is unknown: allowed values are "
                         f"{', '.join(DRIVER_MODES)}") from None


class MotionController:
    """Feedback-linearising PD plus force controller for the arm joints."""

    def __init__(self, plant: ArmWheelPlant, gains: DriverGains) -> None:
        self.plant = plant
        self.gains = gains
        n = plant.n_arm
        self.a_q = np.zeros(n)
        #: Desired rim force of each hand [N], world frame (eq. 6 along the rim tangent).
        self.rim_force_desired_world = np.zeros((2, 3))

    def torque(self, q_d: np.ndarray, v_d: np.ndarray, a_d: np.ndarray,
               delta_sw_r_rad: float) -> np.ndarray:
        """Joint torques [N m] for the arm joints at the plant's current, computed state."""
        p, g = self.plant, self.gains
        n = p.n_arm
        q, v = p.q[:n], p.v[:n]
        a = a_d - g.kd_per_s * (v - v_d) - g.kp_per_s2 * (q - q_d)
        if g.kf != 0.0:
            gs = p.gs
            err = g.kgs_n_per_rad * (p.steering_angle_rad - delta_sw_r_rad)
            for h in range(2):
                fd = -err * gs.rim_tangent_world[h]
                self.rim_force_desired_world[h] = fd
                f_rc = -gs.force_on_hand_world[h]
                a -= g.kf * (gs.hand_jac[h][:, :n].T @ (f_rc - fd))
        self.a_q[:] = a
        return p.mass_matrix[:n, :n] @ a + p.nle[:n]
