"""On-disk cache of derived arrays that are slow to compute and depend only on their inputs
(the posture table: 0.5 s of inverse kinematics at every start of a command or worker).

An entry is named by the sha256 of everything that determines it (the caller's key: model,
parameters, source code, library versions), so a change to any of them misses the cache
instead of reading a stale entry; an entry is written atomically and any entry that cannot be
read back whole is ignored and rewritten. ``HUMADS_PIN_CACHE_DIR`` moves the cache (default:
``$XDG_CACHE_HOME/humads-pin`` or ``~/.cache/humads-pin``); ``HUMADS_PIN_CACHE_DIR=off`` turns it
off. An unwritable cache is silently skipped: it only saves time.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

#: Bumped when the layout of entries changes.
FORMAT = 1
ENV = "HUMADS_PIN_CACHE_DIR"


def cache_dir() -> Path | None:
    """The cache folder, or None when the cache is off."""
    env = os.environ.get(ENV)
    if env is not None:
        return None if env.strip().lower() in ("", "off", "0", "none") else Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "humads-pin"


def digest(parts: Mapping[str, str | bytes]) -> str:
    """sha256 over named parts (order-independent), the name of a cache entry."""
    h = hashlib.sha256(f"humads-pin cache format {FORMAT}\0".encode())
    for name in sorted(parts):
        value = parts[name]
        data = value.encode() if isinstance(value, str) else value
        h.update(f"{name}\0{len(data)}\0".encode())
        h.update(data)
    return h.hexdigest()


def load(kind: str, key: str) -> dict[str, np.ndarray] | None:
    """The arrays of entry ``key`` of ``kind``, or None (off, missing or unreadable)."""
    folder = cache_dir()
    if folder is None:
        return None
    path = folder / kind / f"{key}.npz"
    try:
        z = np.load(path, allow_pickle=False)
        if not isinstance(z, np.lib.npyio.NpzFile):  # a bare .npy under an .npz name
            return None
        with z:
            if str(z["_key"]) != key:  # a renamed or truncated-and-padded file
                return None
            return {k: z[k] for k in z.files if not k.startswith("_")}
    except Exception:  # whatever a damaged file raises: it only costs the time to redo it
        return None


def save(kind: str, key: str, arrays: Mapping[str, np.ndarray], about: Mapping[str, str]) -> None:
    """Store ``arrays`` as entry ``key`` of ``kind`` (``about``: what it was made from, for a
    reader); never raises for a cache that cannot be written."""
    folder = cache_dir()
    if folder is None:
        return
    with contextlib.suppress(OSError, ValueError):
        target = folder / kind
        target.mkdir(parents=True, exist_ok=True)
        _remove_orphans(target)
        final = target / f"{key}.npz"
        tmp = target / f".{key}.tmp-{os.getpid()}.npz"
        try:
            payload = {"_key": np.array(key), "_about": np.array(json.dumps(dict(about)))}
            savez: Any = np.savez  # its keyword arrays are typed as its own options
            savez(tmp, **payload, **arrays)
            os.replace(tmp, final)
        finally:
            tmp.unlink(missing_ok=True)


def _remove_orphans(folder: Path) -> None:
    """Delete temporary entries whose writer is gone (a process killed while saving)."""
    for p in folder.glob(".*.tmp-*.npz"):
        pid = p.name.rsplit(".tmp-", 1)[-1].removesuffix(".npz")
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            with contextlib.suppress(OSError):
                p.unlink()
        except OSError:  # alive, another user's: leave it
            pass
