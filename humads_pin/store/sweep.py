"""Sweep results on disk, designed so that no interruption loses a finished run or leaves a
corrupt file (docs/sweeps.md).

Layout of the output folder::

    sweep.parts/<run_id>.h5   journal: one small HDF5 file per finished run (ok or failed)
    sweep.h5                  every planned run that has a part, one group per run id
    sweep.csv                 one row per planned run (pending runs too)
    plots/<metric>.png        each metric against each varied parameter

Only the driver process writes. A part is written under a temporary name and renamed when
complete (``results.atomic_path``), so it either exists whole or not at all; ``sweep.h5``,
``sweep.csv`` and the plots are derived from the parts and rebuilt the same way at the end of a
sweep and when it is interrupted. A killed sweep therefore leaves the previous ``sweep.h5``
intact plus the parts of every run finished since; the next invocation skips them.
"""

from __future__ import annotations

import csv
import functools
import hashlib
import io
import json
import math
import os
import textwrap
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from h5py._hl.base import dlcpl  # h5py's link creation properties (Group.copy's)

from humads_pin.core.figures import pyplot
from humads_pin.core.files import to_jsonable
from humads_pin.core.forked import run_split
from humads_pin.core.units import pretty_label  # noqa: F401  (re-exported)
from humads_pin.plots.study import COLOURS
from humads_pin.scenario.conditions import CONDITIONS
from humads_pin.scenario.sweep_spec import RunSpec, SweepSpec
from humads_pin.store.hdf5 import (
    Signal,
    atomic_path,
    attr_value,
    copy_group,
    new_hdf5,
    provenance,
    remove_temporaries,
    set_attr,
    verify_datasets,
    write_group,
)
from humads_pin.store.runs import (
    LAYOUT_ATTR,
    LAYOUT_VERSION,
    SUMMARY,
    group_tree,
    layout_version,
    read_metrics,
    summary_tree,
)

PARTS_DIR = "sweep.parts"
COMBINED = "sweep.h5"
SUMMARY_CSV = "sweep.csv"
PLOTS_DIR = "plots"
#: Part-file provenance copied onto each run group of the combined file.
_PART_PROVENANCE = ("humads_pin_version", "git_revision", "created_utc")
#: Root attribute of a part file: sha256 of every attribute in the file (:func:`attrs_sha256`).
#: The datasets carry their own checksums (store/hdf5.py); this one covers what a resume
#: trusts beside them (status, metrics, parameters, scenario), which HDF5 itself does not.
ATTRS_CHECKSUM = "attrs_sha256"
#: Dimension-scale attributes (object references) hashed by the scales' names instead.
_SCALE_BOOKKEEPING = frozenset({"DIMENSION_LIST", "REFERENCE_LIST"})


def _attr_bytes(value: Any) -> bytes:
    """An attribute's value as h5py reads it back, in bytes that change with any of its."""
    if isinstance(value, str):
        return b"s" + value.encode("utf-8", "surrogatepass")
    if isinstance(value, bytes):
        return b"b" + value
    a = np.asarray(value)
    if a.dtype.kind == "O":  # variable-length strings in an array
        return b"o" + json.dumps([str(x) for x in a.ravel()]).encode()
    return f"{a.dtype.str}{a.shape}".encode() + np.ascontiguousarray(a).tobytes()


def attrs_sha256(f: Any) -> str:
    """sha256 over every attribute of an open HDF5 file (the root, each group and dataset,
    in name order) but :data:`ATTRS_CHECKSUM` itself."""
    h = hashlib.sha256()
    objects = [("/", f)]
    f.visititems(lambda name, obj: objects.append((name, obj)))
    for name, obj in sorted(objects, key=lambda item: item[0]):
        h.update(f"{name}\0".encode())
        for key in sorted(obj.attrs):
            if (obj is f and key == ATTRS_CHECKSUM) or key in _SCALE_BOOKKEEPING:
                continue
            data = _attr_bytes(obj.attrs[key])
            h.update(f"{key}\0{len(data)}\0".encode())
            h.update(data)
        if "DIMENSION_LIST" in obj.attrs:
            # The scales a dataset's dimensions are attached to, by name: HDF5 keeps them as
            # object references, whose in-memory bytes differ from one opening to the next.
            dims = [[scale.name for scale in dim.values()] for dim in obj.dims]
            h.update(f"dims\0{json.dumps(dims)}".encode())
    return h.hexdigest()


def _value_bytes(value: Any) -> bytes | None:
    """:func:`_attr_bytes` of the value h5py reads back for an attribute written as ``value``
    (:func:`store.hdf5.attr_value`'s result), or None for a value whose reading back this does
    not reproduce (then the file itself is read)."""
    if type(value) is str:
        # A variable-length UTF-8 string; HDF5 ends one at its first NUL.
        return None if "\0" in value else _attr_bytes(value)
    if type(value) in (int, float, bool) or (
        isinstance(value, (np.number, np.bool_)) and not isinstance(value, (str, bytes))
    ):
        return _attr_bytes(np.asarray(value))  # h5py stores its NumPy scalar, reads it back
    return None


def tree_attrs_sha256(root_attrs: Mapping[str, Any], tree: Mapping[str, Any]) -> str | None:
    """:func:`attrs_sha256` of the file that ``root_attrs`` (the root's attributes) and
    ``tree`` (written by ``store.hdf5.write_group`` into the root) make, computed from the
    values instead of reading the file back (a part's ~60 attributes take ~4 ms to read);
    None for a tree with datasets (their checksums, units and dimension scales) or a value
    :func:`_value_bytes` does not reproduce: then read the file (tests hold the two equal)."""
    objects: list[tuple[str, dict[str, Any]]] = [("/", dict(root_attrs))]

    def walk(prefix: str, node: Mapping[str, Any], attrs: dict[str, Any]) -> bool:
        for key, val in node.items():
            if isinstance(val, Signal):
                return False
            if isinstance(val, Mapping):
                sub: dict[str, Any] = {}
                objects.append((f"{prefix}{key}", sub))
                if not walk(f"{prefix}{key}/", val, sub):
                    return False
            else:
                attrs[key] = attr_value(val)
        return True

    if not walk("", tree, objects[0][1]):
        return None
    h = hashlib.sha256()
    for name, attrs in sorted(objects, key=lambda item: item[0]):
        h.update(f"{name}\0".encode())
        for key in sorted(attrs):
            if (name == "/" and key == ATTRS_CHECKSUM) or key in _SCALE_BOOKKEEPING:
                continue
            data = _value_bytes(attrs[key])
            if data is None:
                return None
            h.update(f"{key}\0{len(data)}\0".encode())
            h.update(data)
    return h.hexdigest()


@dataclass(frozen=True)
class RunRecord:
    """What a part file says about a finished run (signals are not loaded)."""

    run_id: str
    status: str
    error: str
    metrics: dict[str, Any] = field(default_factory=dict)
    wall_time_s: float = math.nan
    has_signals: bool = False

    @property
    def ok(self) -> bool:
        """Whether the run finished successfully."""
        return self.status == "ok"


def part_path(out: Path, run_id: str) -> Path:
    """Path of a run's part file in the sweep's journal folder."""
    return out / PARTS_DIR / f"{run_id}.h5"


#: Records of the part files this process wrote or verified: absolute path -> (sha256 of the
#: file's bytes, its record, its root provenance of :data:`_PART_PROVENANCE`). A part whose
#: bytes still hash to the same is that record without opening it (a sweep reads its records
#: three times: to skip what is done, to combine, for a population's tables); any other part
#: is read and verified whole (:func:`read_records`).
_KNOWN: dict[str, tuple[str, RunRecord, tuple[tuple[str, str], ...]]] = {}


def forget_records() -> None:
    """Empty this process's memory of verified parts (:data:`_KNOWN`)."""
    _KNOWN.clear()


def _record_of(run: RunSpec, result: Mapping[str, Any]) -> RunRecord:
    """The record :func:`read_records` reads back from the part :func:`write_part` writes for
    ``result``: metrics as stored (booleans as 0/1, the rest as floats) and read back (0/1 as
    booleans), in HDF5's attribute order (by name)."""
    metrics = result.get("metrics", {})
    wall = result.get("wall_time_s")
    return RunRecord(
        run.run_id,
        str(result["status"]),
        str(result.get("error", "")),
        {
            k: (v if isinstance(v, bool) else float(v))
            for k, v in sorted(metrics.items(), key=lambda kv: kv[0].encode())
        },
        float(wall) if wall is not None else math.nan,
        bool(result.get("signals")),
    )


#: The last scenario written and its JSON: the runs of one body (its conditions and modes)
#: share one scenario object, whose conversion is most of a part's own work.
_LAST_SCENARIO: list[Any] = [None, None]


def _scenario_json(scenario: Any) -> Any:
    if _LAST_SCENARIO[0] is not scenario:
        _LAST_SCENARIO[:] = [scenario, to_jsonable(scenario)]
    return _LAST_SCENARIO[1]


def write_part(out: Path, run: RunSpec, result: Mapping[str, Any]) -> Path:
    """Write one finished run's part file atomically (``result``: see sweep.run_record): the
    run group of every result file (store/runs.py) plus the sweep's status, error, varied
    values, scenario, warnings and worker."""
    scenario = _scenario_json(run.scenario) if run.scenario is not None else None
    grp: dict[str, Any] = {
        "run_id": run.run_id,
        "status": result["status"],
        "error": result.get("error", ""),
        **group_tree(
            run.condition,
            run.mode,
            result.get("metrics", {}),
            dt_s=result.get("dt_s"),
            log_every=result.get("log_every"),
            signals=result.get("signals"),
            joint_names=result.get("joint_names"),
            nominal_joint_torque_nm=result.get("nominal_joint_torque_nm"),
            sim_time_s=result.get("sim_time_s"),
            wall_time_s=result.get("wall_time_s"),
            blocks=result.get("blocks"),
            plugins=result.get("plugins"),
        ),
        "parameters": {k: (int(v) if isinstance(v, bool) else v) for k, v in run.values},
        # The scenario's JSON, as write_group would make it of the scenario itself.
        "scenario": json.dumps(scenario) if scenario is not None else "null",
        "warnings": json.dumps(result.get("warnings", [])),
    }
    if "worker" in result:
        grp["worker"] = result["worker"]
    # to_jsonable of the run's parameters (the scenario's JSON is JSON already).
    params = {
        "run_id": run.run_id,
        "condition": run.condition,
        "mode": run.mode,
        "values": to_jsonable(dict(run.values)),
        "scenario": scenario,
    }
    final = part_path(out, run.run_id)
    # What store/runs.py write_result_file writes (provenance, parameters, layout version, the
    # tree), built in memory with the attributes' checksum, then written once.
    root = {**provenance(), "parameters": json.dumps(params, sort_keys=True)}
    tree = {LAYOUT_ATTR: LAYOUT_VERSION, "run": grp}
    digest: list[str] = []
    with new_hdf5(final, digest) as f:
        for k, v in root.items():
            set_attr(f, k, v)
        write_group(f, tree)
        # The checksum of what reads back: from the values, else from the file itself.
        set_attr(f, ATTRS_CHECKSUM, tree_attrs_sha256(root, tree) or attrs_sha256(f))
    prov = tuple((k, root[k]) for k in _PART_PROVENANCE if k in root)
    _KNOWN[os.path.abspath(final)] = (digest[0], _record_of(run, result), prov)
    return final


def known_part(out: Path, run_id: str) -> tuple[str, RunRecord, tuple[tuple[str, str], ...]]:
    """What this process knows of the part it wrote for ``run_id`` (:data:`_KNOWN`), for
    :func:`remember_part` in another process: a forked child that writes its runs' parts
    hands this back, so that its parent knows them without reading them."""
    return _KNOWN[os.path.abspath(part_path(out, run_id))]


def remember_part(
    out: Path, run_id: str, known: tuple[str, RunRecord, tuple[tuple[str, str], ...]]
) -> None:
    """Know a part another process wrote (its :func:`known_part`) as if written here: it
    still counts only while its bytes hash to the same (:func:`read_records`)."""
    _KNOWN[os.path.abspath(part_path(out, run_id))] = known


def read_records(out: Path, runs: Sequence[RunSpec]) -> dict[str, RunRecord]:
    """Records of the planned runs that have a readable part file. A part of a layout this
    code cannot read (a newer humads-pin's) is refused (InputError naming its version).

    A part counts only if every byte of it reads back and matches its checksums; a part this
    process already wrote or verified counts when its bytes hash to the same as then."""
    recs = {}
    for r in runs:
        p = part_path(out, r.run_id)
        try:
            data = p.read_bytes()
        except OSError:
            continue  # no part (or not a file): the run is not done
        sha = hashlib.sha256(data).hexdigest()
        key = os.path.abspath(p)
        known = _KNOWN.get(key)
        if known is not None and known[0] == sha and known[1].run_id == r.run_id:
            recs[r.run_id] = known[1]
            continue
        try:
            with h5py.File(io.BytesIO(data), "r") as f:  # the bytes hashed are those verified
                layout_version(f, p)
                g = f["run"]
                # A part counts only if every byte of it reads back and matches its checksums:
                # its datasets' and its attributes' (status, metrics, parameters, ...). A part
                # without the attributes' checksum (written before it existed) is run again.
                if str(f.attrs.get(ATTRS_CHECKSUM, "")) != attrs_sha256(f):
                    continue
                verify_datasets(g)
                prov = tuple((k, str(f.attrs[k])) for k in _PART_PROVENANCE if k in f.attrs)
                rec = RunRecord(
                    r.run_id,
                    str(g.attrs["status"]),
                    str(g.attrs.get("error", "")),
                    read_metrics(g),
                    float(g.attrs.get("wall_time_s", math.nan)),
                    "signals" in g,
                )
        except (OSError, KeyError):
            continue  # unreadable or damaged part: the run counts as not done (re-run)
        recs[r.run_id] = rec
        _KNOWN[key] = (sha, rec, prov)
    return recs


def rebuild_combined(
    out: Path,
    spec: SweepSpec,
    runs: Sequence[RunSpec],
    attrs: Mapping[str, Any],
    records: Mapping[str, RunRecord],
) -> Path:
    """Write ``sweep.h5`` atomically from the verified parts (``records``) of the planned runs;
    a run without a record (no part, or a damaged one) counts as pending."""
    final = out / COMBINED
    n = {"ok": 0, "failed": 0, "pending": 0}
    with new_hdf5(final) as f:
        for k, v in provenance().items():
            f.attrs[k] = v
        f.attrs[LAYOUT_ATTR] = LAYOUT_VERSION
        f.attrs["parameters"] = json.dumps(spec.describe(), sort_keys=True)
        f.attrs["spec_toml"] = spec.text
        f.attrs["spec_path"] = str(spec.path)
        f.attrs["run_ids"] = json.dumps([r.run_id for r in runs])
        for k, v in attrs.items():
            f.attrs[k] = v
        grp = f.create_group("runs")
        for r in runs:
            p = part_path(out, r.run_id)
            rec = records.get(r.run_id)
            if rec is None:
                n["pending"] += 1
                continue
            known = _KNOWN.get(os.path.abspath(p))
            try:
                if known is not None and known[1] is rec and not rec.has_signals:
                    # A part this process wrote or verified, without datasets (no dimension
                    # scales to attach again): HDF5's copy alone, its provenance remembered
                    # (a third of the time of the general path below).
                    _copy_run_group(p, grp, r.run_id)
                    g = grp[r.run_id]
                    for k, v in known[2]:
                        set_attr(g, f"computed_{k}", v)
                    n["ok" if rec.status == "ok" else "failed"] += 1
                    continue
                with h5py.File(p, "r") as src:
                    copy_group(src["run"], grp, r.run_id)
                    g = grp[r.run_id]
                    for k in _PART_PROVENANCE:
                        if k in src.attrs:
                            g.attrs[f"computed_{k}"] = src.attrs[k]
                    n["ok" if g.attrs["status"] == "ok" else "failed"] += 1
            except (OSError, KeyError):
                n["pending"] += 1
        write_group(f, {SUMMARY: sweep_summary(spec, runs, records)})
        f.attrs["n_planned"] = len(runs)
        for state, count in n.items():
            f.attrs[f"n_{state}"] = count
        f.attrs["complete"] = n["pending"] == 0
    return final


def _copy_run_group(part: Path, dest: Any, name: str) -> None:
    """HDF5's copy of a part's ``run`` group to ``dest[name]``, as ``h5py.Group.copy`` makes
    it (the same link creation properties), the part opened without h5py's file object."""
    fid = h5py.h5f.open(os.fsencode(part), h5py.h5f.ACC_RDONLY)
    try:
        h5py.h5o.copy(fid, b"run", dest.id, name.encode(), None, dlcpl)
    finally:
        fid.close()


def sweep_summary(
    spec: SweepSpec, runs: Sequence[RunSpec], records: Mapping[str, RunRecord]
) -> dict[str, Any]:
    """``sweep.h5``'s ``summary`` group (store/runs.py ``summary_tree``): one row per run with
    a part (ok or failed): run id, status, condition, mode, the varied values, every metric."""
    rows = []
    for r in runs:
        rec = records.get(r.run_id)
        if rec is None:
            continue
        rows.append(
            {
                "run": r.run_id,
                "status": rec.status,
                "condition": r.condition,
                "mode": r.mode,
                **dict(r.values),
                **rec.metrics,
                "wall_time_s": rec.wall_time_s,
            }
        )
    return summary_tree(rows, {n: f"varied: {n}" for n in spec.parameter_names})


def metric_keys(records: Mapping[str, RunRecord]) -> list[str]:
    """Every metric key found in the records, in first-seen order."""
    keys: list[str] = []
    for rec in records.values():
        keys += [k for k in rec.metrics if k not in keys]
    return keys


def write_csv(
    out: Path, spec: SweepSpec, runs: Sequence[RunSpec], records: Mapping[str, RunRecord]
) -> Path:
    """One row per planned run: id, status, condition, mode, varied values, metrics, error."""
    mkeys = metric_keys(records)
    head = [
        "run_id",
        "status",
        "condition",
        "mode",
        *spec.parameter_names,
        *mkeys,
        "wall_time_s",
        "error",
    ]
    final = out / SUMMARY_CSV
    with atomic_path(final) as tmp, open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(head)
        for r in runs:
            rec = records.get(r.run_id)
            m = rec.metrics if rec else {}
            w.writerow(
                [
                    r.run_id,
                    rec.status if rec else "pending",
                    r.condition,
                    r.mode,
                    *(v for _, v in r.values),
                    *(m.get(k, "") for k in mkeys),
                    f"{rec.wall_time_s:.3f}" if rec else "",
                    rec.error if rec else "",
                ]
            )
    return final


_MARKERS = {"tense": "o", "relaxed": "s", "hands_off": "^"}


def plotted_metrics(ok: Sequence[RunRecord]) -> tuple[list[str], list[str]]:
    """The numeric metrics worth a figure, and those left out because they do not vary: every
    run has the same value (e.g. the nominal-posture torques in a sweep of ADS parameters)."""
    keys: list[str] = []
    constant: list[str] = []
    for k in metric_keys({r.run_id: r for r in ok}):
        vals = [rec.metrics.get(k, math.nan) for rec in ok]
        if any(isinstance(v, bool) for v in vals):
            continue
        finite = {v for v in vals if math.isfinite(v)}
        # No variation: one value in every run, or no finite value at all (a mix of values
        # and NaN does vary: it shows where a metric is undefined).
        same = not finite or (len(finite) == 1 and all(math.isfinite(v) for v in vals))
        (constant if same else keys).append(k)
    return keys, constant


#: Shades of the values of the other grid parameters in a panel: lightest (smallest) .. full.
_SHADE_MIN = 0.3
#: Resolution of the sweep's plots [dots per inch]: dozens of diagnostic figures, kept quick.
_PLOT_DPI = 90
#: At most this many entries in a panel's key of shades (evenly spaced when there are more).
_SHADE_KEYS = 8


def _shade(colour: str, level: float) -> tuple[float, float, float]:
    """``colour`` mixed with white: ``level`` 1 is the colour itself, 0 is ``_SHADE_MIN`` of it."""
    from matplotlib.colors import to_rgb

    w = _SHADE_MIN + (1.0 - _SHADE_MIN) * level
    return tuple(1.0 - w * (1.0 - c) for c in to_rgb(colour))  # type: ignore[return-value]


def write_plots(
    out: Path,
    spec: SweepSpec,
    runs: Sequence[RunSpec],
    records: Mapping[str, RunRecord],
    processes: int | None = None,
    missing_only: bool = False,
) -> list[Path]:
    """One PNG per numeric metric that varies, one panel per varied parameter.

    Colour is the condition, the marker the driver mode, and the shade of a line the values
    of the other grid parameters it holds fixed (lighter: smaller; each panel has a key). Runs
    of sampled axes are drawn as points. Metrics with one value in every run are left out
    (``plotted_metrics``); ``missing_only`` draws only those not on disk. The figures are
    drawn by ``processes`` forked processes (default: one
    per core, ``core.forked``), each building its figure once and changing only data and labels
    from metric to metric: every panel has the same lines, and building a figure costs as much
    as drawing it.
    """
    if not spec.axes:
        return []
    ok = [(r, records[r.run_id]) for r in runs if r.run_id in records and records[r.run_id].ok]
    keys, _constant = plotted_metrics([rec for _, rec in ok])
    folder = out / PLOTS_DIR
    paths = [folder / f"{key}.png" for key in keys]
    if missing_only:  # the records did not change: keep the plots already drawn from them
        keys = [k for k, p in zip(keys, paths, strict=True) if not p.is_file()]
    if not keys:
        return paths
    folder.mkdir(exist_ok=True)
    pyplot()  # imported once here, inherited by the forks

    run_split(
        keys,
        lambda chunk: draw_plots(folder, spec, ok, chunk),
        processes,
        functools.partial(remove_temporaries, folder),  # what a killed drawer left
    )
    return paths


def draw_plots(
    folder: Path,
    spec: SweepSpec,
    ok: Sequence[tuple[RunSpec, RunRecord]],
    keys: Iterable[str],
    blit: bool = True,
) -> None:
    """Draw the figures of ``keys`` into ``folder`` (see ``write_plots``); ``blit=False`` draws
    each figure whole, the reference the tests hold the blitted figures to."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.image
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    points_only = any(a.sampled for a in spec.axes)
    grid_axes = [a for a in spec.axes if not a.sampled]
    n = len(spec.axes)
    has_key = len(grid_axes) > 1 or (len(grid_axes) == 1 and n > 1)
    # Sizes in inches: the title, then the legend of conditions and modes in rows of its own
    # (as many columns as fit), the panels (2.4 in high), the x labels.
    pairs = list(dict.fromkeys((r.condition, r.mode) for r, _ in ok))
    width = (5.8 if has_key else 4.6) * n
    ncols = max(1, min(len(pairs), int(width // 1.6)))
    rows = math.ceil(len(pairs) / ncols)
    title_in, row_in, panels_in, bottom_in = 0.35, 0.2, 2.4, 0.55
    height = title_in + rows * row_in + 0.2 + panels_in + bottom_in
    fig, axes = plt.subplots(1, n, figsize=(width, height), squeeze=False)
    # Per panel: (axes, [(line, records in x order)]).
    panels: list[tuple[Any, list[tuple[Any, list[RunRecord]]]]] = []
    for ax, axis in zip(axes[0], spec.axes, strict=True):
        others = [a.name for a in grid_axes if a is not axis]
        groups: dict[tuple, list[tuple[float, RunRecord]]] = {}
        for r, rec in ok:
            v = r.value_dict
            fixed = tuple(v[o] for o in others)
            # Each group is one line: a condition and mode at fixed values of the other grid
            # parameters (a sampled run is a point of its own).
            g = (r.condition, r.mode, fixed, r.run_id if points_only else "")
            groups.setdefault(g, []).append((v[axis.name], rec))
        levels = sorted({g[2] for g in groups})
        lines = []
        for g, pts in groups.items():
            pts.sort(key=lambda p: p[0])
            level = levels.index(g[2]) / (len(levels) - 1) if len(levels) > 1 else 1.0
            (ln,) = ax.plot(
                [p[0] for p in pts],
                [math.nan] * len(pts),
                marker=_MARKERS.get(g[1], "o"),
                ms=4,
                lw=0 if points_only or len(pts) == 1 else 0.9,
                color=_shade(COLOURS.get(g[0], "k"), level),
            )
            lines.append((ln, [p[1] for p in pts]))
        if axis.scale == "log":
            ax.set_xscale("log")
        ax.set_xlabel(pretty_label(axis.name))
        ax.grid(alpha=0.3)
        if others and len(levels) > 1:
            step = max(1, math.ceil(len(levels) / _SHADE_KEYS))
            shown = [*levels[::step][: _SHADE_KEYS - 1], levels[-1]]
            shown = list(dict.fromkeys(shown))
            ax.legend(
                [
                    Line2D([], [], color=_shade("0.15", levels.index(f) / (len(levels) - 1)))
                    for f in shown
                ],
                [", ".join(f"{x:g}" for x in f) for f in shown],
                title="shade: "
                + "\n".join(textwrap.fill(pretty_label(o), 22) for o in others)
                + ("" if len(shown) == len(levels) else f"\n({len(shown)} of {len(levels)})"),
                title_fontsize=6,
                fontsize=6,
                loc="upper left",
                bbox_to_anchor=(1.01, 1.0),
                frameon=False,
            )
        panels.append((ax, lines))
    # Margins in inches (a key of shades needs ~1.3 in right of its panel), as fractions.
    left_in, right_in, gap_in = 0.65, (1.35 if has_key else 0.45), (2.0 if has_key else 0.75)
    fig.legend(
        [
            Line2D([], [], color=COLOURS.get(c, "k"), marker=_MARKERS.get(m, "o"), ms=4)
            for c, m in pairs
        ],
        [f"{CONDITIONS[c].label} {m}" for c, m in pairs],
        fontsize=7,
        loc="upper left",
        bbox_to_anchor=(0.05 / width, 1.0 - title_in / height),
        ncols=ncols,
        frameon=False,
        borderaxespad=0.0,
    )
    title = fig.suptitle("", fontsize=10, x=0.1 / width, y=1.0 - 0.08 / height, ha="left", va="top")
    panel_in = (width - left_in - right_in - (n - 1) * gap_in) / n
    fig.subplots_adjust(
        left=left_in / width,
        right=1.0 - right_in / width,
        bottom=bottom_in / height,
        top=1.0 - (title_in + rows * row_in + 0.2) / height,
        wspace=gap_in / panel_in,
    )
    # Only the lines, the y axes (ticks, grid, label) and the title change from metric to
    # metric: the rest (x axes, keys, legend, spines) is drawn once and restored for each
    # figure, the standard blitting of an Agg canvas (a full draw of each figure costs twice).
    dynamic = [title, *(ax.yaxis for ax, _ in panels), *(ln for _, ls in panels for ln, _ in ls)]
    fig.set_dpi(_PLOT_DPI)
    try:
        for artist in dynamic:
            artist.set_animated(blit)
        # The x limits of the static layer: from every run's x (finite stand-in y values).
        for ax, lines in panels:
            for ln, recs in lines:
                ln.set_ydata([0.0] * len(recs))
            ax.relim()
            ax.autoscale_view()
        fig.canvas.draw()
        static = fig.canvas.copy_from_bbox(fig.bbox)  # type: ignore[attr-defined]
        for key in keys:
            fig.canvas.restore_region(static)  # type: ignore[attr-defined]
            for ax, lines in panels:
                for ln, recs in lines:
                    ln.set_ydata([rec.metrics.get(key, math.nan) for rec in recs])
                ax.set_ylabel(pretty_label(key))
                ax.relim()
                ax.autoscale_view(scalex=False)
                if blit:
                    ax.draw_artist(ax.yaxis)
                    for ln, _ in lines:
                        ax.draw_artist(ln)
            title.set_text(f"{spec.name}: {pretty_label(key)}")
            if blit:
                fig.draw_artist(title)
            else:
                fig.canvas.draw()
            with atomic_path(folder / f"{key}.png") as tmp:
                # What savefig does with the canvas it has just drawn (same bytes).
                matplotlib.image.imsave(
                    tmp,
                    np.asarray(fig.canvas.buffer_rgba()),  # type: ignore[attr-defined]
                    format="png",
                    dpi=_PLOT_DPI,
                    metadata={
                        "Software": f"Matplotlib version{matplotlib.__version__}, "
                        "https://matplotlib.org/"
                    },
                )
    finally:
        plt.close(fig)
