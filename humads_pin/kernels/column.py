"""Steering column torque on the wheel, paper eq. 7.

The law reads its parameters from one flat vector laid out by :data:`COLUMN`, whose field names
are those of the column's parameter dataclass (``blocks/plant.py`` ``ColumnParams``, which
builds the vector by these names). Both engines pass that vector through unchanged, so a new
column term is this law, its field here and in ``ColumnParams``, and nothing else.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from humads_pin.kernels.layout import Layout

#: The column's parameter vector: ``ColumnParams`` field name -> one value each.
COLUMN = Layout((("stiffness_nm_per_rad", 1), ("damping_nms_per_rad", 1)))
_C = COLUMN.offsets


@njit(cache=True, inline="always")
def column_torque(params: np.ndarray, offset: int, angle: float, rate: float) -> float:
    """Column torque on the wheel, T_sw = -(K_sw delta + C_sw delta_dot) (eq. 7, restoring).

    Args:
        params: a vector holding the :data:`COLUMN` layout from index ``offset``: K_sw
            [N m/rad], C_sw [N m s/rad].
        offset: where the column's parameters start in ``params``.
        angle: steering angle delta [rad].
        rate: its rate delta_dot [rad/s].

    Returns:
        The torque [N m].
    """
    k = params[offset + _C.stiffness_nm_per_rad]
    c = params[offset + _C.damping_nms_per_rad]
    return -(k * angle + c * rate)


@njit(cache=True, inline="always")
def column_energy(params: np.ndarray, offset: int, angle: float) -> float:
    """Energy stored in the column [J]: 0.5 K_sw delta^2 (the damping stores none).

    Args:
        params: a vector holding the :data:`COLUMN` layout from index ``offset``.
        offset: where the column's parameters start in ``params``.
        angle: steering angle delta [rad].
    """
    return 0.5 * params[offset + _C.stiffness_nm_per_rad] * angle * angle
