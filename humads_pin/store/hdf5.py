"""Result files: HDF5 with units and provenance, written atomically; output-folder checks.

Every file carries, as root attributes, the package version, the git revision when the code runs
from a checkout, library versions, the command line, the creation time and the full parameter
set (JSON). Datasets carry a ``unit`` attribute. Files are written under a temporary name in the
target folder and renamed when complete, so an interrupted run never leaves a half-written file.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import functools
import hashlib
import json
import os
import platform
import subprocess
import sys
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from humads_pin.core.files import atomic_path, remove_temporaries, to_jsonable  # noqa: F401
from humads_pin.core.resources import PACKAGE_DIR
from humads_pin.core.resources import VERSION as __version__
from humads_pin.store.outdir import prepare_output_dir  # noqa: F401  (re-exported)

_LIBS = ("pin", "numpy", "scipy", "control", "h5py", "click", "matplotlib", "dask", "distributed")


@functools.cache
def git_revision() -> str:
    """``git describe`` of the source checkout, or 'unknown' for an installed wheel.

    Asked once per process (a sweep writes a file per run; git takes ~12 ms): the code this
    process runs is the code it imported, whatever the checkout does later."""
    try:
        out = subprocess.run(
            ["git", "describe", "--always", "--dirty", "--abbrev=12"],
            cwd=PACKAGE_DIR.parent,
            capture_output=True,
            text=True,
            timeout=5,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() if out.returncode == 0 and out.stdout.strip() else "unknown"


def library_versions() -> dict[str, str]:
    """Python's and the numerical libraries' versions, for provenance."""
    return dict(_library_versions())


@functools.cache
def _library_versions() -> dict[str, str]:
    vers = {"python": platform.python_version()}
    for lib in _LIBS:
        try:
            vers[lib] = metadata.version(lib)
        except metadata.PackageNotFoundError:
            vers[lib] = "not installed"
    return vers


def provenance() -> dict[str, str]:
    """The root attributes every result file carries: versions, git revision, command line,
    creation time, cores."""
    return {
        "humads_pin_version": __version__,
        "git_revision": git_revision(),
        "library_versions": json.dumps(library_versions()),
        "command_line": " ".join(sys.argv),
        "created_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "host_cpu_count": str(os.cpu_count()),
    }


#: Attribute holding the SHA-256 of a dataset's bytes (C order, as written).
CHECKSUM_ATTR = "sha256"


def data_sha256(data: np.ndarray) -> str:
    """sha256 of an array's bytes in C order (the checksum stored beside each dataset)."""
    return hashlib.sha256(np.ascontiguousarray(data).tobytes()).hexdigest()


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a file's bytes (provenance of input files such as a reference CSV)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def verify_datasets(group) -> None:
    """Read every dataset under an open h5py group in full and check its stored checksum.

    Raises OSError naming the first damaged dataset (h5py raises OSError itself for bytes it
    cannot decompress). Datasets written without a checksum are read, not compared.
    """
    bad: list[str] = []

    def visit(name, obj) -> None:
        if bad or not isinstance(obj, h5py.Dataset):
            return
        data = obj[()]
        want = obj.attrs.get(CHECKSUM_ATTR)
        if want is not None and data_sha256(np.asarray(data)) != str(want):
            bad.append(obj.name)

    group.visititems(visit)
    if bad:
        raise OSError(f"dataset {bad[0]} does not match its {CHECKSUM_ATTR} checksum")


def _write_group(grp, tree: Mapping[str, Any]) -> None:
    for key, val in tree.items():
        if isinstance(val, Signal):
            data = np.asarray(val.data)
            ds = grp.create_dataset(
                key, data=data, compression="gzip", compression_opts=4, shuffle=True
            )
            ds.attrs[CHECKSUM_ATTR] = data_sha256(data)
            ds.attrs["unit"] = val.unit
            if val.description:
                ds.attrs["description"] = val.description
        elif isinstance(val, Mapping):
            _write_group(grp.require_group(key), val)
        else:
            grp.attrs[key] = (
                val
                if isinstance(val, (int, float, str, np.number))
                else json.dumps(to_jsonable(val))
            )


@dataclasses.dataclass(frozen=True)
class Signal:
    """A logged array with its unit."""

    data: np.ndarray
    unit: str
    description: str = ""


def write_hdf5(path: str | Path, tree: Mapping[str, Any], parameters: Any) -> Path:
    """Write a nested mapping of :class:`Signal` / scalar attributes to ``path`` atomically.

    Mappings become groups, Signals datasets, other values attributes; ``parameters`` is stored
    as JSON in the root attribute ``parameters``.
    """
    final = Path(path)
    with atomic_path(final) as tmp, h5py.File(tmp, "w") as f:
        for k, v in provenance().items():
            f.attrs[k] = v
        f.attrs["parameters"] = json.dumps(to_jsonable(parameters), sort_keys=True)
        _write_group(f, tree)
    return final


def save_figure(fig, path: Path, dpi: int = 130) -> Path:
    """Save a Matplotlib figure atomically as PNG (``dpi``: dots per inch)."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    return path
