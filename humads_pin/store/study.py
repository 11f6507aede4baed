"""The overtaking study on disk: :func:`write_study` writes ``overtake.h5`` (and the report),
:func:`load_study` reads it back, so ``humads report`` redraws figures and tables without
simulating again.

The signals in the file are every ``log_every``-th physics step, so a loaded
:class:`~humads_pin.closed_loop.RunResult` has ``dt_s`` = physics dt x log_every (the spacing of
its signals); its metrics are the stored ones, computed at the full physics rate.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from humads_pin.analysis.metrics import TABLE3_ROWS
from humads_pin.core.config import from_mapping, quote, shorten
from humads_pin.core.errors import InputError
from humads_pin.scenario.conditions import CONDITIONS
from humads_pin.scenario.scenario import Scenario
from humads_pin.sim.result import SIGNALS, RunResult
from humads_pin.store.hdf5 import Signal, file_sha256, verify_datasets, write_hdf5

STUDY_FILE = "overtake.h5"


def _attr(g, key: str, path: Path):
    try:
        return g.attrs[key]
    except KeyError:
        raise InputError(
            f"{path}: {g.name} has no attribute {key!r}; expected a file written by humads overtake"
        ) from None


def load_study(path: str | Path) -> list[RunResult]:
    """RunResults (signals, metrics, scenario) of every run in an overtake.h5."""
    import h5py

    p = Path(path)
    if p.is_dir():
        p = p / STUDY_FILE
    if not p.is_file():
        raise InputError(
            f"study file {str(p)!r} not found; expected an overtake.h5 written "
            "by humads overtake --out DIR"
        )
    try:
        f = h5py.File(p, "r")
    except OSError:
        raise InputError(f"study file {str(p)!r} is not a readable HDF5 file") from None
    try:
        with f:
            if "runs" not in f or not len(f["runs"]):
                raise InputError(
                    f"{p}: no 'runs' group with runs; expected a file written by humads overtake"
                )
            try:
                params = json.loads(_attr(f, "parameters", p))
                raw = {k: v for k, v in params["scenario"].items() if k != "source"}
            except (json.JSONDecodeError, KeyError, TypeError, AttributeError):
                raise InputError(f"{p}: attribute 'parameters' holds no scenario") from None
            scenario = from_mapping(Scenario, raw, f"{p} [parameters.scenario]")
            runs = []
            for name, g in f["runs"].items():
                try:
                    runs.append(_load_run(g, name, scenario, p))
                except InputError:
                    raise
                except (OSError, ValueError, TypeError, KeyError, AttributeError) as exc:
                    # Damaged bytes (h5py raises OSError), a wrong attribute type or JSON.
                    raise InputError(
                        f"{p}: run {name!r} cannot be read ({type(exc).__name__}: "
                        f"{shorten(' '.join(str(exc).split()))}); expected a file written by "
                        "humads overtake"
                    ) from None
    except InputError:
        raise
    except (RuntimeError, OSError, KeyError, ValueError, TypeError) as exc:
        # h5py on damaged structure (RuntimeError "object visitation failed", OSError).
        raise InputError(
            f"study file {quote(str(p))} cannot be read ({type(exc).__name__}: "
            f"{shorten(' '.join(str(exc).split()))}); expected an undamaged overtake.h5"
        ) from None
    order = list(params.get("runs", []))
    runs.sort(
        key=lambda r: (
            order.index([r.condition, r.mode]) if [r.condition, r.mode] in order else len(order)
        )
    )
    return runs


#: Metrics the report needs in every run (the peak table, Table III, Fig. 13).
REPORT_METRICS = (
    "peak_lateral_error_m",
    "peak_ads_torque_nm",
    "ads_saturated",
    "peak_driver_torque_nm",
    "peak_right_hand_force_n",
    *(row[0] for row in TABLE3_ROWS),
)


def _load_run(g, name: str, scenario: Scenario, p: Path) -> RunResult:
    """One run group, every signal read in full and checked against closed_loop.SIGNALS."""
    cond, mode = str(_attr(g, "condition", p)), str(_attr(g, "mode", p))
    if cond not in CONDITIONS:
        raise InputError(f"{p}: run {name!r} has unknown condition {quote(cond)}")
    if "signals" not in g or "metrics" not in g:
        raise InputError(f"{p}: run {name!r} has no signals or metrics group")
    missing = [k for k in SIGNALS if k not in g["signals"]]
    if missing:
        raise InputError(
            f"{p}: run {name!r} lacks signal(s) {', '.join(missing)}; expected a file written "
            "by humads overtake"
        )
    verify_datasets(g["signals"])  # damaged bytes: OSError, reported by load_study
    signals = {k: np.asarray(ds[()]) for k, ds in g["signals"].items()}
    n = len(signals["time"])
    for k, v in signals.items():
        if v.dtype.kind not in "fiu" or v.ndim < 1 or len(v) != n:
            raise InputError(
                f"{p}: run {name!r} signal {k!r} is not a numeric series of {n} samples "
                f"(dtype {v.dtype}, shape {v.shape})"
            )
    # Booleans are stored as integers, every other metric as a float.
    metrics = {
        k: (bool(v) if isinstance(v, np.integer) else float(v))
        for k, v in g["metrics"].attrs.items()
    }
    missing = [k for k in REPORT_METRICS if k not in metrics]
    if missing:
        raise InputError(f"{p}: run {name!r} lacks metric(s) {', '.join(missing)}")
    every = int(_attr(g, "log_every", p))
    dt = float(_attr(g, "dt_s", p))
    if not (math.isfinite(dt) and dt > 0 and every >= 1):
        raise InputError(f"{p}: run {name!r} has dt_s={dt!r}, log_every={every!r}; allowed: > 0")
    names = tuple(json.loads(_attr(g, "joint_names", p)))
    nominal = np.asarray(json.loads(_attr(g, "nominal_joint_torque_nm", p)), dtype=float)
    if len(names) != len(nominal) or "r_shoulder_flexion" not in names:
        raise InputError(f"{p}: run {name!r} has inconsistent joint_names / nominal torques")
    return RunResult(
        cond,
        mode,
        scenario,
        names,
        nominal,
        signals,
        dt * every,
        sim_time_s=float(g.attrs.get("sim_time_s", math.nan)),
        wall_time_s=float(g.attrs.get("wall_time_s", math.nan)),
        metrics=metrics,
        hands_on=CONDITIONS[cond].driver_on_wheel,
    )


def run_key(r: RunResult) -> str:
    """A run's group name in a result file: ``condition__mode``."""
    return f"{r.condition}__{r.mode}"


def run_group(r: RunResult, every: int) -> dict[str, Any]:
    """The part of a run's HDF5 group every result file shares: its signals (every
    ``every``-th step, with units), metrics (booleans as 0/1), condition, mode, dt and
    decimation."""
    return {
        "signals": {
            k: Signal(v[::every], SIGNALS[k][0], SIGNALS[k][1]) for k, v in r.signals.items()
        },
        "metrics": {
            k: (float(v) if not isinstance(v, bool) else int(v)) for k, v in r.metrics.items()
        },
        "condition": r.condition,
        "mode": r.mode,
        "dt_s": r.dt_s,
        "log_every": every,
    }


def write_study(
    results: Sequence[RunResult], out: Path, figures: bool = True, complete: bool = True
) -> list[Path]:
    """HDF5 with every run's signals and metrics, the figures, and the tables as Markdown.

    The HDF5 file comes first, so a failure while plotting never loses the computed runs.
    ``complete=False`` marks a file written after an interruption (root attribute).
    """
    from humads_pin.analysis.report import write_report

    sc = results[0].scenario
    every = sc.simulation.log_every
    tree: dict = {"runs": {}, "complete": int(complete), "n_runs": len(results)}
    for r in results:
        tree["runs"][run_key(r)] = {
            **run_group(r, every),
            "joint_names": list(r.joint_names),
            "nominal_joint_torque_nm": [float(x) for x in r.nominal_joint_torque_nm],
            "sim_time_s": r.sim_time_s,
            "wall_time_s": r.wall_time_s,
        }
    params = {
        "scenario": sc,
        "gains": dict(sc.modes),
        "runs": [[r.condition, r.mode] for r in results],
    }
    if sc.reference_csv:  # provenance: which bytes the reference came from
        params["reference_csv_sha256"] = file_sha256(sc.reference_csv)
    written = [write_hdf5(out / STUDY_FILE, tree, params)]
    if complete:
        written += write_report(list(results), out, figures=figures)
    return written
