"""Steering assists by name: the built-ins and plug-ins (``FILE.py:Class``, ``pkg.mod:Class``)."""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from humads_pin.blocks.ads.paper import PaperAds
from humads_pin.blocks.ads.protocol import SteeringAssist
from humads_pin.blocks.ads.yielding import YieldingAds
from humads_pin.core.config import clip, quote, unknown_key
from humads_pin.core.errors import InputError

__all__ = ["BUILTIN_ASSISTS", "describe", "make_assist"]


#: The built-in assists by ``[ads] controller`` name.
BUILTIN_ASSISTS: dict[str, type] = {"paper": PaperAds, "yielding": YieldingAds}


def _load_class(spec: str, base_dir: Path, where: str) -> type:
    """The class named by ``'file.py:Class'`` (relative to ``base_dir``) or ``'pkg.mod:Class'``."""
    builtins = BUILTIN_ASSISTS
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
