"""The paper's ADS (section IV.A): its own task reasoning and the steering law of eq. 9,

    T_ADS = sat(-K_GADS (delta_sw - delta_sw^r_ADS), +/- T_max)                       (9)

``PaperAds`` is the unsaturated law; the actuator (:mod:`humads_pin.blocks.ads.actuator`)
applies the limit, the same for every assist. The ADS's reasoning (eq. 2 with the condition's
parameters and path) runs in the closed loop and reaches the assist as
``obs.reference_steering_rad``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from humads_pin.blocks.ads.protocol import AdsObservation
from humads_pin.blocks.reasoning import ADS_CONFLICT_II_PARAMS, ReasoningParams
from humads_pin.core.errors import InputError, check_positive
from humads_pin.kernels.ads import eq9_torque as _eq9_kernel

#: Eq. 9's kernel's Python source (cheaper than numba's dispatch from Python).
eq9_torque = _eq9_kernel.py_func


@dataclass(frozen=True)
class AdsParams:
    """The ADS: which steering assist, its actuator, and the Conflict-II reasoning."""

    #: K_GADS of eq. 9 [N m/rad], PAPER Table II.
    gain_nm_per_rad: float = 72.7
    #: Actuator torque limit [N m], PAPER section IV.A (lets the driver override the ADS);
    #: applies to every assist.
    torque_limit_nm: float = 5.0
    #: ADS reasoning in Conflict-II: h = 1.5 rad/m, tau_sw = 0.05 s, PAPER section IV.C.
    conflict2_reasoning: ReasoningParams = field(default_factory=lambda: ADS_CONFLICT_II_PARAMS)
    #: Steering assist: a built-in name ("paper": eq. 9) or a plug-in, "FILE.py:Class" (relative
    #: to the scenario file) or "package.module:Class" (docs/api.md).
    controller: str = "paper"
    #: Keyword arguments of the assist's constructor (``[ads.params]``); the paper's law takes its
    #: gain from ``gain_nm_per_rad`` instead.
    params: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_positive("ads.gain_nm_per_rad", self.gain_nm_per_rad, allow_zero=True)
        check_positive("ads.torque_limit_nm", self.torque_limit_nm, allow_zero=True)
        if not self.controller:
            raise InputError("ads.controller='' is invalid: allowed: 'paper' or a plug-in")
        if self.controller == "paper" and self.params:
            raise InputError(
                f"ads.params: the paper's ADS takes no parameters (got "
                f"{', '.join(self.params)}); its gain is ads.gain_nm_per_rad"
            )


class PaperAds:
    """Eq. 9 without the limit: -K_GADS (delta_sw - delta_sw^r_ADS) [N m]."""

    __slots__ = ("gain_nm_per_rad",)

    def __init__(self, gain_nm_per_rad: float = AdsParams.gain_nm_per_rad) -> None:
        self.gain_nm_per_rad = check_positive("gain_nm_per_rad", gain_nm_per_rad, allow_zero=True)

    def torque(self, obs: AdsObservation) -> float:
        """Column torque [N m] pulling the wheel towards the ADS's own steering reference."""
        return eq9_torque(self.gain_nm_per_rad, obs.wheel_angle_rad, obs.reference_steering_rad)
