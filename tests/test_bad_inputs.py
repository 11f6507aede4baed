"""Bad input at every entry point: exit code 2, one line on stderr naming the problem, no
traceback, and no output file left behind.

Each case: the files to write, the command, and the exact fragment its error line must contain.
The commands run in-process through click's CliRunner (the same one-line mapping as the
programs, cli.common.HumadsCommand); test_exit_codes_as_programs checks a few as subprocesses.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

ROOT = Path(__file__).resolve().parents[1]
OK_CSV = "time_s,speed_mps,lateral_m\n" + "".join(f"{t},11.1,0.0\n" for t in range(0, 41))

SWEEP = ["humads_pin.sweep", "spec.toml"]
GROUP_SWEEP = ["humads_pin.cli", "sweep", "spec.toml"]
OVERTAKE = ["humads_pin.overtake", "--condition", "mc", "--mode", "relaxed"]
C = 'conditions = ["mc"]\nmodes = ["relaxed"]\n'
VALIDATE = ["humads_pin.validate_impedance", "--mode", "relaxed", "--spec", "v.toml"]
REFS = (
    "[reference.relaxed]\ninertia_kgm2 = 0.12\ndamping_nms_per_rad = 1.0\n"
    "stiffness_nm_per_rad = 8.0\n"
)
P = C + "[parameters]\n"

CASES = [
    # --- sweep specs -------------------------------------------------------------------------
    ("spec-not-found", {}, SWEEP, "sweep spec 'spec.toml' not found"),
    (
        "spec-not-toml",
        {"spec.toml": 'conditions = ["mc"\n'},
        SWEEP,
        "sweep spec 'spec.toml' is not valid TOML",
    ),
    (
        "spec-unknown-key",
        {"spec.toml": 'conditon = ["mc"]\n'},
        SWEEP,
        "spec.toml: unknown key 'conditon' (did you mean 'conditions'?); valid keys: name, "
        "scenario, conditions, modes, parameters, sample",
    ),
    (
        "spec-missing-conditions",
        {"spec.toml": 'modes = ["relaxed"]\n'},
        SWEEP,
        "spec.toml: missing required key 'conditions'",
    ),
    (
        "spec-unknown-condition",
        {"spec.toml": 'conditions = ["conflict3"]\n'},
        GROUP_SWEEP,
        "spec.toml: conditions: 'conflict3' is invalid: allowed values are mc, no_conflict",
    ),
    (
        "spec-unknown-mode",
        {"spec.toml": C.replace("relaxed", "sleepy")},
        SWEEP,
        "spec.toml: modes: 'sleepy' is invalid: allowed values are tense, relaxed",
    ),
    (
        "spec-unknown-parameter",
        {"spec.toml": P + '"ads.gain" = [1.0]\n'},
        SWEEP,
        "unknown parameter 'ads.gain' (did you mean 'ads.gain_nm_per_rad'?); valid parameters: "
        "ads.gain_nm_per_rad, ads.torque_limit_nm, ads.conflict2_reasoning.*",
    ),
    (
        "spec-unknown-top-parameter",
        {"spec.toml": P + "gain_nm_per_rad = [1.0]\n"},
        SWEEP,
        "unknown parameter 'gain_nm_per_rad' (did you mean 'ads.gain_nm_per_rad'?); valid "
        "parameters: timing.*, simulation.*",
    ),
    (
        "spec-table-not-parameter",
        {"spec.toml": P + "ads = [1.0]\n"},
        SWEEP,
        "'ads' is a table, not a parameter; name one of ads.gain_nm_per_rad",
    ),
    (
        "spec-unknown-axis-key",
        {"spec.toml": P + '"ads.gain_nm_per_rad" = {start = 1.0, stop = 2.0, nm = 3}\n'},
        SWEEP,
        "parameters.ads.gain_nm_per_rad: unknown key 'nm' (did you mean 'num'?)",
    ),
    (
        "spec-wrong-type",
        {"spec.toml": P + '"ads.gain_nm_per_rad" = ["high"]\n'},
        SWEEP,
        "parameters.ads.gain_nm_per_rad[0]='high' is invalid: allowed values are numbers",
    ),
    (
        "spec-nan",
        {"spec.toml": P + '"ads.gain_nm_per_rad" = [1.0, nan]\n'},
        SWEEP,
        "parameters.ads.gain_nm_per_rad[1]=nan is invalid: allowed values are finite numbers",
    ),
    (
        "spec-inf-range",
        {"spec.toml": P + '"ads.gain_nm_per_rad" = {start = 1.0, stop = inf, num = 3}\n'},
        SWEEP,
        "parameters.ads.gain_nm_per_rad.stop=inf is invalid: allowed values are finite numbers",
    ),
    (
        "spec-num-zero",
        {"spec.toml": P + '"ads.gain_nm_per_rad" = {start = 1.0, stop = 2.0, num = 0}\n'},
        SWEEP,
        "parameters.ads.gain_nm_per_rad.num=0 is invalid: allowed values are integers",
    ),
    (
        "spec-negative-torque-limit",
        {"spec.toml": P + '"ads.torque_limit_nm" = [5.0, -1.0]\n'},
        SWEEP,
        "parameters.ads.torque_limit_nm: ads.torque_limit_nm=-1.0 is invalid: allowed "
        "values are finite and >= 0",
    ),
    (
        "spec-negative-mass",
        {"spec.toml": P + '"vehicle.mass_kg" = {start = -100.0, stop = 1000.0, num = 3}\n'},
        SWEEP,
        "parameters.vehicle.mass_kg: mass_kg=-100.0 is invalid",
    ),
    (
        "spec-dt-too-large",
        {"spec.toml": P + '"simulation.dt_s" = [0.002, 0.5]\n'},
        SWEEP,
        "parameters.simulation.dt_s: dt=0.5 s is invalid: allowed range is 0 < dt <=",
    ),
    (
        "spec-integer-field",
        {"spec.toml": P + '"simulation.log_every" = [1.5]\n'},
        SWEEP,
        "parameters.simulation.log_every[0]=1.5 is invalid: allowed values are integers",
    ),
    (
        "spec-low-above-high",
        {"spec.toml": P + '"ads.gain_nm_per_rad" = {low = 2.0, high = 1.0}\n[sample]\nn = 3\n'},
        SWEEP,
        "parameters.ads.gain_nm_per_rad: low=2.0 >= high=1.0; allowed: low < high",
    ),
    (
        "spec-sample-missing",
        {"spec.toml": P + '"ads.gain_nm_per_rad" = {low = 1.0, high = 2.0}\n'},
        SWEEP,
        "have low/high bounds: add a [sample] table",
    ),
    (
        "spec-sample-method",
        {
            "spec.toml": P + '"ads.gain_nm_per_rad" = {low = 1.0, high = 2.0}\n'
            '[sample]\nmethod = "sobl"\n'
        },
        SWEEP,
        "sample: method='sobl' is invalid: allowed values are lhs, random, sobol, morris",
    ),
    (
        "spec-sample-sobol-one-parameter",
        {
            "spec.toml": P + '"ads.gain_nm_per_rad" = {low = 1.0, high = 2.0}\n'
            '[sample]\nmethod = "sobol"\n'
        },
        SWEEP,
        "sample.method='sobol' needs at least 2 sampled parameters (low/high); 1 given",
    ),
    (
        "spec-base-scenario-missing",
        {"spec.toml": 'scenario = "nope.toml"\n' + C},
        SWEEP,
        "spec.toml: scenario='nope.toml': file 'nope.toml' not found",
    ),
    (
        "spec-base-scenario-bad",
        {"spec.toml": 'scenario = "s.toml"\n' + C, "s.toml": "[grip]\nstiffnes_n_per_m = 1.0\n"},
        SWEEP,
        "unknown key 'stiffnes_n_per_m' (did you mean 'stiffness_n_per_m'?)",
    ),
    (
        "spec-reference-csv-bad",
        {"spec.toml": P + 'reference_csv = ["r.csv"]\n', "r.csv": "time_s,speed_mps\n0,11\n1,11\n"},
        SWEEP,
        "missing column(s) lateral_m",
    ),
    # --- options -----------------------------------------------------------------------------
    (
        "opt-workers-zero",
        {"spec.toml": C},
        [*SWEEP, "--workers", "0"],
        "Invalid value for '--workers': 0 is not in the range x>=1",
    ),
    (
        "opt-scheduler-format",
        {"spec.toml": C},
        [*SWEEP, "--scheduler", "localhost:8786"],
        "--scheduler 'localhost:8786' is invalid: allowed: tcp://HOST:PORT",
    ),
    (
        "opt-scheduler-unreachable",
        {"spec.toml": C},
        [*SWEEP, "--scheduler", "tcp://127.0.0.1:9"],
        "--scheduler 'tcp://127.0.0.1:9': cannot connect",
    ),
    (
        "opt-out-empty",
        {},
        [*OVERTAKE, "--out", ""],
        "Invalid value for '--out': '' is invalid",
    ),
    (
        "opt-scheduler-empty",
        {"spec.toml": C},
        [*SWEEP, "--scheduler", ""],
        "--scheduler '' is invalid: allowed: tcp://HOST:PORT",
    ),
    (
        "opt-sweep-parts-is-a-file",
        {"spec.toml": C, "out/sweep.parts": "a file"},
        SWEEP,
        "sweep.parts is not a folder",
    ),
    (
        "opt-report-not-hdf5",
        {"x.h5": "not hdf5"},
        ["humads_pin.cli", "report", "x.h5"],
        "study file 'x.h5' is not a readable HDF5 file",
    ),
    # --- impedance validation specs ----------------------------------------------------------
    (
        "vspec-negative-inertia",
        {
            "v.toml": "[reference.relaxed]\ninertia_kgm2 = -0.1\ndamping_nms_per_rad = 1.0\n"
            "stiffness_nm_per_rad = 8.0\n"
        },
        VALIDATE,
        "v.toml.reference.relaxed: inertia_kgm2=-0.1 is invalid: allowed values are finite and > 0",
    ),
    (
        "vspec-string-duration",
        {"v.toml": REFS + '[disturbance]\nrandom_duration_s = "long"\n'},
        VALIDATE,
        "v.toml.disturbance.random_duration_s='long' is invalid: allowed values are numbers",
    ),
    (
        "vspec-negative-duration",
        {"v.toml": REFS + "[disturbance]\npulse_record_s = -4.0\n"},
        VALIDATE,
        "pulse_record_s=-4.0 is invalid: allowed values are finite and > 0",
    ),
    (
        "vspec-unknown-key",
        {"v.toml": REFS + "[disturbance]\npulse_torque = 2.0\n"},
        VALIDATE,
        "unknown key 'pulse_torque' (did you mean 'pulse_torque_nm'?)",
    ),
    (
        "vspec-unknown-mode",
        {"v.toml": REFS.replace("relaxed", "relaxd")},
        VALIDATE,
        "v.toml.reference: unknown driver mode 'relaxd' (did you mean 'relaxed'?)",
    ),
    (
        "vspec-band-above-nyquist",
        {"v.toml": REFS + "[disturbance]\nrandom_band_hz = [0.1, 600.0]\n"},
        VALIDATE,
        "random_band_hz[1]=600.0 is invalid: allowed values are < the Nyquist frequency",
    ),
    (
        "vspec-not-utf8",
        {"v.toml": b"\xff\xfe"},
        VALIDATE,
        "validation spec 'v.toml' is not UTF-8 text",
    ),
    # --- scenario files ----------------------------------------------------------------------
    (
        "scenario-unknown-key",
        {"s.toml": "[driver]\nsteering_gain = 1.0\n"},
        [*OVERTAKE, "--scenario", "s.toml"],
        "s.toml.driver: unknown key 'steering_gain' (did you mean 'steering_gain_rad_per_m'?)",
    ),
    (
        "scenario-steering-model",
        {"s.toml": '[steering]\nmodel = "esp"\n'},
        [*OVERTAKE, "--scenario", "s.toml"],
        "steering.model='esp' is invalid (did you mean 'eps'?): allowed: paper, eps",
    ),
    (
        "scenario-steering-key",
        {"s.toml": '[steering]\nmodel = "eps"\nboost_gain = 2.0\n'},
        [*OVERTAKE, "--scenario", "s.toml"],
        "s.toml.steering: unknown key 'boost_gain'",
    ),
    # A tyre that is not a table: refused by its key (was a TypeError while merging the
    # parameter set's tyre table with the scenario's).
    (
        "scenario-tyre-not-a-table",
        {"s.toml": '[vehicle]\nmodel = "single_track"\nparams = "bmw_320i"\ntyre = 5\n'},
        [*OVERTAKE, "--scenario", "s.toml"],
        "s.toml.vehicle.tyre must be a table of TyreParams fields",
    ),
    # An absurd steering parameter: refused by its key (1e12 N of rack friction was run and
    # scored).
    (
        "scenario-steering-out-of-range",
        {"s.toml": '[steering]\nmodel = "eps"\nrack_friction_n = 1e12\n'},
        [*OVERTAKE, "--scenario", "s.toml"],
        "steering.rack_friction_n=1e+12 is invalid: allowed values are in [0, 2000] N",
    ),
    # An absurd tyre coefficient: refused by its key (mu = 1e9 was run and scored).
    (
        "scenario-tyre-out-of-range",
        {"s.toml": '[vehicle]\nmodel = "single_track"\n[vehicle.tyre]\np_dy1 = 1e9\n'},
        [*OVERTAKE, "--scenario", "s.toml"],
        "s.toml.vehicle.tyre: p_dy1=1e+09 is invalid: allowed values are in [0.05, 3]",
    ),
    (
        "scenario-negative-mass",
        {"s.toml": "[vehicle]\nmass_kg = -1500.0\n"},
        [*OVERTAKE, "--scenario", "s.toml"],
        "mass_kg=-1500.0 is invalid",
    ),
    (
        "scenario-nan",
        {"s.toml": "[ads]\ngain_nm_per_rad = nan\n"},
        [*OVERTAKE, "--scenario", "s.toml"],
        "s.toml.ads.gain_nm_per_rad=nan is invalid: allowed values are finite numbers",
    ),
    (
        "scenario-dt-too-large",
        {"s.toml": "[simulation]\ndt_s = 0.5\n"},
        ["humads_pin.cli", "overtake", "--scenario", "s.toml"],
        "dt=0.5 s is invalid: allowed range is 0 < dt <=",
    ),
    # Within the solver's generic bound but beyond this model's grip stability bound (8.1 ms).
    (
        "scenario-dt-unstable",
        {"s.toml": "[simulation]\ndt_s = 0.012\nouter_every = 1\n"},
        [*OVERTAKE, "--scenario", "s.toml"],
        "s.toml: simulation.dt_s: dt=0.012 s is invalid: allowed range is 0 < dt <= 0.00805",
    ),
    (
        "scenario-not-utf8",
        {"s.toml": b"[vehicle]\nmass_kg = 1500.0 # \xe9t\xe9\n"},
        [*OVERTAKE, "--scenario", "s.toml"],
        "scenario file 's.toml' is not UTF-8 text (byte 29)",
    ),
    (
        "scenario-dt-tiny-memory",
        {"s.toml": "[simulation]\ndt_s = 1e-9\nouter_every = 1\n"},
        [*OVERTAKE, "--scenario", "s.toml"],
        "simulation.dt_s=1e-09 s is invalid for this study: 2.2e+10 steps x 1 run(s) would need",
    ),
    (
        "scenario-sample-period-tiny",
        {"s.toml": "[reference]\nsample_period_s = 1e-12\n"},
        [*OVERTAKE, "--scenario", "s.toml"],
        "reference.sample_period_s=1e-12 is invalid: 4e+13 samples",
    ),
    (
        "scenario-huge-lane-offset",
        {"s.toml": "[reference]\nlane_offset_m = 1e30\n"},
        [*OVERTAKE, "--scenario", "s.toml"],
        "reference.lane_offset_m=1e+30 is implausible: allowed |lane_offset_m| <= 28",
    ),
    (
        "scenario-long-value-capped",
        {"s.toml": '[simulation]\ngrip_scheme = "' + "x" * 100000 + '"\n'},
        [*OVERTAKE, "--scenario", "s.toml"],
        "grip_scheme=",
    ),
    # --- reference CSVs ----------------------------------------------------------------------
    (
        "csv-missing-column",
        {"r.csv": "time_s,speed_mps\n0,11\n40,11\n"},
        [*OVERTAKE, "--reference-csv", "r.csv"],
        "reference file r.csv: missing column(s) lateral_m",
    ),
    (
        "csv-time-not-increasing",
        {"r.csv": "time_s,speed_mps,lateral_m\n0,11,0\n20,11,0\n10,11,0\n40,11,0\n"},
        [*OVERTAKE, "--reference-csv", "r.csv"],
        "reference file r.csv: line 4 time_s=10.0 is not after 20.0",
    ),
    (
        "csv-too-short",
        {"r.csv": "time_s,speed_mps,lateral_m\n0,11,0\n10,11,0\n"},
        [*OVERTAKE, "--reference-csv", "r.csv"],
        "reference file r.csv: time span 10 s is shorter than the required",
    ),
    (
        "csv-huge-speed",
        {"r.csv": OK_CSV.replace("\n5,11.1", "\n5,1e200")},
        [*OVERTAKE, "--reference-csv", "r.csv"],
        "reference file r.csv: line 7 column speed_mps: 1e+200 is implausible",
    ),
    (
        "csv-huge-lateral",
        {"r.csv": OK_CSV.replace("\n5,11.1,0.0", "\n5,11.1,-1e9")},
        [*OVERTAKE, "--reference-csv", "r.csv"],
        "reference file r.csv: line 7 column lateral_m: -1e+09 is implausible",
    ),
    (
        "csv-not-a-number",
        {"r.csv": OK_CSV.replace("\n5,11.1", "\n5,fast")},
        [*OVERTAKE, "--reference-csv", "r.csv"],
        "reference file r.csv: line 7 column speed_mps: 'fast' is not a finite number",
    ),
    (
        "population-spec-missing",
        {},
        ["humads_pin.cli", "population", "nope.toml"],
        "population spec 'nope.toml' not found",
    ),
    (
        "population-body-bound",
        {
            "p.toml": 'conditions = ["mc"]\n[sample]\nn = 3\n'
            '[body.male]\nstature_m = { dist = "normal", mean = 1.7, sd = 0.1, high = 2.5 }\n'
            'mass_kg = { dist = "normal", mean = 70, sd = 10 }\n'
            '[body.female]\nstature_m = { dist = "normal", mean = 1.6, sd = 0.1 }\n'
            'mass_kg = { dist = "normal", mean = 60, sd = 10 }\n'
        },
        ["humads_pin.cli", "population", "p.toml"],
        "body.male.stature_m: body.stature_m=2.5 is invalid: allowed range is [1.4, 2.1] m",
    ),
    (
        # Ran until the first outer step, then failed with a bare AssertionError (exit 3).
        "scenario-cabin-loads-on-the-single-track-car",
        {
            "s.toml": '[vehicle]\nparams = "bmw_320i"\nmodel = "single_track"\n'
            "[cabin]\ninertial_loads = true\n"
        },
        ["humads_pin.cli", "run", "s.toml", "--condition", "mc"],
        "cabin.inertial_loads=true is invalid with vehicle.model='single_track': allowed: "
        "vehicle.model='linear' or cabin.inertial_loads=false",
    ),
    (
        # Every run failed, and was recorded as failed, the population's tables written.
        "population-cabin-loads-on-the-single-track-car",
        {
            "s.toml": '[vehicle]\nparams = "bmw_320i"\nmodel = "single_track"\n'
            "[cabin]\ninertial_loads = true\n",
            "p.toml": 'scenario = "s.toml"\nconditions = ["mc"]\n[sample]\nn = 2\n'
            '[body.male]\nstature_m = { dist = "normal", mean = 1.7, sd = 0.1 }\n'
            'mass_kg = { dist = "normal", mean = 70, sd = 10 }\n'
            '[body.female]\nstature_m = { dist = "normal", mean = 1.6, sd = 0.1 }\n'
            'mass_kg = { dist = "normal", mean = 60, sd = 10 }\n',
        },
        ["humads_pin.cli", "population", "p.toml"],
        "s.toml: cabin.inertial_loads=true is invalid with vehicle.model='single_track'",
    ),
    (
        "scenario-body-sex",
        {"s.toml": '[body]\nsex = "other"\n'},
        [*OVERTAKE, "--scenario", "s.toml"],
        "body.sex='other' is invalid: allowed values are male, female",
    ),
]


def _command(module: str):
    from humads_pin.cli import group
    from humads_pin.cli.overtake import main as overtake
    from humads_pin.cli.sweep import main as sweep
    from humads_pin.cli.validate_impedance import main as validate

    return {
        "humads_pin.cli": group,
        "humads_pin.overtake": overtake,
        "humads_pin.sweep": sweep,
        "humads_pin.validate_impedance": validate,
    }[module]


def _write(tmp_path: Path, files: dict) -> None:
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        if isinstance(text, bytes):
            (tmp_path / name).write_bytes(text)
        else:
            (tmp_path / name).write_text(text)


def _tree(d: Path) -> list[str]:
    return sorted(str(p.relative_to(d)) for p in d.rglob("*"))


def invoke(tmp_path: Path, monkeypatch, args: list[str]):
    """Run ``python -m args[0] args[1:]`` in-process in ``tmp_path``; (exit code, stderr)."""
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(_command(args[0]), args[1:], catch_exceptions=False)
    return res.exit_code, res.stderr


@pytest.mark.parametrize(
    ("files", "args", "fragment"), [c[1:] for c in CASES], ids=[c[0] for c in CASES]
)
def test_bad_input(tmp_path, monkeypatch, files, args, fragment):
    _write(tmp_path, files)
    before = _tree(tmp_path)
    code, err = invoke(
        tmp_path, monkeypatch, [*args, *([] if "--out" in args else ["--out", "out"])]
    )
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert fragment in lines[0], lines[0]
    assert len(lines[0]) < 700  # long values are cut (io.config.quote / MAX_LINE)
    assert _tree(tmp_path) == before  # nothing written


@pytest.mark.parametrize(
    ("files", "args", "code"),
    [
        ({"s.toml": "[vehicle]\nmass_kg = -1.0\n"}, [*OVERTAKE, "--scenario", "s.toml"], 2),
        (
            {"s.toml": "[ads]\ngain_nm_per_rad = 1e9\ntorque_limit_nm = 1e9\n"},
            ["humads_pin.overtake", "--condition", "ads_only", "--scenario", "s.toml"],
            3,
        ),
    ],
    ids=["bad-input", "hands-off-divergence"],
)
def test_exit_codes_as_programs(tmp_path, files, args, code):
    """As a real program: the exit code, one line, no traceback, no output folder."""
    _write(tmp_path, files)
    res = subprocess.run(
        [sys.executable, "-m", *args, "--out", "out"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    lines = res.stderr.strip().splitlines()
    assert res.returncode == code, res.stderr
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    assert not (tmp_path / "out").exists()
    if code == 3:
        assert "arm-wheel dynamics diverged" in lines[0]
