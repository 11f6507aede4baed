"""The bicycle model's RK4 step compiled with numba, for the closed loop's compiled engine.

The step itself is written once, in :mod:`humads_pin.kernels.bicycle`; this module keeps its
historical names. :meth:`humads_pin.blocks.vehicle.Vehicle.step` runs the same function (its
Python source with ``compiled=False``); ``tests/test_vehicle.py`` checks the two agree.
"""

from __future__ import annotations

from humads_pin.kernels.bicycle import rates as _rates
from humads_pin.kernels.bicycle import rk4_step

__all__ = ["_rates", "rk4_step", "warm_up"]


def warm_up() -> None:
    """Compile (or load from numba's cache) the RK4 step for float arguments, once."""
    rk4_step((0.0, 0.0, 0.0, 0.0, 0.0, 10.0), 0.02, 0.0, 0.0, 0.0, 0.0, (1.0,) * 8)
