"""The ADS's column actuator: one torque limit for every steering assist (paper section IV.A).

The actuator acts on the column between the column spring and the wheel; the virtual torque
sensor between actuator and wheel (paper Fig. 3) reads what the wheel passes on.
"""

from __future__ import annotations

from humads_pin.blocks.ads.paper import PaperAds
from humads_pin.blocks.ads.protocol import AdsObservation, SteeringAssist, check_torque
from humads_pin.core.config import clip
from humads_pin.core.errors import SimulationError
from humads_pin.kernels.ads import eq9_torque as _eq9_kernel
from humads_pin.kernels.ads import saturate as _saturate_kernel

# The kernels' Python source: one call each physics step, cheaper than numba's dispatch.
eq9_torque = _eq9_kernel.py_func
saturate = _saturate_kernel.py_func


class SteeringActuator:
    """Applies an assist's torque request through the actuator's limit [N m].

    A plug-in that raises, or returns something other than a finite number, stops the run with a
    :class:`~humads_pin.core.errors.SimulationError` naming the plug-in and the time.
    """

    __slots__ = ("assist", "label", "limit_nm", "paper_gain", "saturated")

    def __init__(self, assist: SteeringAssist, limit_nm: float, label: str = "paper") -> None:
        self.assist = assist
        self.limit_nm = float(limit_nm)
        self.label = label
        #: Whether the last torque reached the limit.
        self.saturated = False
        #: K_GADS when the assist is exactly the paper's eq. 9 (PaperAds, not a subclass): its
        #: torque needs only the wheel angle and its reference, so the closed loop may call
        #: :meth:`paper_torque` and skip building the observation (same arithmetic, tested).
        self.paper_gain = assist.gain_nm_per_rad if type(assist) is PaperAds else None

    def paper_torque(self, wheel_angle_rad: float, reference_rad: float) -> float:
        """Eq. 9 with the limit, for the paper's assist only (``paper_gain`` not None) [N m]."""
        t = eq9_torque(self.paper_gain, wheel_angle_rad, reference_rad)  # type: ignore[arg-type]
        t, self.saturated = saturate(t, self.limit_nm)
        return t

    def torque(self, obs: AdsObservation) -> float:
        """The limited column torque [N m] for this observation."""
        try:
            t = self.assist.torque(obs)
        except (Exception, SystemExit) as exc:  # a plug-in's sys.exit is its failure too
            raise SimulationError(
                f"ADS plug-in {self.label} raised {type(exc).__name__} at t={obs.time_s:.4f} s: "
                f"{clip(str(exc))}"
            ) from None
        if type(t) is not float or t != t or t in (float("inf"), float("-inf")):
            t = check_torque(t, self.label, obs.time_s)
        t, self.saturated = saturate(t, self.limit_nm)
        return t
