"""One exception tree for humads-pin.

Anything a user can cause (bad option, bad file, bad parameter) raises a subclass of
:class:`HumadsError`; the command-line layer turns it into a one-line message and exit code 2.
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping
from typing import TypeVar

_T = TypeVar("_T")


class HumadsError(Exception):
    """Base class of every error humads-pin raises on purpose."""

    exit_code = 2


class InputError(HumadsError, ValueError):
    """A user-supplied value (option, file, parameter) is invalid."""


class SimulationError(HumadsError, RuntimeError):
    """A simulation diverged or reached a physically impossible state."""

    exit_code = 3


def check_positive(name: str, value: float, *, allow_zero: bool = False) -> float:
    """Return ``value`` as float if it is a finite, positive real number, else raise
    :class:`InputError` (strings, booleans and None are not numbers here)."""
    bound = ">= 0" if allow_zero else "> 0"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        shown = repr(value) if len(repr(value)) <= 60 else repr(value)[:57] + "..."
        raise InputError(f"{name}={shown} is invalid: allowed values are numbers {bound}")
    v = float(value)
    ok = v >= 0.0 if allow_zero else v > 0.0
    if not (ok and v == v and v not in (float("inf"), float("-inf"))):
        raise InputError(f"{name}={value!r} is invalid: allowed values are finite and {bound}")
    return v


def lookup(registry: Mapping[str, _T], name: str, what: str) -> _T:
    """``registry[name]``, or an InputError naming the value and the allowed ones."""
    try:
        return registry[name]
    except KeyError:
        raise InputError(
            f"{what} {name!r} is unknown: allowed values are {', '.join(registry)}"
        ) from None
