"""Driver populations (``humads population SPEC.toml``): sampled drivers on the sweep machinery.

A population spec (TOML, docs/sweeps.md "Populations") gives the share of women, per sex the
distributions of stature and body mass with their correlation, distributions of any other
scenario number (dotted name, as in a sweep) or of ``impedance_scale`` (the arm impedance of
every run mode: K_P times s and K_D times sqrt(s), so the rim stiffness scales by s at the same
damping ratio), a sample size and seed, conditions and modes::

    conditions = ["no_conflict", "conflict1"]
    modes = ["tense"]
    female_fraction = 0.5
    [sample]
    method = "lhs"        # or "random"
    n = 50
    seed = 1
    [body.male]
    stature_m = { dist = "normal", mean = 1.756, sd = 0.069, low = 1.50, high = 2.05 }
    mass_kg = { dist = "lognormal", mean = 85.5, sd = 14.2, low = 50.0, high = 150.0 }
    stature_mass_correlation = 0.5
    [body.female]
    ...
    [parameters]
    impedance_scale = { dist = "lognormal", mean = 1.0, sd = 0.3, low = 0.4, high = 2.5 }
    "driver.steering_delay_s" = { dist = "uniform", low = 0.05, high = 0.2 }

Sampling: one unit hypercube point per driver (Latin hypercube, scipy.stats.qmc, or random):
its first coordinate picks the sex, the next two give stature and mass through a Gaussian
copula with the sex's correlation, the rest one per parameter; each marginal maps its
coordinate through its inverse CDF, restricted to [low, high] when given (truncated). The runs
(drivers x conditions x modes) go through the sweep's Dask runner (resume, part files, HDF5 +
CSV); then :func:`write_population_outputs` writes the 5/50/95 percentiles of every metric per
condition and mode, a figure of the bands and the sensitivity of the metrics to the sampled
parameters (analysis/sensitivity.py).
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from humads_pin.analysis.sensitivity import EXTRA, given_sample_rows
from humads_pin.blocks.body import DE_LEVA
from humads_pin.core.config import from_mapping, quote, read_toml, unknown_key
from humads_pin.core.errors import InputError
from humads_pin.core.figures import pyplot
from humads_pin.core.files import atomic_path, remove_temporaries
from humads_pin.core.forked import run_split
from humads_pin.experiments.sweep import SCHEDULER_RE, SweepOutcome, run_planned
from humads_pin.scenario.conditions import CONDITIONS, plan_runs
from humads_pin.scenario.scenario import Scenario, default_scenario_path, load_scenario
from humads_pin.scenario.sweep_spec import (
    Axis,
    RunSpec,
    SampleSpec,
    add_point,
    build_scenario,
    check_planned,
    collect_parameters,
    round_value,
)
from humads_pin.store.hdf5 import save_figure
from humads_pin.store.manifest import remove_manifest, write_manifest
from humads_pin.store.outdir import output_folder
from humads_pin.store.sensitivity import write_sensitivity_csv
from humads_pin.store.sweep import PARTS_DIR, PLOTS_DIR, part_path, pretty_label, read_records

TOP_KEYS = (
    "name",
    "scenario",
    "conditions",
    "modes",
    "female_fraction",
    "sample",
    "body",
    "parameters",
)
#: The population parameter that scales every run mode's arm impedance (module docstring).
IMPEDANCE_SCALE = "impedance_scale"
#: Sampled columns every population has, in this order (then its parameters).
BODY_COLUMNS = ("body.sex", "body.stature_m", "body.mass_kg")
#: Sampling methods of a population (given samples: its indices are those of given samples).
POPULATION_METHODS = ("lhs", "random")
#: Most drivers one spec may sample.
MAX_DRIVERS = 20_000
PERCENTILES = (5.0, 50.0, 95.0)
BANDS_FIGURE = "population_bands.png"
PERCENTILES_CSV = "population_percentiles.csv"
SENSITIVITY_CSV = "population_sensitivity.csv"
SUMMARY_MD = "population.md"
#: Metrics drawn in the bands figure and ranked in population.md (Table III rows + force).
HEADLINE_METRICS = (
    "peak_lateral_error_m",
    "peak_right_hand_force_n",
    "peak_driver_torque_nm",
    "right_shoulder_actuation_effort_nms",
    "right_shoulder_control_stress_nm",
    "right_shoulder_control_load_nms",
    "right_elbow_actuation_effort_nms",
    "right_elbow_control_load_nms",
)


# ----------------------------------------------------------------------- distributions --


def _frozen_normal(d: Distribution) -> Any:
    from scipy.stats import norm  # ~1.3 s to import: not at start-up

    return norm(loc=d.mean, scale=d.sd)


def _frozen_lognormal(d: Distribution) -> Any:
    # mean and sd of the variable itself: s^2 = ln(1 + (sd/mean)^2), median = mean / sqrt(1+cv^2)
    from scipy.stats import lognorm  # ~1.3 s to import: not at start-up

    assert d.mean is not None and d.sd is not None
    s2 = math.log1p((d.sd / d.mean) ** 2)
    return lognorm(s=math.sqrt(s2), scale=d.mean * math.exp(-0.5 * s2))


def _frozen_uniform(d: Distribution) -> Any:
    from scipy.stats import uniform  # ~1.3 s to import: not at start-up

    assert d.low is not None and d.high is not None
    return uniform(loc=d.low, scale=d.high - d.low)


#: ``dist`` -> (frozen scipy distribution of a Distribution, keys it needs). "truncnormal" is
#: the normal with low and high required; every distribution is truncated by low/high if given.
DISTRIBUTIONS: dict[str, tuple[Callable[[Distribution], Any], tuple[str, ...]]] = {
    "normal": (_frozen_normal, ("mean", "sd")),
    "truncnormal": (_frozen_normal, ("mean", "sd", "low", "high")),
    "lognormal": (_frozen_lognormal, ("mean", "sd")),
    "uniform": (_frozen_uniform, ("low", "high")),
}


@dataclass(frozen=True)
class Distribution:
    """One sampled quantity: ``dist`` (a key of DISTRIBUTIONS), its parameters in the
    quantity's own unit, and optional truncation bounds ``low``/``high``."""

    dist: str = "normal"
    mean: float | None = None
    sd: float | None = None
    low: float | None = None
    high: float | None = None

    def __post_init__(self) -> None:
        if self.dist not in DISTRIBUTIONS:
            raise InputError(
                f"dist={quote(self.dist)} is invalid: allowed values are {', '.join(DISTRIBUTIONS)}"
            )
        for key in DISTRIBUTIONS[self.dist][1]:
            if getattr(self, key) is None:
                raise InputError(f"dist={self.dist!r} needs {key}")
        for key in ("mean", "sd", "low", "high"):
            v = getattr(self, key, None)
            if v is not None and not math.isfinite(v):
                raise InputError(f"{key}={v!r} is invalid: allowed values are finite numbers")
        if self.sd is not None and not self.sd > 0:
            raise InputError(f"sd={self.sd!r} is invalid: allowed values are > 0")
        if self.dist == "lognormal" and not (self.mean is not None and self.mean > 0):
            raise InputError(f"mean={self.mean!r} is invalid for a lognormal: allowed: > 0")
        if self.low is not None and self.high is not None and not self.low < self.high:
            raise InputError(f"low={self.low!r} >= high={self.high!r}; allowed: low < high")
        lo, hi = self._cdf_bounds()
        if not hi - lo > 1e-9:
            raise InputError(f"[{self.low}, {self.high}] holds no probability of this {self.dist}")

    def _frozen(self) -> Any:
        return DISTRIBUTIONS[self.dist][0](self)

    def _cdf_bounds(self) -> tuple[float, float]:
        f = self._frozen()
        lo = float(f.cdf(self.low)) if self.low is not None else 0.0
        hi = float(f.cdf(self.high)) if self.high is not None else 1.0
        return lo, hi

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Inverse CDF of the (truncated) distribution at unit coordinates ``u``."""
        lo, hi = self._cdf_bounds()
        x = self._frozen().ppf(lo + np.asarray(u, dtype=float) * (hi - lo))
        if self.low is not None or self.high is not None:  # rounding at the bounds
            lo_x = -np.inf if self.low is None else self.low
            x = np.clip(x, lo_x, np.inf if self.high is None else self.high)
        return x


def _distribution(raw: Any, where: str) -> Distribution:
    if not isinstance(raw, dict):
        raise InputError(
            f"{where}={quote(raw)} is invalid: allowed: a table {{dist = "
            f"{' | '.join(repr(k) for k in DISTRIBUTIONS)}, mean, sd, low, high}}"
        )
    return from_mapping(Distribution, raw, where)


@dataclass(frozen=True)
class SexBody:
    """``[body.male]`` / ``[body.female]``: stature [m] and mass [kg] and their correlation."""

    stature_m: Distribution
    mass_kg: Distribution
    #: Pearson correlation of the Gaussian copula between stature and mass [-].
    stature_mass_correlation: float = 0.0

    def __post_init__(self) -> None:
        if not -0.99 <= self.stature_mass_correlation <= 0.99:
            raise InputError(
                f"stature_mass_correlation={self.stature_mass_correlation!r} is invalid: "
                "allowed range is [-0.99, 0.99]"
            )


# ---------------------------------------------------------------------------------- spec --


@dataclass(frozen=True)
class PopulationSpec:
    """A checked population spec (module docstring); quacks like a SweepSpec for the store."""

    path: Path
    name: str
    scenario_path: Path | None
    conditions: tuple[str, ...]
    modes: tuple[str, ...]
    female_fraction: float
    bodies: dict[str, SexBody]
    #: Dotted scenario name (or IMPEDANCE_SCALE) -> its distribution, in spec order.
    parameters: dict[str, Distribution]
    sample: SampleSpec
    text: str = field(repr=False, default="")

    @property
    def columns(self) -> tuple[str, ...]:
        """The sampled columns of each driver."""
        return (*BODY_COLUMNS, *self.parameters)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Names of the varied parameters, in column order."""
        return ("driver", *self.columns)

    @property
    def axes(self) -> tuple[Axis, ...]:
        """The sampled parameters as sweep axes."""
        return tuple(Axis(n) for n in self.parameter_names)

    def describe(self) -> dict[str, Any]:
        """JSON-able summary of the spec (stored in the result file)."""
        return {
            "name": self.name,
            "kind": "population",
            "spec_path": str(self.path),
            "scenario_path": str(self.scenario_path) if self.scenario_path else None,
            "conditions": list(self.conditions),
            "modes": list(self.modes),
            "female_fraction": self.female_fraction,
            "bodies": {k: dataclasses.asdict(v) for k, v in self.bodies.items()},
            "parameters": {k: dataclasses.asdict(v) for k, v in self.parameters.items()},
            "sample": dataclasses.asdict(self.sample),
        }


def _str_list(value: Any, allowed: Sequence[str], where: str) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value or any(v not in allowed for v in value):
        raise InputError(
            f"{where}={quote(value)} is invalid: allowed: a non-empty list of {', '.join(allowed)}"
        )
    if len(set(value)) != len(value):
        raise InputError(f"{where}={quote(value)} is invalid: a value is given twice")
    return tuple(value)


def load_population_spec(path: str | Path) -> PopulationSpec:
    """Read and check a population spec; every problem is one :class:`InputError` line."""
    p = Path(path)
    raw, text = read_toml(p, "population spec")
    where = str(p)
    for key in raw:
        if key not in TOP_KEYS:
            raise unknown_key(where, key, TOP_KEYS)
    name = raw.get("name", p.stem)
    if not isinstance(name, str) or not name.strip():
        raise InputError(f"{where}: name={quote(name)} is invalid: allowed: a non-empty string")
    sc_path = None
    if "scenario" in raw:
        s = raw["scenario"]
        if not isinstance(s, str) or not s:
            raise InputError(f"{where}: scenario={quote(s)} is invalid: allowed: a TOML path")
        sc_path = Path(s) if Path(s).is_absolute() else p.parent / s
        if not sc_path.is_file():
            raise InputError(f"{where}: scenario={s!r}: file {str(sc_path)!r} not found")
    if "conditions" not in raw:
        raise InputError(f"{where}: missing required key 'conditions'")
    conditions = _str_list(raw["conditions"], list(CONDITIONS), f"{where}: conditions")
    base = load_scenario(sc_path)
    modes = _str_list(raw.get("modes", ["tense", "relaxed"]), list(base.modes), f"{where}: modes")
    ff = raw.get("female_fraction", 0.5)
    if isinstance(ff, bool) or not isinstance(ff, (int, float)) or not 0.0 <= ff <= 1.0:
        raise InputError(
            f"{where}: female_fraction={quote(ff)} is invalid: allowed range is [0, 1]"
        )
    if "sample" not in raw or not isinstance(raw["sample"], dict):
        raise InputError(f"{where}: missing [sample] table (method {POPULATION_METHODS}, n, seed)")
    sample = from_mapping(SampleSpec, raw["sample"], f"{where}: sample")
    if sample.method not in POPULATION_METHODS:
        raise InputError(
            f"{where}: sample.method={sample.method!r} is invalid for a population: allowed "
            f"values are {', '.join(POPULATION_METHODS)} (drivers are drawn from their "
            "distributions; the sensitivity designs are for sweeps)"
        )
    if sample.n > MAX_DRIVERS:
        raise InputError(f"{where}: sample.n={sample.n} is invalid: allowed: <= {MAX_DRIVERS}")
    bodies_raw = raw.get("body", {})
    if not isinstance(bodies_raw, dict):
        raise InputError(f"{where}: body must be tables [body.male] and [body.female]")
    bodies = {}
    for sex in DE_LEVA:
        w = f"{where}: body.{sex}"
        need = (sex == "female" and ff > 0) or (sex == "male" and ff < 1)
        if sex not in bodies_raw:
            if need:
                raise InputError(f"{w}: missing table (stature_m, mass_kg distributions)")
            continue
        t = dict(bodies_raw[sex]) if isinstance(bodies_raw[sex], dict) else None
        if t is None:
            raise InputError(f"{w} must be a table")
        for key in t:
            if key not in ("stature_m", "mass_kg", "stature_mass_correlation"):
                raise unknown_key(w, key, ("stature_m", "mass_kg", "stature_mass_correlation"))
        for key in ("stature_m", "mass_kg"):
            if key not in t:
                raise InputError(f"{w}: missing {key}")
            t[key] = _distribution(t[key], f"{w}.{key}")
        rho = t.get("stature_mass_correlation", 0.0)
        if isinstance(rho, bool) or not isinstance(rho, (int, float)):
            raise InputError(f"{w}.stature_mass_correlation={quote(rho)} is invalid: a number")
        try:
            bodies[sex] = SexBody(t["stature_m"], t["mass_kg"], float(rho))
        except InputError as exc:
            raise InputError(f"{w}: {exc}") from None
    for sex in bodies_raw:
        if sex not in DE_LEVA:
            raise InputError(f"{where}: body.{sex} is invalid: allowed: {', '.join(DE_LEVA)}")
    params_raw = raw.get("parameters", {})
    if not isinstance(params_raw, dict):
        raise InputError(f"{where}: parameters must be a table of distributions")
    params: dict[str, Distribution] = {}
    scen = {k: v for k, v in params_raw.items() if k != IMPEDANCE_SCALE}
    if IMPEDANCE_SCALE in params_raw:
        params[IMPEDANCE_SCALE] = _distribution(
            params_raw[IMPEDANCE_SCALE], f"{where}: parameters.{IMPEDANCE_SCALE}"
        )
    for dotted, tp, spec in collect_parameters(scen, base, "", f"{where}: parameters"):
        if tp is not float or dotted.startswith("body."):
            raise InputError(
                f"{where}: parameters.{dotted} cannot be sampled here: allowed: number fields "
                "of the scenario other than body.* (the [body.SEX] tables sample those)"
            )
        params[dotted] = _distribution(spec, f"{where}: parameters.{dotted}")
    spec_ = PopulationSpec(
        p, name, sc_path, conditions, modes, float(ff), bodies, params, sample, text
    )
    _check_bounds(spec_, base)
    return spec_


def _check_bounds(spec: PopulationSpec, base: Scenario) -> None:
    """Each truncation bound alone must make a valid scenario (as a sweep's sampled bounds)."""
    for sex, b in spec.bodies.items():
        for key, d in (("stature_m", b.stature_m), ("mass_kg", b.mass_kg)):
            for v in (d.low, d.high):
                if v is None:
                    continue
                try:
                    build_scenario(base, {f"body.{key}": v, "body.sex": sex})
                except InputError as exc:
                    raise InputError(f"{spec.path}: body.{sex}.{key}: {exc}") from None
    for name, d in spec.parameters.items():
        if name == IMPEDANCE_SCALE:
            if d.low is not None and d.low <= 0:
                raise InputError(f"{spec.path}: parameters.{name}.low must be > 0")
            continue
        for v in (d.low, d.high):
            if v is not None:
                try:
                    build_scenario(base, {name: v})
                except InputError as exc:
                    raise InputError(f"{spec.path}: parameters.{name}: {exc}") from None


# ------------------------------------------------------------------------------ sampling --


def _unit_points(d: int, sample: SampleSpec) -> np.ndarray:
    from scipy.stats import qmc  # ~1.3 s to import: not at start-up

    rng = np.random.default_rng(sample.seed)
    if sample.method == "lhs":
        try:
            engine = qmc.LatinHypercube(d=d, rng=rng)
        except TypeError:  # scipy < 1.15
            engine = qmc.LatinHypercube(d=d, seed=rng)
        return engine.random(sample.n)
    return rng.random((sample.n, d))


def sample_drivers(spec: PopulationSpec) -> list[dict[str, Any]]:
    """The sampled drivers: one dict per driver of :attr:`PopulationSpec.columns` values."""
    from scipy.stats import norm  # ~1.3 s to import: not at start-up

    u = _unit_points(3 + len(spec.parameters), spec.sample)
    n = len(u)
    # Open unit interval for the normal scores of the copula; every column at once.
    eps = 1e-12
    z1 = norm.ppf(np.clip(u[:, 1], eps, 1 - eps))
    z2 = norm.ppf(np.clip(u[:, 2], eps, 1 - eps))
    female = u[:, 0] < spec.female_fraction
    stature, mass = np.zeros(n), np.zeros(n)
    for sex, rows in (("female", female), ("male", ~female)):
        if not rows.any():
            continue
        b = spec.bodies[sex]
        rho = b.stature_mass_correlation
        zm = rho * z1[rows] + math.sqrt(1.0 - rho * rho) * z2[rows]
        stature[rows] = b.stature_m.ppf(norm.cdf(z1[rows]))
        mass[rows] = b.mass_kg.ppf(norm.cdf(zm))
    params = {name: d.ppf(u[:, 3 + i]) for i, (name, d) in enumerate(spec.parameters.items())}
    drivers = []
    for k in range(n):
        drv: dict[str, Any] = {
            "body.sex": "female" if female[k] else "male",
            "body.stature_m": round_value(float(stature[k])),
            "body.mass_kg": round_value(float(mass[k])),
        }
        for name, x in params.items():
            drv[name] = round_value(float(x[k]))
        drivers.append(drv)
    return drivers


def scenario_values(
    driver: Mapping[str, Any], base: Scenario, modes: Sequence[str]
) -> dict[str, Any]:
    """Dotted scenario values of one driver (``impedance_scale`` becomes the modes' gains)."""
    vals = {k: v for k, v in driver.items() if k != IMPEDANCE_SCALE}
    if IMPEDANCE_SCALE in driver:
        s = float(driver[IMPEDANCE_SCALE])
        if not s > 0.0:  # a failed run of this driver (bound the distribution: low > 0)
            raise InputError(
                f"{IMPEDANCE_SCALE}={s!r} is invalid: allowed values are > 0 (give the "
                "distribution low > 0)"
            )
        for m in modes:
            g = base.modes[m]
            vals[f"modes.{m}.kp_per_s2"] = round_value(g.kp_per_s2 * s)
            vals[f"modes.{m}.kd_per_s"] = round_value(g.kd_per_s * math.sqrt(s))
    return vals


def plan_population(spec: PopulationSpec, base: Scenario) -> list[RunSpec]:
    """Every run: drivers x (condition, mode) pairs, ids by the sweep's run hash."""
    pairs = plan_runs(spec.conditions, spec.modes, base.modes)
    check_planned(spec.sample.n * len(pairs), spec.path)  # before any driver is sampled
    runs: dict[str, RunSpec] = {}
    for i, drv in enumerate(sample_drivers(spec)):
        ordered = (("driver", i), *((c, drv[c]) for c in spec.columns))
        add_point(runs, base, scenario_values(drv, base, spec.modes), ordered, pairs)
    return list(runs.values())


# ------------------------------------------------------------------------------- outputs --


def _groups(runs: Sequence[RunSpec], records: Mapping[str, Any]) -> dict[tuple[str, str], list]:
    out: dict[tuple[str, str], list] = {}
    for r in runs:
        rec = records.get(r.run_id)
        if rec is not None and rec.ok:
            out.setdefault((r.condition, r.mode), []).append((r, rec))
    return out


def _numeric(v: Any) -> float:
    if isinstance(v, bool):
        return float(v)
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def percentile_table(runs: Sequence[RunSpec], records: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Rows (condition, mode, metric, n, p5, p50, p95) over the finished runs of each group."""
    rows = []
    for (c, m), items in _groups(runs, records).items():
        keys = sorted({k for _, rec in items for k in rec.metrics})
        for k in keys:
            x = np.array([_numeric(rec.metrics.get(k)) for _, rec in items])
            x = x[np.isfinite(x)]
            if x.size == 0:
                continue
            p = np.percentile(x, PERCENTILES)
            rows.append(
                {"condition": c, "mode": m, "metric": k, "n": int(x.size)}
                | {f"p{q:g}": float(v) for q, v in zip(PERCENTILES, p, strict=True)}
            )
    return rows


def sensitivity_table(
    spec: PopulationSpec, runs: Sequence[RunSpec], records: Mapping[str, Any]
) -> list[dict[str, Any]]:
    """Sensitivity of each metric to each sampled column, per condition and mode
    (analysis/sensitivity.py ``given_sample_rows``): Spearman's rho and SALib's delta and S1
    for the numeric columns, the correlation ratio eta^2, the point-biserial r and the
    female - male difference for the sex (a category: no rank correlation)."""
    rows = []
    for (c, m), items in _groups(runs, records).items():
        if len(items) < 4:
            continue
        points = [r.value_dict for r, _ in items]
        outputs = [rec.metrics for _, rec in items]
        # SALib's S1 for the headline metrics only (0.3 s each); rho and the sex's effect
        # for every metric.
        got = given_sample_rows(
            points,
            outputs,
            spec.columns,
            {"body.sex": "male"},
            seed=spec.sample.seed,
            indexed=HEADLINE_METRICS,
        )
        rows += [{"condition": c, "mode": m} | row for row in got]
    return rows


def _strength(row: Mapping[str, Any]) -> float:
    """The correlation a row ranks by: |rho|, or |r_pb| for a category (both in [0, 1])."""
    v = row.get("r_pb") if row.get("kind") == "categorical" else row.get("rho")
    return abs(v) if isinstance(v, float) and math.isfinite(v) else -1.0


def _signed(row: Mapping[str, Any]) -> str:
    if row.get("kind") == "categorical":
        return f"r_pb {row['r_pb']:+.2f}, eta2 {row['eta2']:.2f}"
    s1 = row.get("S1", math.nan)
    return f"rho {row['rho']:+.2f}" + (f", S1 {s1:.2f}" if math.isfinite(s1) else "")


def _write_csv(path: Path, rows: list[dict[str, Any]], head: Sequence[str]) -> Path:
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(head))
        w.writeheader()
        for row in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
    return path


def _label(c: str, m: str) -> str:
    return f"{CONDITIONS[c].label}\n{m}"


def bands_figure(pct: list[dict[str, Any]]) -> Any:
    """5-95 % bands and medians of the headline metrics, one panel each, per condition/mode."""
    plt = pyplot()
    keys = [k for k in HEADLINE_METRICS if any(r["metric"] == k for r in pct)]
    ncol = 4
    nrow = max(1, math.ceil(len(keys) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.4 * nrow), squeeze=False)
    for ax, key in zip(axes.flat, keys, strict=False):
        rows = [r for r in pct if r["metric"] == key]
        xs = np.arange(len(rows))
        med = np.array([r["p50"] for r in rows])
        lo = med - np.array([r["p5"] for r in rows])
        hi = np.array([r["p95"] for r in rows]) - med
        ax.errorbar(xs, med, yerr=[lo, hi], fmt="o", capsize=6, lw=2, label="median, 5-95 %")
        ax.set_xticks(xs, [_label(r["condition"], r["mode"]) for r in rows], fontsize=8)
        ax.set_xlim(-0.5, len(rows) - 0.5)
        if min(r["p5"] for r in rows) >= 0:  # a magnitude: its axis starts at zero
            ax.set_ylim(bottom=0.0)
        ax.set_title(pretty_label(key), fontsize=9)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(keys) :]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=8)
    n = max((r["n"] for r in pct), default=0)
    fig.suptitle(f"Driver population: 5th, 50th and 95th percentiles ({n} drivers per group)")
    fig.tight_layout()
    return fig


def summary_markdown(
    spec: PopulationSpec, pct: list[dict[str, Any]], sens: list[dict[str, Any]]
) -> str:
    """population.md: percentile bands of the headline metrics and the strongest dependence."""
    lines = [
        f"# Driver population `{spec.name}`",
        "",
        f"{spec.sample.n} drivers ({spec.sample.method}, seed {spec.sample.seed}), "
        f"{spec.female_fraction:.0%} women; sampled: {', '.join(spec.columns)}.",
        "",
        "## Percentiles (5 / 50 / 95) per condition and mode",
        "",
        "| condition | mode | metric | n | p5 | p50 | p95 |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in pct:
        if r["metric"] in HEADLINE_METRICS:
            lines.append(
                f"| {CONDITIONS[r['condition']].label} | {r['mode']} | {r['metric']} | {r['n']} "
                f"| {r['p5']:.4g} | {r['p50']:.4g} | {r['p95']:.4g} |"
            )
    lines += [
        "",
        "## What the workload depends on most",
        "",
        "Largest |Spearman's rho| first; the sex, a category, by its point-biserial r (female "
        "= 1) and its correlation ratio eta2 (its first-order index); S1: SALib's first-order "
        f"index from the same drivers (delta method; with the `{EXTRA}` extra).",
        "",
        "| condition | mode | metric | parameter | index | next |",
        "|---|---|---|---|---|---|",
    ]
    by: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in sens:
        if r["metric"] in HEADLINE_METRICS and _strength(r) >= 0:
            by.setdefault((r["condition"], r["mode"], r["metric"]), []).append(r)
    for (c, m, k), rs in by.items():
        rs = sorted(rs, key=lambda r: -_strength(r))
        nxt = f"{rs[1]['parameter']} ({_signed(rs[1])})" if len(rs) > 1 else "-"
        lines.append(
            f"| {CONDITIONS[c].label} | {m} | {k} | {rs[0]['parameter']} ({_signed(rs[0])}) "
            f"| {nxt} |"
        )
    lines += ["", f"All metrics: `{PERCENTILES_CSV}`, `{SENSITIVITY_CSV}`; runs: `sweep.csv`."]
    return "\n".join(lines) + "\n"


def write_population_outputs(
    out: Path, spec: PopulationSpec, runs: Sequence[RunSpec], records: Mapping[str, Any]
) -> list[Path]:
    """Percentiles CSV, sensitivity CSV, population.md and the bands figure.

    The figure (Matplotlib's import, the drawing: ~1.5 s) and the tables (SALib's import, the
    sensitivity: ~1 s) are made side by side, in this process and a forked child
    (``core.forked.run_split``; serially where forking is unsafe): the cores are idle once
    the runs are done. Each writes its own files atomically."""
    pct = percentile_table(runs, records)
    pct_csv = _write_csv(
        out / PERCENTILES_CSV,
        pct,
        ("condition", "mode", "metric", "n", *(f"p{q:g}" for q in PERCENTILES)),
    )

    def tables() -> None:
        sens = sensitivity_table(spec, runs, records)
        write_sensitivity_csv(out / SENSITIVITY_CSV, sens)
        with atomic_path(out / SUMMARY_MD) as tmp:
            tmp.write_text(summary_markdown(spec, pct, sens))

    def figure() -> None:
        import matplotlib.pyplot as plt

        fig = bands_figure(pct)
        save_figure(fig, out / BANDS_FIGURE)
        plt.close(fig)

    jobs = {"tables": tables, **({"figure": figure} if pct else {})}

    def work(names: Iterable[str]) -> None:
        for name in names:
            jobs[name]()

    run_split(
        list(jobs),
        work,
        processes=len(jobs),
        cleanup=functools.partial(remove_temporaries, out),  # what a killed child left
    )
    files = [pct_csv, out / SENSITIVITY_CSV, out / SUMMARY_MD]
    return files + ([out / BANDS_FIGURE] if pct else [])


def run_population(
    spec_path: str | Path,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    max_runs: int | None = None,
    progress: bool = True,
) -> SweepOutcome:
    """Run (or resume) the population of ``spec_path`` into ``out`` on the sweep's runner.

    Returns the sweep's :class:`~humads_pin.experiments.sweep.SweepOutcome` with the population
    files added (written only when every planned run was attempted).
    """
    t0 = time.perf_counter()
    if scheduler is not None and not SCHEDULER_RE.match(scheduler):
        raise InputError(f"--scheduler {quote(scheduler)} is invalid: allowed: tcp://HOST:PORT")
    if workers is not None and scheduler is not None:
        raise InputError("--workers and --scheduler exclude each other: give one")
    spec = load_population_spec(spec_path)
    base = load_scenario(spec.scenario_path)
    runs = plan_population(spec, base)
    with output_folder(out, tmp_dirs=(PARTS_DIR, PLOTS_DIR)) as out_dir:
        (out_dir / PARTS_DIR).mkdir(exist_ok=True)
        # Whatever follows may change the folder: no manifest vouches for it until the end.
        remove_manifest(out_dir)
        res = run_planned(
            spec, base, runs, out_dir, workers, scheduler, False, False, max_runs, progress, t0,
            batch=True,
        )  # fmt: skip
        files = res.files
        if max_runs is None or res.n_not_ok == 0:
            records = read_records(out_dir, runs)
            files = (*files, *write_population_outputs(out_dir, spec, runs, records))
            if res.n_not_ok == 0:  # finished: what a resume with nothing to do may trust
                write_manifest(
                    out_dir,
                    spec.path,
                    _plan_inputs(spec, base),
                    [(r.run_id, part_path(out_dir, r.run_id), records[r.run_id].status)
                     for r in runs],
                    files,
                )  # fmt: skip
        return dataclasses.replace(res, files=tuple(files), wall_time_s=time.perf_counter() - t0)


def _plan_inputs(spec: PopulationSpec, base: Scenario) -> list[Path]:
    """The files a population's plan is made from: its spec, its scenario TOML and the
    reference trace that scenario names (store/manifest.py)."""
    files = [spec.path, spec.scenario_path or default_scenario_path()]
    if base.reference_csv:
        files.append(Path(base.reference_csv))
    return files
