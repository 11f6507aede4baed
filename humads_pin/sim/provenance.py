"""Which implementation produced each signal of a run: the diagram's block (sim/diagram.py)
plus the builder's choice for it (sim/builder.py), for the result files' provenance.

A signal's meaning (``long_name``) is the diagram's; the block that wrote it is the diagram's
only writer of it, and the implementation is what the builder built for that block in this run
(the class and its docstring's first line, and for a steering-assist plug-in its class, the
file it was loaded from and that file's sha256). So ``ads_torque`` of a run with a plug-in is
described as the plug-in's, never as eq. 9.
"""

from __future__ import annotations

import hashlib
import inspect
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from humads_pin.sim.diagram import BLOCKS

if TYPE_CHECKING:
    from humads_pin.sim.builder import Blocks

#: Signal name -> the block of the diagram that writes it (``time`` is the loop's clock).
SIGNAL_WRITER: dict[str, str] = {name: b.name for b in BLOCKS for name in b.outputs}
#: The block name given to the loop's clock.
CLOCK = "loop"


def _summary(obj: Any) -> str:
    doc = inspect.getdoc(type(obj)) or ""
    first = doc.strip().split("\n\n")[0].replace("\n", " ")
    return f"{type(obj).__name__}: {first}" if first else type(obj).__name__


def _file_sha256(path: str) -> str:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return "unreadable"


#: How deep :func:`plugin_files` looks into a block's attributes for a plug-in object (the ADS
#: block -> its actuator -> the assist is two levels).
_PLUGIN_DEPTH = 2


#: Top-level modules of humads-pin and of its runtime dependencies (pyproject.toml): objects of
#: their classes are not plug-ins.
_OURS = frozenset(
    {"humads_pin", "numpy", "scipy", "numba", "pinocchio", "control", "h5py", "click",
     "matplotlib", "dask", "distributed"}
)  # fmt: skip


#: Attribute values never searched (numbers, text, arrays, containers).
_LEAVES = (int, float, complex, str, bytes, tuple, list, dict, set, np.ndarray)


def _user_objects(obj: Any, depth: int, seen: set[int]) -> list[Any]:
    """Objects reachable from ``obj`` through its attributes (``depth`` levels) whose class is
    not humads-pin's, a dependency's or the standard library's: the plug-ins a user handed the
    run."""
    if id(obj) in seen or depth < 0:
        return []
    seen.add(id(obj))
    top = (type(obj).__module__ or "builtins").split(".")[0]
    if top not in _OURS and top not in sys.stdlib_module_names:
        return [obj]
    found = []
    children = list(getattr(obj, "__dict__", {}).values())
    for cls in type(obj).__mro__:  # slotted attributes (the actuator has __slots__)
        slots = getattr(cls, "__slots__", ())
        for name in (slots,) if isinstance(slots, str) else slots:
            if hasattr(obj, name):
                children.append(getattr(obj, name))
    for child in children:
        if isinstance(child, _LEAVES) or callable(child):
            continue
        found += _user_objects(child, depth - 1, seen)
    return found


def plugin_files(blocks: Blocks) -> dict[str, str]:
    """Plug-ins of a built run (objects of a user's class inside any block, e.g. a steering
    assist) -> ``"FILE sha256:HEX"``: the source file the class was loaded from and its
    sha256."""
    out: dict[str, str] = {}
    seen: set[int] = set()
    for b in BLOCKS:
        for obj in _user_objects(getattr(blocks, b.name), _PLUGIN_DEPTH, seen):
            cls = type(obj)
            try:
                src = inspect.getsourcefile(cls) or ""
            except TypeError:  # a class without a file (made in a notebook cell)
                src = ""
            # A file's class as a scenario names it (FILE.py:Class), else module:Class.
            name = f"{Path(src).name if src else cls.__module__}:{cls.__qualname__}"
            out[name] = f"{src} sha256:{_file_sha256(src)}" if src else "no source file"
    return out


def implementations(blocks: Blocks) -> dict[str, str]:
    """Block name -> what the builder built for it in this run (module docstring)."""
    out = {CLOCK: f"the closed loop's clock (sim/loop.py): {blocks.loop}"}
    for b in BLOCKS:
        obj = getattr(blocks, b.name)
        text = _summary(obj)
        actuator = getattr(obj, "actuator", None)
        if b.name == "ads" and actuator is not None:
            if actuator.paper_gain is not None:
                text += f" (K_GADS = {actuator.paper_gain:g} N m/rad"
            else:
                files = plugin_files(blocks)
                text += f" (plug-in {'; '.join(f'{k}, {v}' for k, v in files.items())}"
            text += f"; actuator limit {actuator.limit_nm:g} N m)"
        out[b.name] = text
    return out


def signal_provenance(name: str, blocks: Mapping[str, str]) -> dict[str, str]:
    """The ``block`` and ``implementation`` attributes of signal ``name`` in a run whose
    :func:`implementations` are ``blocks`` (empty when unknown, e.g. a file of an older layout)."""
    block = SIGNAL_WRITER.get(name, CLOCK if name == "time" else "")
    if not block:
        return {}
    out = {"block": block}
    if block in blocks:
        out["implementation"] = blocks[block]
    return out
