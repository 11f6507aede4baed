"""Named layouts of flat float64 vectors (parameter, work and output vectors of a fused kernel).

A fused numba kernel takes few, flat arguments (each array argument costs a conversion per call
from Python), so its parameters and scratch live in one vector each. :class:`Layout` places
named blocks one after the other so that no offset is numbered by hand::

    PAR = Layout((("k", 1), ("c", 1), ("frame_offset", 12)))
    PAR.c, PAR.size, PAR.span("frame_offset")    # 1, 14, slice(2, 14)

numba cannot read a Python object's attributes, but it freezes a global named tuple into
compile-time constants: a kernel reads ``PAR.offsets.c`` (``offsets`` is such a tuple).
"""

from __future__ import annotations

import keyword
from collections import namedtuple
from collections.abc import Iterable
from typing import Any

from humads_pin.core.errors import InputError


class Layout:
    """Offsets of named, consecutive blocks in a flat vector.

    Args:
        fields: (name, size) pairs in storage order; a name is a Python identifier (not
            ``size``, ``offsets``, ``fields`` or ``span``/``length``), a size an int >= 0
            (elements).

    Attributes:
        size: the total number of elements.
        offsets: a named tuple of the offsets (field order) plus ``size``, for numba code.
        fields: the (name, size) pairs.

    Each field name is also an attribute holding its offset.
    """

    _RESERVED = frozenset({"size", "offsets", "fields", "span", "length"})

    def __init__(self, fields: Iterable[tuple[str, int]]) -> None:
        self.fields = tuple((str(n), int(s)) for n, s in fields)
        names = [n for n, _ in self.fields]
        if len(set(names)) != len(names):
            raise InputError(f"layout fields {names} repeat a name")
        offs: dict[str, int] = {}
        self._len: dict[str, int] = {}
        at = 0
        for name, size in self.fields:
            if not name.isidentifier() or keyword.iskeyword(name) or name in self._RESERVED:
                raise InputError(f"layout field name {name!r} is invalid")
            if size < 0:
                raise InputError(f"layout field {name!r} has a negative size {size}")
            offs[name] = at
            self._len[name] = size
            at += size
        self.size = at
        make: Any = namedtuple
        self.offsets: Any = make("Offsets", [*names, "size"])(*offs.values(), at)
        for name, off in offs.items():
            setattr(self, name, off)

    def __getattr__(self, name: str) -> int:
        # Only reached for names that are not fields (they are set as instance attributes).
        raise AttributeError(f"layout has no field {name!r}")

    def length(self, name: str) -> int:
        """Number of elements of field ``name``."""
        return self._len[name]

    def span(self, name: str) -> slice:
        """The slice of field ``name`` in the vector."""
        off = self.offsets._asdict()[name]
        return slice(off, off + self._len[name])

    def __repr__(self) -> str:
        body = ", ".join(f"{n}@{self.offsets._asdict()[n]}:{s}" for n, s in self.fields)
        return f"Layout({body}; size {self.size})"
