"""A steering assist that yields to the driver (beyond the paper; issue 11).

Eq. 9's torque ``T_9 = -K_GADS (delta_sw - delta_sw^r_ADS)`` scaled by an authority
``a in [a_min, 1]`` that falls as the driver's torque *opposing* the assist grows::

    T_opp  = max(0, -sign(T_9) T_sensor)                   (sensor: the hands' torque on the wheel)
    a*     = 1                                              T_opp <= T_onset
           = 1 - (1 - a_min) (T_opp - T_onset) / (T_full - T_onset)   in between
           = a_min                                          T_opp >= T_full
    da/dt  = (a* - a) / tau,  tau = tau_yield if a* < a else tau_recover
    T_ADS  = a T_9                                          (then the actuator's 5 N m limit)

A driver who opposes with ``T_full`` or more has taken over: the assist latches to ``a_min``
and stays there until driver and assist agree again, ``|T_9| <= T_onset`` (its full torque
would no longer exceed what the driver tolerates); only then does it recover, and it never
recovers (a* > a) while they disagree. Without the latch the law finds a fixed point in a
sustained conflict: a driver who holds the wheel against the assist shows an opposing sensor
torque equal to the assist's own (the hands' reaction), so a falling authority lowers the very
torque it yields to, and the assist settles where ``a* (a |T_9|) = a`` (about half authority
for a 3.6 N m conflict) instead of handing over (review finding; tests/test_scenarios.py).

Sources (docs/literature.md): the idea of shifting authority smoothly through the haptic
interface and of the driver keeping final authority is Abbink, Mulder & Boer (2012), "Haptic
shared control: smoothly shifting control authority?", Cogn. Tech. Work 14(1):19-28
(BACKGROUND); scheduling the guidance strength on the operator's own input: Smisek et al. (2018),
"Haptic guidance on demand: a grip-force based scheduling of guidance forces", IEEE Trans.
Haptics 11(2) (BACKGROUND); a supervisor moving authority between driver and lane keeping assist
smoothly: Sentouh, Nguyen et al., "Multiple controller switching concept for human-machine
shared control of lane keeping assist systems" (BACKGROUND); lowering the conflict torque of a
haptic steering assist: Scholtens et al. (2018), "A new haptic shared controller reducing
steering conflicts", IEEE SMC (BACKGROUND). None gives numbers for this law: every parameter
value below is ESTIMATE, with its reason.
"""

from __future__ import annotations

import math

from humads_pin.blocks.ads.paper import AdsParams
from humads_pin.blocks.ads.protocol import AdsObservation
from humads_pin.core.errors import InputError, check_positive
from humads_pin.kernels.ads import eq9_torque


class YieldingAds:
    """Eq. 9 scaled by an authority that yields to an opposing driver torque.

    Args:
        gain_nm_per_rad: K_GADS of eq. 9 at full authority [N m/rad]; PAPER Table II (72.7).
        onset_torque_nm: Opposing driver torque [N m] below which the assist keeps full
            authority. ESTIMATE 1.0 N m: above the torque the paper's drivers put on the column
            when they agree with the ADS (No Conflict, ~0.5-1 N m in our runs), well below the
            5 N m actuator limit.
        full_yield_torque_nm: Opposing torque [N m] at which the authority reaches
            ``min_authority``. ESTIMATE 3.0 N m: a deliberate push, 60 % of the limit.
        min_authority: Authority left when the driver overrides (0..1). ESTIMATE 0: the driver
            keeps final authority (Abbink et al. 2012's guideline).
        yield_time_s: Time constant of losing authority [s]. ESTIMATE 0.1 s: about one arm
            reaction time, so the driver does not fight for long.
        recover_time_s: Time constant of regaining authority [s]. ESTIMATE 1.0 s: a slow,
            smooth return, so authority does not chatter when the driver relaxes.
    """

    __slots__ = (
        "_a",
        "_t_prev",
        "_yielded",
        "authority",
        "full_yield_torque_nm",
        "gain_nm_per_rad",
        "min_authority",
        "onset_torque_nm",
        "recover_time_s",
        "yield_time_s",
    )

    def __init__(
        self,
        gain_nm_per_rad: float = AdsParams.gain_nm_per_rad,
        onset_torque_nm: float = 1.0,
        full_yield_torque_nm: float = 3.0,
        min_authority: float = 0.0,
        yield_time_s: float = 0.1,
        recover_time_s: float = 1.0,
    ) -> None:
        self.gain_nm_per_rad = check_positive("gain_nm_per_rad", gain_nm_per_rad, allow_zero=True)
        self.onset_torque_nm = check_positive("onset_torque_nm", onset_torque_nm, allow_zero=True)
        self.full_yield_torque_nm = check_positive("full_yield_torque_nm", full_yield_torque_nm)
        if not self.full_yield_torque_nm > self.onset_torque_nm:
            raise InputError(
                f"full_yield_torque_nm={full_yield_torque_nm!r} is invalid: allowed values are "
                f"> onset_torque_nm={onset_torque_nm!r}"
            )
        if not 0.0 <= float(min_authority) <= 1.0:
            raise InputError(
                f"min_authority={min_authority!r} is invalid: allowed values are in [0, 1]"
            )
        self.min_authority = float(min_authority)
        self.yield_time_s = check_positive("yield_time_s", yield_time_s)
        self.recover_time_s = check_positive("recover_time_s", recover_time_s)
        self._a = 1.0
        self._t_prev: float | None = None
        self._yielded = False
        #: The authority of the last call (0..1).
        self.authority = 1.0

    def reset(self, scenario: object) -> None:
        """Full authority at the start of a run."""
        self._a, self._t_prev, self.authority, self._yielded = 1.0, None, 1.0, False

    def target_authority(self, opposing_torque_nm: float) -> float:
        """The authority a* the assist moves towards for an opposing driver torque [N m]."""
        t0, t1, amin = self.onset_torque_nm, self.full_yield_torque_nm, self.min_authority
        if opposing_torque_nm <= t0:
            return 1.0
        if opposing_torque_nm >= t1:
            return amin
        return 1.0 - (1.0 - amin) * (opposing_torque_nm - t0) / (t1 - t0)

    def torque(self, obs: AdsObservation) -> float:
        """Column torque [N m]: eq. 9 times the current authority."""
        t9 = eq9_torque(self.gain_nm_per_rad, obs.wheel_angle_rad, obs.reference_steering_rad)
        opposing = -obs.sensor_torque_nm if t9 > 0.0 else obs.sensor_torque_nm if t9 < 0.0 else 0.0
        agree = abs(t9) <= self.onset_torque_nm
        if opposing >= self.full_yield_torque_nm:
            self._yielded = True  # the driver means it: hand over (docstring)
        elif agree:
            self._yielded = False
        target = self.min_authority if self._yielded else self.target_authority(max(0.0, opposing))
        if target > self._a and not agree:
            target = self._a  # no recovery while driver and assist still disagree
        dt = 0.0 if self._t_prev is None else obs.time_s - self._t_prev
        self._t_prev = obs.time_s
        tau = self.yield_time_s if target < self._a else self.recover_time_s
        # Exact first-order step for a target held over dt (stable for any dt).
        if dt > 0.0:
            self._a = target + (self._a - target) * math.exp(-dt / tau)
        self.authority = self._a
        return self._a * t9
