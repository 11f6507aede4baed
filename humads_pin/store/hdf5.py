"""Result files: HDF5 with units and provenance, written atomically; output-folder checks.

Every file carries, as root attributes, the package version, the git revision when the code runs
from a checkout, library versions, the command line, the creation time and the full parameter
set (JSON). Datasets carry CF's ``units`` and ``long_name`` attributes and named dimensions
(HDF5 dimension scales, :func:`write_group`), so netCDF tools open them. Files are written
under a temporary name in the target folder and renamed when complete, so an interrupted run
never leaves a half-written file.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import functools
import hashlib
import io
import json
import os
import platform
import subprocess
import sys
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from importlib import metadata
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from humads_pin.core.files import (  # noqa: F401
    atomic_path,
    remove_temporaries,
    to_jsonable,
    write_bytes_atomic,
)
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


def _string_data(data: np.ndarray) -> bool:
    return data.dtype.kind in "USO"


def write_group(grp, tree: Mapping[str, Any], scales: Mapping[str, Any] | None = None) -> None:
    """Write a nested mapping into an open h5py group: Mappings become groups, Signals
    datasets, other values attributes (JSON when not a number or a string).

    A :class:`Signal` whose ``dims`` are its own key alone is a coordinate: an HDF5 dimension
    scale, written first, which the Signals of the same group and of its subgroups attach to by
    dimension name (``scales``: those of the enclosing groups). So netCDF readers (h5netcdf,
    xarray) see named dimensions with their coordinates instead of ``phony_dim_*``.
    """
    scales = dict(scales or {})
    signals = {k: v for k, v in tree.items() if isinstance(v, Signal)}
    # Coordinates first: the other datasets of the group attach to them.
    order = sorted(signals, key=lambda k: signals[k].dims != (k,))
    made = {}
    for key in order:
        val = signals[key]
        data = np.asarray(val.data)
        if _string_data(data):
            ds = grp.create_dataset(key, data=data.astype(object), dtype=h5py.string_dtype())
        else:
            ds = grp.create_dataset(
                key, data=data, compression="gzip", compression_opts=4, shuffle=True
            )
            ds.attrs[CHECKSUM_ATTR] = data_sha256(data)
            ds.attrs["units"] = val.unit or "1"
        if val.description:
            ds.attrs["long_name"] = val.description
        for k, v in val.attrs.items():
            ds.attrs[k] = v
        if val.dims == (key,):
            ds.make_scale(key)
            scales[key] = ds
        made[key] = ds
    for key, val in signals.items():
        if val.dims == (key,):
            continue
        if val.dims and len(val.dims) != made[key].ndim:
            raise ValueError(f"{key}: dims {val.dims} for an array of {made[key].ndim} axes")
        for axis, dim in enumerate(val.dims):
            made[key].dims[axis].attach_scale(scales[dim])
    for key, val in tree.items():
        if isinstance(val, Signal):
            continue
        if isinstance(val, Mapping):
            write_group(grp.require_group(key), val, scales)
        else:
            set_attr(grp, key, attr_value(val))


#: HDF5 types (in the file, in memory) of the attribute values :func:`set_attr` writes itself,
#: as ``h5py`` makes them (``h5t.py_create`` of the value's NumPy type, logical and not).
_ATTR_TYPES: dict[type, tuple[np.dtype, Any, Any]] = {}
_SCALAR_SPACE: list[Any] = []


def _attr_types(kind: type) -> tuple[np.dtype, Any, Any]:
    if kind not in _ATTR_TYPES:
        dtype = {str: h5py.string_dtype(), float: np.dtype("f8"), int: np.dtype("i8")}[kind]
        _ATTR_TYPES[kind] = (
            dtype,
            h5py.h5t.py_create(dtype, logical=True),
            h5py.h5t.py_create(dtype),
        )
    return _ATTR_TYPES[kind]


def set_attr(obj: Any, key: str, value: Any) -> None:
    """``obj.attrs[key] = value``, the same attribute (type, shape, bytes) in less than half
    the time for a new scalar string, float or integer: ``h5py``'s ``AttributeManager``
    (checks, type guessing, ~80 us an attribute) is most of writing a part file of ~60 of them;
    here the HDF5 calls it ends in are made directly. Anything else goes through ``h5py``."""
    kind = type(value)
    name = key.encode("ascii", "ignore")
    if (
        kind not in (str, float, int)
        or (kind is int and not -(2**63) <= value < 2**63)
        or name.decode("ascii") != key
        or h5py.h5a.exists(obj.id, name)
    ):
        obj.attrs[key] = value
        return
    dtype, file_type, mem_type = _attr_types(kind)
    if not _SCALAR_SPACE:
        _SCALAR_SPACE.append(h5py.h5s.create(h5py.h5s.SCALAR))
    attr = h5py.h5a.create(obj.id, name, file_type, _SCALAR_SPACE[0])
    try:
        attr.write(np.array(value, dtype=dtype), mtype=mem_type)
    finally:
        attr.close()


def attr_value(val: Any) -> Any:
    """What :func:`write_group` stores as an attribute for a value that is not a group or a
    dataset: numbers and strings as they are, anything else as JSON."""
    return val if isinstance(val, (int, float, str, np.number)) else json.dumps(to_jsonable(val))


#: The attributes by which HDF5 dimension scales refer to each other (object references, which
#: point into the file they were written in).
_SCALE_REFERENCES = ("DIMENSION_LIST", "REFERENCE_LIST")


def copy_group(src, dest_parent, name: str) -> None:
    """Copy the h5py group ``src`` (of another file) to ``dest_parent[name]``, with its
    dimension scales attached again in the destination: HDF5's copy keeps the scales'
    object references, which point into the source file (and read as damaged there)."""
    dest_parent.copy(src, dest_parent, name=name)
    dst = dest_parent[name]
    names: list[str] = []
    src.visititems(lambda rel, obj: names.append(rel) if isinstance(obj, h5py.Dataset) else None)
    for rel in names:
        for attr in _SCALE_REFERENCES:
            if attr in dst[rel].attrs:
                del dst[rel].attrs[attr]
    for rel in names:
        for axis, dim in enumerate(src[rel].dims):
            if len(dim):
                scale_rel = dim[0].name[len(src.name) + 1 :]
                dst[rel].dims[axis].attach_scale(dst[scale_rel])


@dataclasses.dataclass(frozen=True)
class Signal:
    """A logged array with its unit (CF ``units``), meaning (CF ``long_name``) and dimensions.

    ``dims`` names each axis (``("time", "joint")``); a Signal whose dims are its own key is
    a coordinate (a dimension scale, see :func:`write_group`). ``attrs`` are further dataset
    attributes (the block that produced it, its implementation).
    """

    data: np.ndarray
    unit: str
    description: str = ""
    dims: tuple[str, ...] = ()
    attrs: Mapping[str, Any] = dataclasses.field(default_factory=dict)


@contextmanager
def new_hdf5(final: str | Path, digest: list[str] | None = None) -> Iterator[h5py.File]:
    """An HDF5 file to fill within the block, built in memory and written to ``final``
    atomically when the block ends (nothing is written if it raises); ``digest``, when given,
    gets the sha256 of the bytes written appended.

    In memory because HDF5 does not survive its own write errors: on a full disk h5py writes
    from C, reports each failed write again as its objects are freed (a dozen tracebacks) and
    can crash the process. The bytes are written once, by Python, through
    ``core.files.atomic_path``: a full disk is one ``WriteError`` line and no temporary file."""
    buf = io.BytesIO()
    with h5py.File(buf, "w") as f:
        yield f
    data = buf.getbuffer()
    if digest is not None:
        digest.append(hashlib.sha256(data).hexdigest())
    write_bytes_atomic(Path(final), data)


def write_hdf5(path: str | Path, tree: Mapping[str, Any], parameters: Any) -> Path:
    """Write a nested mapping of :class:`Signal` / scalar attributes to ``path`` atomically.

    Mappings become groups, Signals datasets, other values attributes; ``parameters`` is stored
    as JSON in the root attribute ``parameters``.
    """
    final = Path(path)
    with new_hdf5(final) as f:
        for k, v in provenance().items():
            f.attrs[k] = v
        f.attrs["parameters"] = json.dumps(to_jsonable(parameters), sort_keys=True)
        write_group(f, tree)
    return final


def save_figure(fig, path: Path, dpi: int = 130) -> Path:
    """Save a Matplotlib figure atomically as PNG (``dpi``: dots per inch)."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    return path
