"""A Pinocchio model's kinematic tree as the flat vector of the rigid-body kernels
(:mod:`humads_pin.kernels.rigid_body`: its module docstring lays the vector out).

The kernels never see Pinocchio: the model is read here once per body. Only revolute joints
with one coordinate (Pinocchio's RX, RY, RZ and RevoluteUnaligned) are taken, which is what the
driver-and-wheel URDF builds; any other joint is refused rather than mis-modelled.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from humads_pin.core.errors import InputError
from humads_pin.kernels.rigid_body import (
    HEAD,
    JOINT,
    KIND_AXIS,
    KIND_X,
    KIND_Y,
    KIND_Z,
    WORK_COLS,
    YO_COLS,
    tree_size,
)

#: Pinocchio joint types the kernels take, with their kind code and fixed axis.
_KINDS: dict[str, tuple[int, tuple[float, float, float] | None]] = {
    "JointModelRX": (KIND_X, (1.0, 0.0, 0.0)),
    "JointModelRY": (KIND_Y, (0.0, 1.0, 0.0)),
    "JointModelRZ": (KIND_Z, (0.0, 0.0, 1.0)),
    "JointModelRevoluteUnaligned": (KIND_AXIS, None),
}


def tree_vector(model: Any) -> np.ndarray:
    """The flat tree vector of a fixed-base Pinocchio model of revolute joints.

    Args:
        model: a ``pinocchio.Model`` whose joints (after the universe) are all RX, RY, RZ or
            RevoluteUnaligned.

    Returns:
        The float64 vector (``tree_size(model.njoints)``,): header (njoints, nv, gravity
        [m/s^2]) then per joint parent, velocity index, kind, placement in the parent
        (rotation row-major, translation [m]), unit axis, and body mass [kg], CoM [m] and
        inertia about the CoM [kg m^2] in the joint frame.

    Raises:
        InputError: a joint of another type (named in the message), or a configuration index
            that differs from the velocity index.
    """
    nj = int(model.njoints)
    out = np.zeros(tree_size(nj))
    out[HEAD.njoints] = nj
    out[HEAD.nv] = model.nv
    out[HEAD.span("gravity")] = np.asarray(model.gravity.linear, dtype=float)
    for j in range(1, nj):
        joint = model.joints[j]
        kind = _KINDS.get(joint.shortname())
        if kind is None:
            raise InputError(
                f"rigid-body kernels: joint {model.names[j]!r} is a {joint.shortname()}; only "
                f"revolute joints ({', '.join(_KINDS)}) are supported"
            )
        if joint.idx_q != joint.idx_v or joint.nq != 1:
            raise InputError(
                f"rigid-body kernels: joint {model.names[j]!r} has q index {joint.idx_q} and "
                f"v index {joint.idx_v}; they must agree (a model of one-coordinate joints)"
            )
        code, fixed_axis = kind
        axis = np.asarray(joint.extract().axis if fixed_axis is None else fixed_axis, dtype=float)
        base = HEAD.size + j * JOINT.size
        placement = model.jointPlacements[j]
        inertia = model.inertias[j]
        rec = out[base : base + JOINT.size]
        rec[JOINT.parent] = model.parents[j]
        rec[JOINT.idx_v] = joint.idx_v
        rec[JOINT.kind] = code
        rec[JOINT.span("rot")] = np.asarray(placement.rotation, dtype=float).ravel()
        rec[JOINT.span("pos")] = np.asarray(placement.translation, dtype=float)
        rec[JOINT.span("axis")] = axis
        rec[JOINT.mass] = inertia.mass
        rec[JOINT.span("com")] = np.asarray(inertia.lever, dtype=float)
        rec[JOINT.span("inertia")] = np.asarray(inertia.inertia, dtype=float).ravel()
    return out


class RigidTree:
    """A model's tree vector with the kernels' output and scratch arrays, allocated once.

    Args:
        model: as :func:`tree_vector`.

    Attributes:
        tree: the tree vector.
        omi: (njoints, 12) joint world placements; ``jac`` (6, nv) world Jacobian;
            ``yo`` (njoints, 10) and ``ycrb`` (njoints, 10) body and composite inertias;
            ``m_mat`` (nv, nv) M; ``nle`` (nv,); ``work`` (njoints, 18) RNEA scratch.
    """

    def __init__(self, model: Any) -> None:
        self.tree = tree_vector(model)
        nj, nv = int(model.njoints), int(model.nv)
        self.omi = np.zeros((nj, 12))
        self.jac = np.zeros((6, nv))
        self.yo = np.zeros((nj, YO_COLS))
        self.ycrb = np.zeros((nj, YO_COLS))
        self.m_mat = np.zeros((nv, nv))
        self.nle = np.zeros(nv)
        self.work = np.zeros((nj, WORK_COLS))
