"""humads-pin: a Pinocchio re-implementation of HuMADS (Mbanisi, Kimpara et al.).

A driver's two arms on a steering wheel, sharing control with an automated driving system.
"""

from __future__ import annotations

from pathlib import Path

__version__ = "0.1.0"

#: Top of the source tree (holds ``urdf/`` and ``scenarios/``).
PACKAGE_DIR = Path(__file__).resolve().parent
