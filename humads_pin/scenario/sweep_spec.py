"""Sweep specs: which runs a parameter sweep makes, read from TOML and checked at the boundary.

A spec names a base scenario, the conditions and driver modes, and the parameters to vary by
dotted name into the :class:`~humads_pin.scenario.scenario.Scenario` tree (docs/sweeps.md)::

    scenario = "overtake.toml"            # relative to the spec file; omitted: the bundled one
    conditions = ["conflict1", "no_conflict"]
    modes = ["relaxed"]                   # omitted: every driver mode
    [parameters]
    "ads.gain_nm_per_rad" = [36.35, 72.7] # grid values
    "ads.torque_limit_nm" = { start = 2.0, stop = 8.0, num = 4 }   # grid range (scale = "log")
    "driver.steering_gain_rad_per_m" = { low = 0.5, high = 1.5 }   # sampled, needs [sample]
    [sample]
    method = "lhs"                        # or "random"
    n = 8
    seed = 0

Runs = grid product x sample points x (condition, mode). Every grid value (and each sampled
bound) is checked alone against the dataclasses' own validation, so an impossible value is a
spec error; a combination that fails only together is a failed run, recorded by the sweep.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import itertools
import json
import math
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np

from humads_pin.blocks.ads.registry import make_assist
from humads_pin.blocks.controller import DRIVER_MODES
from humads_pin.blocks.reference import load_reference_csv
from humads_pin.core.config import from_mapping, read_toml
from humads_pin.core.errors import InputError
from humads_pin.core.files import to_jsonable
from humads_pin.scenario.conditions import CONDITIONS, HANDS_OFF_MODE, plan_runs
from humads_pin.scenario.designs import morris_design, sobol_design
from humads_pin.scenario.scenario import Scenario, load_scenario

TOP_KEYS = ("name", "scenario", "conditions", "modes", "parameters", "sample")
AXIS_KEYS = ("values", "start", "stop", "num", "low", "high", "scale")
SCALES = ("linear", "log")
#: ``[sample] method``: a Latin hypercube or independent uniform points (given samples), or the
#: designs of global sensitivity (analysis/sensitivity.py): Saltelli's for Sobol' indices,
#: Morris' trajectories for elementary effects.
SAMPLE_METHODS = ("lhs", "random", "sobol", "morris")
#: The methods whose points form a design that only its own estimator can read.
DESIGN_METHODS = ("sobol", "morris")
#: Scenario fields that are labels, not parameters: never swept, left out of the run hash.
LABEL_FIELDS = ("name", "source")
#: Most runs one spec may plan (split bigger studies into several specs).
MAX_RUNS = 100_000
_LEAF_TYPES = (float, int, str, bool)


@dataclass(frozen=True)
class SampleSpec:
    """``[sample]``: how the sampled axes (``low``/``high``) are drawn."""

    #: "lhs" (Latin hypercube, scipy.stats.qmc), "random" (independent uniform), "sobol"
    #: (Saltelli's design for Sobol' indices) or "morris" (Morris' trajectories).
    method: str = "lhs"
    #: Number of points; with "sobol" the base points N (N (d + 2) points for d sampled
    #: parameters, a power of 2 keeps the sequence balanced), with "morris" the trajectories r
    #: (r (d + 1) points).
    n: int = 10
    #: Seed of the generator; the same seed gives the same points.
    seed: int = 0
    #: Grid levels of Morris' design (method "morris" only; an even number, >= 2).
    levels: int = 4

    def __post_init__(self) -> None:
        if self.method not in SAMPLE_METHODS:
            raise InputError(
                f"method={self.method!r} is invalid: allowed values are {', '.join(SAMPLE_METHODS)}"
            )
        if not 1 <= self.n <= MAX_RUNS:
            raise InputError(f"n={self.n!r} is invalid: allowed range is 1 <= n <= {MAX_RUNS}")
        if self.seed < 0:
            raise InputError(f"seed={self.seed!r} is invalid: allowed values are integers >= 0")
        if not (2 <= self.levels <= 100 and self.levels % 2 == 0):
            raise InputError(
                f"levels={self.levels!r} is invalid: allowed values are even integers 2 to 100"
            )

    def points(self, d: int) -> int:
        """Number of points this sample draws for ``d`` sampled parameters."""
        if self.method == "sobol":
            return self.n * (d + 2)
        if self.method == "morris":
            return self.n * (d + 1)
        return self.n


@dataclass(frozen=True)
class Axis:
    """One varied parameter: grid ``values``, or sampled in [``low``, ``high``]."""

    name: str
    values: tuple[Any, ...] = ()
    low: float | None = None
    high: float | None = None
    scale: str = "linear"

    @property
    def sampled(self) -> bool:
        """Whether the axis is sampled (low/high) rather than a grid."""
        return self.low is not None


@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep spec: base scenario, conditions, modes, axes, sampling."""

    path: Path
    name: str
    #: Base scenario file; None: the bundled default.
    scenario_path: Path | None
    conditions: tuple[str, ...]
    modes: tuple[str, ...]
    axes: tuple[Axis, ...]
    sample: SampleSpec | None
    #: The spec file's text, stored with the results.
    text: str = field(repr=False, default="")

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Names of the varied parameters, in column order."""
        return tuple(a.name for a in self.axes)

    def describe(self) -> dict[str, Any]:
        """JSON-able summary (stored as the sweep file's parameters)."""
        return {
            "name": self.name,
            "spec_path": str(self.path),
            "scenario_path": str(self.scenario_path) if self.scenario_path else None,
            "conditions": list(self.conditions),
            "modes": list(self.modes),
            "axes": [dataclasses.asdict(a) for a in self.axes],
            "sample": dataclasses.asdict(self.sample) if self.sample else None,
        }


@dataclass(frozen=True)
class RunSpec:
    """One planned run. ``scenario`` is None when the combination is invalid (``error``)."""

    run_id: str
    condition: str
    mode: str
    values: tuple[tuple[str, Any], ...]
    scenario: Scenario | None
    error: str = ""

    @property
    def value_dict(self) -> dict[str, Any]:
        """The run's varied values by dotted name."""
        return dict(self.values)


# ---------------------------------------------------------------------------------- checks --


def _unknown(where: str, what: str, key: str, valid: list[str], close_pool=None) -> InputError:
    pool = close_pool or valid
    close = [c for c in pool if c.startswith(key)][:1] or difflib.get_close_matches(key, pool, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return InputError(f"{where}: unknown {what} {key!r}{hint}; valid {what}s: {', '.join(valid)}")


def _check_keys(table: Mapping[str, Any], valid: tuple[str, ...], where: str) -> None:
    for key in table:
        if key not in valid:
            raise _unknown(where, "key", key, list(valid))


def _str_list(value: Any, allowed: Mapping[str, Any], where: str) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value:
        raise InputError(
            f"{where}={value!r} is invalid: allowed values are a non-empty list of "
            f"{', '.join(allowed)}"
        )
    for v in value:
        if v not in allowed:
            raise InputError(f"{where}: {v!r} is invalid: allowed values are {', '.join(allowed)}")
    if len(set(value)) != len(value):
        raise InputError(f"{where}={value!r} is invalid: a value is given twice")
    return tuple(value)


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where}={value!r} is invalid: allowed values are numbers")
    if not math.isfinite(value):
        raise InputError(f"{where}={value!r} is invalid: allowed values are finite numbers")
    return float(value)


def _leaf_value(value: Any, tp: type, where: str) -> Any:
    """Check one value against a scenario field type (float, int, str, bool)."""
    if tp is float:
        return _number(value, where)
    ok = isinstance(value, tp) and (tp is bool or not isinstance(value, bool))
    if not ok:
        names = {int: "integers", str: "strings", bool: "true/false"}
        raise InputError(f"{where}={value!r} is invalid: allowed values are {names[tp]}")
    return value


def round_value(x: float) -> float:
    """12 significant digits: generated values (and so run hashes) stable across NumPy versions."""
    return float(f"{float(x):.12g}")


# -------------------------------------------------------------------------- parameter tree --


#: Tables that accept keys the base scenario does not have yet (an assist's parameters).
OPEN_TABLES = ("ads.params",)


def _is_table(node: Any) -> bool:
    return (dataclasses.is_dataclass(node) and not isinstance(node, type)) or isinstance(node, dict)


def _children(node: Any) -> dict[str, tuple[Any, Any]]:
    """name -> (type, value) of a node of the base scenario: a dataclass's fields, or the entries
    of a table with user-chosen keys (the driver modes, an assist's parameters)."""
    if isinstance(node, dict):
        return {k: (type(v), v) for k, v in node.items()}
    hints = typing.get_type_hints(type(node))
    return {
        f.name: (hints[f.name], getattr(node, f.name))
        for f in dataclasses.fields(node)
        if f.init and not (isinstance(node, Scenario) and f.name in LABEL_FIELDS)
    }


def _leaves(node: Any, prefix: str = "") -> list[str]:
    out = []
    for name, (_, value) in _children(node).items():
        out += _leaves(value, f"{prefix}{name}.") if _is_table(value) else [prefix + name]
    return out


def _level_names(node: Any, prefix: str) -> list[str]:
    return [
        f"{prefix}{n}.*" if _is_table(value) else prefix + n
        for n, (_, value) in _children(node).items()
    ]


def _leaf_type(tp: Any, raw: Any, open_table: bool = False) -> Any:
    """The type of a leaf: its field's, or in an open table (an assist's parameters), its
    values'. A field of any other type (a tuple of road segments, say) cannot be swept."""
    if not open_table:
        return tp
    vals = raw.get("values", []) if isinstance(raw, dict) else raw
    vals = vals if isinstance(vals, list) else [vals]
    if isinstance(raw, dict) and raw.keys() & {"start", "low"}:
        return float
    kinds = {
        bool if isinstance(v, bool) else (float if isinstance(v, (int, float)) else type(v))
        for v in vals
    }
    return kinds.pop() if len(kinds) == 1 and kinds <= set(_LEAF_TYPES) else tp


def collect_parameters(
    table: Mapping[str, Any], node: Any, prefix: str, where: str, root: Any = None
) -> list[tuple[str, type, Any]]:
    """Flatten ``[parameters]`` (quoted or TOML-dotted keys) into (dotted name, type, spec),
    walking the base scenario ``node``."""
    root = node if root is None else root
    out = []
    for key, raw in table.items():
        cur: Any = node
        path = prefix
        parts = key.split(".")
        tp: Any = None
        for i, part in enumerate(parts):
            kids = _children(cur)
            if part not in kids:
                if path.rstrip(".") in OPEN_TABLES and i == len(parts) - 1:
                    tp, cur, path = None, None, path + part  # a new parameter of the assist
                    break
                given = path + ".".join(parts[i:])
                raise _unknown(
                    where,
                    "parameter",
                    given,
                    _level_names(cur, path),
                    close_pool=_leaves(root) if i == 0 and not prefix else [path + n for n in kids],
                )
            tp, value = kids[part]
            path += part
            if _is_table(value):
                cur, path = value, path + "."
            elif i < len(parts) - 1:
                raise InputError(
                    f"{where}: parameter {path!r} is a field, not a table; "
                    f"{parts[i + 1]!r} cannot follow it"
                )
            else:
                cur = None
        if cur is not None:  # a table: TOML-dotted keys, recurse
            if not isinstance(raw, dict) or raw.keys() & set(AXIS_KEYS):
                raise InputError(
                    f"{where}: {path.rstrip('.')!r} is a table, not a parameter; "
                    f"name one of {', '.join(_level_names(cur, path)) or path + 'NAME'}"
                )
            out += collect_parameters(raw, cur, path, where, root)
        else:
            leaf = _leaf_type(tp, raw, any(path.startswith(t + ".") for t in OPEN_TABLES))
            if leaf not in _LEAF_TYPES:
                raise InputError(
                    f"{where}: parameter {path!r} of type {tp} cannot be swept; "
                    "allowed: number, integer, string or boolean fields"
                )
            out.append((path, leaf, raw))
    return out


def _axis(name: str, tp: type, raw: Any, where: str, base_dir: Path) -> Axis:
    w = f"{where}: parameters.{name}"
    if isinstance(raw, list):
        raw = {"values": raw}
    if not isinstance(raw, dict):
        raise InputError(
            f"{w}={raw!r} is invalid: allowed: a list of values, a table with "
            "values, a range {start, stop, num} or sample bounds {low, high}"
        )
    _check_keys(raw, AXIS_KEYS, w)
    keys = set(raw) - {"scale"}
    scale = raw.get("scale", "linear")
    if scale not in SCALES:
        raise InputError(f"{w}.scale={scale!r} is invalid: allowed values are {', '.join(SCALES)}")
    forms = ({"values"}, {"start", "stop", "num"}, {"low", "high"})
    if keys not in forms:
        raise InputError(
            f"{w}: keys {', '.join(sorted(raw))} do not form an axis; allowed: "
            "values = [...], or start, stop, num, or low, high (with [sample])"
        )
    if keys != {"values"} and tp is not float:
        raise InputError(f"{w}: ranges and samples need a number field; give values = [...]")
    if keys == {"values"}:
        if "scale" in raw:
            raise InputError(
                f"{w}.scale is invalid with values: scale applies to ranges and samples"
            )
        vals = raw["values"]
        if not isinstance(vals, list) or not vals:
            raise InputError(f"{w}.values={vals!r} is invalid: allowed: a non-empty list")
        vals = [_leaf_value(v, tp, f"{w}[{i}]") for i, v in enumerate(vals)]
        if len(set(vals)) != len(vals):
            raise InputError(f"{w}.values={vals!r} is invalid: a value is given twice")
        if name == "reference_csv":
            vals = [_csv_path(v, base_dir, f"{w}[{i}]") for i, v in enumerate(vals)]
        return Axis(name, tuple(vals))
    if keys == {"low", "high"}:
        lo, hi = _number(raw["low"], f"{w}.low"), _number(raw["high"], f"{w}.high")
        if not lo < hi:
            raise InputError(f"{w}: low={lo!r} >= high={hi!r}; allowed: low < high")
        if scale == "log" and lo <= 0:
            raise InputError(
                f"{w}.low={lo!r} is invalid with scale = 'log': allowed values are > 0"
            )
        return Axis(name, (), lo, hi, scale)
    start, stop = _number(raw["start"], f"{w}.start"), _number(raw["stop"], f"{w}.stop")
    num = raw["num"]
    if isinstance(num, bool) or not isinstance(num, int) or not 1 <= num <= MAX_RUNS:
        raise InputError(
            f"{w}.num={num!r} is invalid: allowed values are integers 1 <= num <= {MAX_RUNS}"
        )
    if scale == "log" and min(start, stop) <= 0:
        raise InputError(f"{w}: start and stop must be > 0 with scale = 'log'")
    if num > 1 and start == stop:
        raise InputError(f"{w}: start = stop = {start!r} with num={num}; allowed: start != stop")
    gen = np.geomspace if scale == "log" else np.linspace
    return Axis(name, tuple(round_value(v) for v in gen(start, stop, num)), scale=scale)


def _csv_path(value: str, base_dir: Path, where: str) -> str:
    p = Path(value) if Path(value).is_absolute() else base_dir / value
    if not p.is_file():
        raise InputError(f"{where}: reference file {str(p)!r} not found")
    return str(p)


# ---------------------------------------------------------------------------------- loading --


def load_sweep_spec(path: str | Path) -> SweepSpec:
    """Read and check a sweep spec; every problem is one :class:`InputError` line."""
    p = Path(path)
    raw, text = read_toml(p, "sweep spec")
    where = str(p)
    _check_keys(raw, TOP_KEYS, where)
    name = raw.get("name", p.stem)
    if not isinstance(name, str) or not name.strip():
        raise InputError(f"{where}: name={name!r} is invalid: allowed values are non-empty strings")
    sc_path = None
    if "scenario" in raw:
        s = raw["scenario"]
        if not isinstance(s, str) or not s:
            raise InputError(
                f"{where}: scenario={s!r} is invalid: allowed: a scenario TOML "
                "path, relative to the spec file"
            )
        sc_path = Path(s) if Path(s).is_absolute() else p.parent / s
        if not sc_path.is_file():
            raise InputError(f"{where}: scenario={s!r}: file {str(sc_path)!r} not found")
    if "conditions" not in raw:
        raise InputError(
            f"{where}: missing required key 'conditions'; allowed: a list of "
            f"{', '.join(CONDITIONS)}"
        )
    conditions = _str_list(raw["conditions"], CONDITIONS, f"{where}: conditions")
    base = load_scenario(sc_path)
    modes = _str_list(
        raw.get("modes", [m for m in DRIVER_MODES if m in base.modes]),
        base.modes,
        f"{where}: modes",
    )
    params = raw.get("parameters", {})
    if not isinstance(params, dict):
        raise InputError(f"{where}: parameters must be a table of dotted scenario names")
    axes, seen = [], set()
    for name_, tp, spec in collect_parameters(params, base, "", f"{where}: parameters"):
        if name_ in seen:
            raise InputError(f"{where}: parameters.{name_} is given twice")
        seen.add(name_)
        axes.append(_axis(name_, tp, spec, where, p.parent))
    sample = None
    if "sample" in raw:
        if not isinstance(raw["sample"], dict):
            raise InputError(f"{where}: sample must be a table with method, n, seed")
        sample = from_mapping(SampleSpec, raw["sample"], f"{where}: sample")
    sampled = [a.name for a in axes if a.sampled]
    if sampled and sample is None:
        raise InputError(
            f"{where}: parameters {', '.join(sampled)} have low/high bounds: add a "
            "[sample] table with method ('lhs' or 'random') and n"
        )
    if sample is not None and not sampled:
        raise InputError(f"{where}: [sample] is given but no parameter has low/high bounds")
    if sample is not None and sample.method in DESIGN_METHODS and len(sampled) < 2:
        raise InputError(
            f"{where}: sample.method={sample.method!r} needs at least 2 sampled parameters "
            f"(low/high); {len(sampled)} given"
        )
    if sample is not None and sample.points(len(sampled)) > MAX_RUNS:  # before drawing them
        raise InputError(
            f"{where}: sample.n={sample.n} with method {sample.method!r} draws "
            f"{sample.points(len(sampled))} points; allowed: at most {MAX_RUNS}"
        )
    return SweepSpec(p, name, sc_path, conditions, modes, tuple(axes), sample, text)


# ------------------------------------------------------------------------------- planning --


def build_scenario(base: Scenario, values: Mapping[str, Any]) -> Scenario:
    """``base`` with dotted-name ``values`` set via dataclasses.replace (so checks fire)."""
    tree: dict[str, Any] = {}
    for dotted, v in values.items():
        node = tree
        *heads, last = dotted.split(".")
        for h in heads:
            node = node.setdefault(h, {})
        node[last] = v

    def apply(obj: Any, changes: dict[str, Any]) -> Any:
        if isinstance(obj, dict):  # a table with user-chosen keys: a new dict
            return {
                **obj,
                **{k: apply(obj[k], v) if isinstance(v, dict) else v for k, v in changes.items()},
            }
        kw = {
            k: apply(getattr(obj, k), v) if isinstance(v, dict) else v for k, v in changes.items()
        }
        return dataclasses.replace(obj, **kw)

    return apply(base, tree)


def _sha256_file(path: str) -> str:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return "unreadable"


def run_identity(
    scenario: Scenario, condition: str, mode: str, scenario_json: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The full parameter set of a run, as hashed: scenario, condition, mode and its gains.

    Args:
        scenario: The run's scenario.
        condition: The run's condition name.
        mode: The run's impedance mode name.
        scenario_json: ``to_jsonable(scenario)`` if the caller has it (read, never changed):
            a point's runs share one scenario, and converting it is most of planning's time
            (~0.4 ms a conversion, 10,000 runs plan in seconds).

    Returns:
        The plain-JSON identity :func:`canonical_hash` hashes into the run id.
    """
    if scenario_json is None:
        scenario_json = to_jsonable(scenario)
    sc = {k: v for k, v in scenario_json.items() if k not in LABEL_FIELDS}
    driver = sc.get("driver")
    if isinstance(driver, dict) and driver.get("steering") == "paper" and not driver.get("params"):
        # The default law adds nothing: runs of sweeps made before steering laws keep their ids.
        sc["driver"] = {k: v for k, v in driver.items() if k not in ("steering", "params")}
    ident = {
        "scenario": sc,
        "condition": condition,
        "mode": mode,
        "gains": scenario_json["modes"].get(mode),  # = to_jsonable(scenario.modes.get(mode))
    }
    if scenario.reference_csv:
        ident["reference_csv_sha256"] = _sha256_file(scenario.reference_csv)
    if ".py:" in scenario.ads.controller:  # a plug-in file: its code is part of the run
        ident["ads_plugin_sha256"] = _sha256_file(scenario.ads.controller.rpartition(":")[0])
    if ".py:" in scenario.driver.steering:  # a steering-law file likewise
        ident["driver_plugin_sha256"] = _sha256_file(scenario.driver.steering.rpartition(":")[0])
    return ident


def canonical_hash(obj: Any) -> str:
    """sha256 of canonical JSON (sorted keys, no spaces, no NaN)."""
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def unit_design(d: int, sample: SampleSpec) -> np.ndarray:
    """The sample's points on the unit cube, ``sample.points(d)`` rows of ``d`` coordinates:
    a Latin hypercube (scipy.stats.qmc), independent uniform points, or the sensitivity designs
    of analysis/sensitivity.py (Saltelli's, Morris'), in the order their estimators read."""
    from scipy.stats import qmc  # ~1.3 s to import: only a sampled sweep needs it

    if sample.method == "sobol":
        return sobol_design(d, sample.n, sample.seed)
    if sample.method == "morris":
        return morris_design(d, sample.n, sample.levels, sample.seed)
    rng = np.random.default_rng(sample.seed)
    if sample.method == "lhs":
        try:
            engine = qmc.LatinHypercube(d=d, rng=rng)
        except TypeError:  # scipy < 1.15
            engine = qmc.LatinHypercube(d=d, seed=rng)
        return engine.random(sample.n)
    return rng.random((sample.n, d))


def axis_value(a: Axis, u: float) -> float:
    """A sampled axis' value at unit coordinate ``u``: uniform in [low, high], or log-uniform
    with scale = 'log'; rounded (:func:`round_value`)."""
    low, high = cast(float, a.low), cast(float, a.high)  # sampled axes have bounds
    if a.scale == "log":
        lo, hi = math.log(low), math.log(high)
        return round_value(math.exp(lo + u * (hi - lo)))
    return round_value(low + u * (high - low))


def sample_points(axes: list[Axis], sample: SampleSpec | None) -> list[dict[str, float]]:
    """The sampled axes' points (:func:`unit_design` mapped by :func:`axis_value`)."""
    if not axes:
        return [{}]
    assert sample is not None
    u = unit_design(len(axes), sample)
    return [{a.name: axis_value(a, x) for a, x in zip(axes, row, strict=True)} for row in u]


def base_scenario(spec: SweepSpec) -> Scenario:
    """The spec's base scenario (the bundled default when it names none)."""
    return load_scenario(spec.scenario_path)


def check_axis_values(spec: SweepSpec, base: Scenario) -> None:
    """The base scenario must run, and each grid value or sampled bound alone must make a valid
    scenario; reference CSVs are checked for format here, for their span in each run."""
    try:
        base.reference_trace()
    except InputError as exc:
        raise InputError(f"{spec.path}: base scenario {base.source}: {exc}") from None
    for a in spec.axes:
        if a.name == "reference_csv":
            for v in a.values:
                try:
                    load_reference_csv(v, min_span_s=0.0)
                except InputError as exc:
                    raise InputError(f"{spec.path}: parameters.reference_csv: {exc}") from None
        for v in (a.low, a.high) if a.sampled else a.values:
            try:
                sc = build_scenario(base, {a.name: v})
                if a.name.startswith("ads.") and sc.ads.controller != "paper":
                    # The assist must load and take its parameters (a misspelt name, a typo in
                    # a parameter); the reference's span is a per-run matter (docs/sweeps.md).
                    make_assist(sc.ads.controller, sc.ads.params, sc.base_dir)
            except InputError as exc:
                raise InputError(f"{spec.path}: parameters.{a.name}: {exc}") from None


def check_planned(total: int, path: Any) -> None:
    """The one bound on planned work, shared by sweeps and populations: a spec that would plan
    more than MAX_RUNS runs is refused, from its counts alone, before any run is planned or
    any point sampled (planning 180,000 runs takes ~40 s and their records the memory)."""
    if total > MAX_RUNS:
        raise InputError(
            f"{path}: the spec plans {total} runs; allowed: at most {MAX_RUNS} (split it into "
            "several specs)"
        )


def plan(spec: SweepSpec, base: Scenario) -> list[RunSpec]:
    """Every run of the spec, in a stable order, deduplicated by run id."""
    check_axis_values(spec, base)
    grid = [a for a in spec.axes if not a.sampled]
    points = sample_points([a for a in spec.axes if a.sampled], spec.sample)
    pairs = plan_runs(spec.conditions, spec.modes, base.modes)
    check_planned(math.prod(len(a.values) for a in grid) * len(points) * len(pairs), spec.path)
    runs: dict[str, RunSpec] = {}
    for combo in itertools.product(*(a.values for a in grid)):
        for pt in points:
            values = {**dict(zip((a.name for a in grid), combo, strict=True)), **pt}
            ordered = tuple((a.name, values[a.name]) for a in spec.axes)
            add_point(runs, base, values, ordered, pairs)
    return list(runs.values())


#: The last base scenario converted and its JSON (held, so that its id stays its own).
_base_json: list[Any] = [None, None]


def _jsonable_from(obj: Any, ref: Any, ref_json: Any = None) -> Any:
    """``to_jsonable(obj)`` reusing the conversion of ``ref`` (a base scenario) for every part
    ``obj`` shares with it: build_scenario replaces only the varied fields' dataclasses, so a
    point's scenario shares most of them with its base, and converting whole scenarios is most
    of planning's time. Equal to ``to_jsonable(obj)`` (tested through the run ids); the result
    shares dictionaries with the base's, which nothing may change."""
    if ref_json is None:
        if _base_json[0] is not ref:
            _base_json[:] = [ref, to_jsonable(ref)]
        ref_json = _base_json[1]
    if obj is ref:
        return ref_json
    if (
        type(obj) is not type(ref)
        or not dataclasses.is_dataclass(obj)
        or isinstance(obj, type)
        or not isinstance(ref_json, dict)
    ):
        return to_jsonable(obj)
    out = {
        f.name: _jsonable_from(getattr(obj, f.name), getattr(ref, f.name), ref_json[f.name])
        for f in dataclasses.fields(obj)
    }
    tag = getattr(obj, "JSON_TYPE", None)  # as to_jsonable tags it
    return {"type": tag, **out} if tag else out


def add_point(
    runs: dict[str, RunSpec],
    base: Scenario,
    values: Mapping[str, Any],
    ordered: tuple[tuple[str, Any], ...],
    pairs: Sequence[tuple[str, str]],
) -> None:
    """Add the runs of one parameter point (``values`` by dotted name, ``ordered`` as recorded)
    for every (condition, mode) pair to ``runs`` by run id. A point that makes no valid
    scenario becomes failed runs with its one-line error."""
    try:
        sc, err = build_scenario(base, values), ""
    except InputError as exc:
        sc, err = None, f"InputError: {' '.join(str(exc).split())}"
    # One conversion per point, shared by its (condition, mode) runs (run_identity copies it).
    js = _jsonable_from(sc, base) if sc is not None else _jsonable_from(base, base)
    for c, m in pairs:
        mode = m if CONDITIONS[c].driver_on_wheel else HANDS_OFF_MODE
        ident = (
            run_identity(sc, c, mode, js)
            if sc is not None
            else {"base": run_identity(base, c, mode, js), "values": dict(values)}
        )
        rid = canonical_hash(ident)
        runs.setdefault(rid, RunSpec(rid, c, mode, ordered, sc, err))
