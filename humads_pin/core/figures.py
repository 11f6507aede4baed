"""Matplotlib for every figure of the package: pyplot on the file-only Agg backend.

Imported on first use only (Matplotlib takes ~0.7 s to import and most commands draw nothing);
a forking writer calls it once before forking so the children inherit it.
"""

from __future__ import annotations

from typing import Any


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
