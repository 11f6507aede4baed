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

from humads_pin.blocks.ads.paper import AdsParams
from humads_pin.blocks.ads.protocol import AdsObservation
from humads_pin.core.errors import InputError, check_positive
from humads_pin.kernels.ads import eq9_torque as _eq9_kernel
from humads_pin.kernels.ads import new_yield_state
from humads_pin.kernels.ads import target_authority as _target_kernel
from humads_pin.kernels.ads import yielding_authority as _authority_kernel

# The kernels' Python source: one call each physics step, cheaper than numba's dispatch.
_eq9 = _eq9_kernel.py_func
_target = _target_kernel.py_func
_authority = _authority_kernel.py_func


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
        "state",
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
        #: The law's state (kernels/ads.py YIELD_STATE): authority, last call, latch (the
        #: compiled loop advances it in place).
        self.state = new_yield_state()
        #: The authority of the last call (0..1).
        self.authority = 1.0

    def reset(self, scenario: object) -> None:
        """Full authority at the start of a run."""
        self.state = new_yield_state()
        self.authority = 1.0

    def target_authority(self, opposing_torque_nm: float) -> float:
        """The authority a* the assist moves towards for an opposing driver torque [N m]."""
        return float(
            _target(
                opposing_torque_nm,
                self.onset_torque_nm,
                self.full_yield_torque_nm,
                self.min_authority,
            )
        )

    def torque(self, obs: AdsObservation) -> float:
        """Column torque [N m]: eq. 9 times the current authority (kernels/ads.py
        ``yielding_authority``, the law of the module docstring)."""
        t9 = _eq9(self.gain_nm_per_rad, obs.wheel_angle_rad, obs.reference_steering_rad)
        a = _authority(
            self.state, self.onset_torque_nm, self.full_yield_torque_nm, self.min_authority,
            self.yield_time_s, self.recover_time_s, t9, obs.sensor_torque_nm, obs.time_s,
        )  # fmt: skip
        self.authority = a
        return a * t9
