"""Physics kernels: every force law and stage of a step, written once (numba, ``cache=True``).

Each kernel is a small ``@njit`` function on floats and preallocated arrays (no allocation, no
Python objects), so the same source serves the fused compiled core
(:mod:`humads_pin.blocks.compiled`; the arm-wheel kernels are ``inline="always"``: numba inlines
them into the core, measured 12 % cheaper than calls across compiled functions) and the reference
engine
(:mod:`humads_pin.blocks.plant`, :mod:`~humads_pin.blocks.planner`,
:mod:`~humads_pin.blocks.controller`, :mod:`~humads_pin.blocks.vehicle`,
:mod:`~humads_pin.blocks.single_track`, which call it from Python). This layer imports only
NumPy, ``math``, numba and :mod:`humads_pin.core`.

Modules: :mod:`.column` (eq. 7), :mod:`.grip` (grip kinematics, spring-damper force, hands'
torque on the wheel, column sensor), :mod:`.integrator` (the semi-implicit grip step),
:mod:`.planner` (reach saturation, posture spline), :mod:`.controller` (eqs. 3 and 5),
:mod:`.bicycle` (vehicle rates, RK4), :mod:`.tyre` (Magic Formula, brush, load transfer,
relaxation), :mod:`.single_track` (the nonlinear vehicle's rates, RK4), :mod:`.steering` (the
EPS), :mod:`.ik` (the posture table's IK), :mod:`.rigid_body` (kinematics, CRBA, RNEA, cabin
force), :mod:`.cabin` (the cabin's motion from the car's), :mod:`.reasoning` (eqs. 1-2, delay
lines), :mod:`.ads` (eq. 9, the yielding law, the actuator's limit) and :mod:`.layout` (named
offsets of flat vectors). The closed loop compiled end to end
(:mod:`humads_pin.sim.compiled_loop`) assembles them into one run.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

#: The kernel modules whose source a fused caller depends on (see :func:`source_digest`): all
#: of this package's modules, so a new kernel file cannot be forgotten.
KERNEL_MODULES = tuple(
    sorted(p.stem for p in Path(__file__).resolve().parent.glob("*.py") if p.stem != "__init__")
)


def source_digest() -> str:
    """SHA-256 of the kernels' source files.

    numba's on-disk cache keys a function by its own bytecode only, not by the functions it
    calls: a caller compiled against old kernels would be loaded after a kernel changes. A
    fused caller folds this digest into its cache key (a closure constant) to prevent that.
    """
    h = hashlib.sha256()
    here = Path(__file__).parent
    for name in KERNEL_MODULES:
        h.update((here / f"{name}.py").read_bytes())
    return h.hexdigest()
