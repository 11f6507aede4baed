"""Locate bundled data (URDFs, scenarios) in an installed wheel or a source checkout."""

from __future__ import annotations

from pathlib import Path

from humads_pin.core.errors import InputError

#: The package's version (also ``humads_pin.__version__`` and pyproject's ``version``).
VERSION = "0.2.0"

#: The package folder (holds ``_data/`` in a wheel; in a checkout its parent holds ``urdf/`` and
#: ``scenarios/``).
PACKAGE_DIR = Path(__file__).resolve().parents[1]


def data_dir(kind: str) -> Path:
    """Directory of bundled ``kind`` files ('urdf' or 'scenarios').

    A wheel carries them inside the package (``humads_pin/_data/KIND``, see pyproject's
    force-include); an editable install or a checkout uses the top-level folder.
    """
    for cand in (PACKAGE_DIR / "_data" / kind, PACKAGE_DIR.parent / kind):
        if cand.is_dir():
            return cand
    raise InputError(f"bundled data folder {kind!r} not found next to {PACKAGE_DIR}")
