"""Locate bundled data (URDFs, scenarios) in an installed wheel or a source checkout."""

from __future__ import annotations

from pathlib import Path

from humads_pin import PACKAGE_DIR
from humads_pin.errors import InputError


def data_dir(kind: str) -> Path:
    """Directory of bundled ``kind`` files ('urdf' or 'scenarios').

    A wheel carries them inside the package (``humads_pin/_data/KIND``, see pyproject's
    force-include); an editable install or a checkout uses the top-level folder.
    """
    for cand in (PACKAGE_DIR / "_data" / kind, PACKAGE_DIR.parent / kind):
        if cand.is_dir():
            return cand
    raise InputError(f"bundled data folder {kind!r} not found next to {PACKAGE_DIR}")
