"""The steering-assist plug-in interface: what every ADS steering law sees and returns.

A steering assist is any object with a method ``torque(self, obs) -> float`` and, optionally,
``reset(self, scenario)`` (structural typing: it need not import or subclass anything of ours).
Every physics step the closed loop hands it a read-only :class:`AdsObservation` and applies the
returned column torque [N m] through the actuator, whose torque limit applies to every assist
(:class:`~humads_pin.blocks.ads.actuator.SteeringActuator`). The paper's eq. 9 ADS is one such assist
(:class:`~humads_pin.blocks.ads.paper.PaperAds`).

Selection in a scenario TOML::

    [ads]
    controller = "paper"                  # built-in (_builtin_registry), the default
    # controller = "yielding"             # built-in: eq. 9 yielding to an opposing driver
    # controller = "my_assist.py:MyAssist" # a file next to the scenario, class name after ':'
    # controller = "package.module:Class"  # an importable module
    [ads.params]                          # keyword arguments of the class's constructor
    gain_nm_per_rad = 40.0
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import math
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

from humads_pin.core.config import clip, quote, unknown_key
from humads_pin.core.errors import InputError

if TYPE_CHECKING:
    from humads_pin.scenario.scenario import Scenario


class AdsObservation(NamedTuple):
    """What a steering assist observes at one physics step (read-only: a named tuple).

    Vehicle quantities come from the outer loop (updated every ``simulation.outer_every``
    physics steps, 20 ms by default) and are held in between; wheel quantities are of the
    current physics step.
    """

    #: Simulation time [s] since the run started (reference time = time_s + timing.sim_start_s).
    time_s: float
    #: Steering-wheel angle delta_sw [rad], positive counter-clockwise (a left turn).
    wheel_angle_rad: float
    #: Steering-wheel rate [rad/s].
    wheel_rate_radps: float
    #: Column torque sensor between actuator and wheel over the last physics step [N m]
    #: (paper Fig. 3: T_hm - J_wheel dd(delta)); 0 at the first step.
    sensor_torque_nm: float
    #: Vehicle position along the road [m] and lateral position [m] (left positive).
    x_m: float
    y_m: float
    #: Vehicle heading psi [rad] and yaw rate [rad/s].
    heading_rad: float
    yaw_rate_radps: float
    #: Vehicle speed [m/s] and lateral acceleration a_y = V (beta' + r) [m/s^2].
    speed_mps: float
    lateral_accel_mps2: float
    #: Steering-wheel reference of the assist's own task reasoning (eq. 2 with the condition's
    #: ADS parameters and path) [rad]; NaN when the condition gives the ADS no reasoning.
    reference_steering_rad: float
    #: The ADS's desired lateral position [m] as a function of reference time [s]; use
    #: :meth:`lateral_target_m`.
    path_m_of_t: Callable[[float], float] = lambda _t: math.nan
    #: Reference time of ``time_s`` [s].
    reference_time_s: float = 0.0

    def lateral_target_m(self, preview_s: float = 0.0) -> float:
        """The ADS's desired lateral position [m] ``preview_s`` [s] ahead (0 <= preview <= 2 s)."""
        if not 0.0 <= preview_s <= MAX_PREVIEW_S:
            raise ValueError(f"preview_s={preview_s!r} is invalid: allowed 0 <= preview_s <= 2 s")
        return float(self.path_m_of_t(self.reference_time_s + preview_s))


#: Longest preview an assist may ask of the path [s] (the reference is built this far ahead).
MAX_PREVIEW_S = 2.0


@runtime_checkable
class SteeringAssist(Protocol):
    """A steering assist: column torque [N m] from an observation."""

    def torque(self, obs: AdsObservation) -> float:
        """Column torque [N m] the assist asks for (before the actuator's limit)."""
        ...


def _builtin_registry() -> dict[str, type]:
    from humads_pin.blocks.ads.paper import PaperAds
    from humads_pin.blocks.ads.yielding import YieldingAds

    return {"paper": PaperAds, "yielding": YieldingAds}


def _load_class(spec: str, base_dir: Path, where: str) -> type:
    """The class named by ``'file.py:Class'`` (relative to ``base_dir``) or ``'pkg.mod:Class'``."""
    builtins = _builtin_registry()
    if spec in builtins:
        return builtins[spec]
    if ":" not in spec:
        raise InputError(
            f"{where}.controller={quote(spec)} is invalid: allowed: {', '.join(builtins)}, "
            "'FILE.py:Class' (a file next to the scenario) or 'package.module:Class'"
        )
    mod_name, _, cls_name = spec.rpartition(":")
    if not mod_name or not cls_name.isidentifier():
        raise InputError(
            f"{where}.controller={quote(spec)} is invalid: allowed: 'FILE.py:Class' or "
            "'package.module:Class' with a class name after ':'"
        )
    if mod_name.endswith(".py"):
        path = Path(mod_name)
        path = path if path.is_absolute() else base_dir / path
        try:
            found = path.is_file()
        except (OSError, ValueError):  # a name too long, a NUL byte
            found = False
        if not found:
            raise InputError(f"{where}.controller: plug-in file {quote(str(path))} not found")
        unique = f"humads_assist_{abs(hash(str(path.resolve())))}"
        module_spec = importlib.util.spec_from_file_location(unique, path)
        if module_spec is None or module_spec.loader is None:
            raise InputError(f"{where}.controller: {quote(str(path))} cannot be loaded as Python")
        module = importlib.util.module_from_spec(module_spec)
        sys.modules[unique] = module  # lets pickling (process pools) find the class again
        try:
            module_spec.loader.exec_module(module)
        except (Exception, SystemExit) as exc:
            del sys.modules[unique]
            raise InputError(
                f"{where}.controller: importing {quote(str(path))} failed: "
                f"{type(exc).__name__}: {clip(str(exc))}"
            ) from None
    else:
        try:
            module = importlib.import_module(mod_name)
        except Exception as exc:
            raise InputError(
                f"{where}.controller: module {mod_name!r} cannot be imported: "
                f"{type(exc).__name__}: {clip(str(exc))}"
            ) from None
    cls = getattr(module, cls_name, None)
    if cls is None or not inspect.isclass(cls):
        names = [n for n, v in vars(module).items() if inspect.isclass(v) and hasattr(v, "torque")]
        raise unknown_key(f"{where}.controller", cls_name, names, what="assist class")
    if not callable(getattr(cls, "torque", None)):
        raise InputError(
            f"{where}.controller: {cls_name} has no method torque(self, obs) -> float; "
            "allowed: a class with that method"
        )
    return cls


def _check_params(cls: type, params: Mapping[str, Any], where: str) -> None:
    """Every key of ``[ads.params]`` must be a constructor argument (unless it takes **kwargs)."""
    try:
        sig = inspect.signature(cls)
    except (TypeError, ValueError):
        return
    ps = sig.parameters.values()
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in ps):
        return
    names = [p.name for p in ps if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
    for key in params:
        if key not in names:
            raise unknown_key(f"{where}.params", key, names, what="parameter")
    missing = [
        p.name
        for p in ps
        if p.default is inspect.Parameter.empty
        and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
        and p.name not in params
    ]
    if missing:
        raise InputError(
            f"{where}.params: missing {', '.join(missing)} (required by {cls.__name__}'s "
            "constructor)"
        )


def make_assist(
    spec: str, params: Mapping[str, Any], base_dir: Path, where: str = "ads"
) -> SteeringAssist:
    """Build the assist named by ``spec`` with ``params`` as constructor keywords.

    Raises:
        InputError: unknown built-in, missing file or class, a constructor that rejects the
            parameters (one line naming the key and what is allowed).
    """
    cls = _load_class(spec, base_dir, where)
    _check_params(cls, params, where)
    try:
        assist = cls(**params)
    except InputError as exc:
        raise InputError(f"{where}.params: {exc}") from None
    except (Exception, SystemExit) as exc:
        raise InputError(
            f"{where}.params: {spec} rejected its parameters: {type(exc).__name__}: "
            f"{clip(str(exc))}"
        ) from None
    return assist


def describe(spec: str) -> str:
    """A short label of an assist spec for messages (the class name, or the built-in's name)."""
    return spec if ":" not in spec else spec.rpartition(":")[2] + f" ({spec})"


def check_torque(value: Any, spec: str, time_s: float) -> float:
    """The plug-in's return value as a finite float, or a SimulationError naming it."""
    from humads_pin.core.errors import SimulationError

    real = (int, float, np.integer, np.floating)
    ok_type = isinstance(value, real) or (
        isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind in "iuf"
    )
    if isinstance(value, (bool, np.bool_)) or not ok_type:
        raise SimulationError(
            f"ADS plug-in {spec} returned {quote(value)} at t={time_s:.4f} s; "
            "allowed: a finite real number [N m]"
        )
    try:
        v = float(value)
    except OverflowError:  # an int beyond float range
        v = math.inf
    if not math.isfinite(v):
        raise SimulationError(
            f"ADS plug-in {spec} returned {quote(value)} at t={time_s:.4f} s; allowed: a finite "
            "number [N m]"
        )
    return v


__all__ = [
    "MAX_PREVIEW_S",
    "AdsObservation",
    "SteeringAssist",
    "check_torque",
    "describe",
    "make_assist",
    "reset_assist",
]


def reset_assist(assist: Any, scenario: Scenario, spec: str) -> None:
    """Call ``assist.reset(scenario)`` if it has one; a failure is the plug-in's, named."""
    reset = getattr(assist, "reset", None)
    if reset is None:
        return
    from humads_pin.core.errors import SimulationError

    try:
        reset(scenario)
    except (Exception, SystemExit) as exc:
        raise SimulationError(
            f"ADS plug-in {spec} raised {type(exc).__name__} in reset(): {clip(str(exc))}"
        ) from None
