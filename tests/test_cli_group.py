"""The ``humads`` click group: subcommands, help, and ``humads report`` redrawing a study."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from humads_pin.plots.study import FIGURES

ROOT = Path(__file__).resolve().parents[1]


class _Res:
    def __init__(self, code: int, stdout: str, stderr: str) -> None:
        self.returncode, self.stdout, self.stderr = code, stdout, stderr


def _run(*args, module="humads_pin.cli"):
    """The command in-process (CliRunner), with a subprocess-like result."""
    from humads_pin.cli import group
    from humads_pin.cli.overtake import main as overtake

    cmd = {"humads_pin.cli": group, "humads_pin.overtake": overtake}[module]
    res = CliRunner().invoke(cmd, list(args), catch_exceptions=False)
    return _Res(res.exit_code, res.stdout, res.stderr)


def test_group_lists_subcommands():
    res = subprocess.run(  # the real program, once
        [sys.executable, "-m", "humads_pin.cli", "--help"],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert res.returncode == 0, res.stderr
    for cmd in ("validate-impedance", "overtake", "sweep", "report", "urdf"):
        assert cmd in res.stdout
    assert _run().stdout == _run("--help").stdout  # no subcommand: the same help, exit 0


@pytest.mark.parametrize(
    ("cmd", "fragments"),
    [
        ("validate-impedance", ["--mode", "--dt", "Physics step [s]", "--out", "--spec"]),
        ("overtake", ["--condition", "--mode", "--scenario", "--reference-csv", "[s]", "--out"]),
        (
            "sweep",
            ["SPEC.toml", "--workers", "--scheduler", "--save-signals", "--max-runs", "--dry-run"],
        ),
        ("report", ["OVERTAKE.h5", "--out", "--no-figures"]),
    ],
)
def test_subcommand_help(cmd, fragments):
    res = _run(cmd, "--help")
    assert res.returncode == 0, res.stderr
    text = " ".join(res.stdout.split())
    for frag in fragments:
        assert frag in text, frag


def test_report_redraws_a_study_without_simulating(tmp_path):
    # 4 s into the left lane change (it starts at 17 s of the reference) instead of the whole
    # 22 s: redrawing needs a study with signals in every figure, not the whole manoeuvre.
    short = tmp_path / "short.toml"
    short.write_text("[timing]\nsim_start_s = 17.0\nsettle_s = 0.5\nanalysis_s = 3.5\n")
    res = _run(
        "--condition",
        "no_conflict",
        "--mode",
        "relaxed",
        "--scenario",
        str(short),
        "--out",
        str(tmp_path),
        module="humads_pin.overtake",
    )
    assert res.returncode == 0, res.stderr
    table = (tmp_path / "table3.md").read_text()
    for name in [*FIGURES, "table3.md"]:
        (tmp_path / name).unlink()
    res = _run("report", str(tmp_path / "overtake.h5"))
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "table3.md").read_text() == table  # same metrics, same tables
    for name in FIGURES:
        assert (tmp_path / name).stat().st_size > 1000, name
    # Into another folder, tables only.
    res = _run("report", str(tmp_path), "--out", str(tmp_path / "again"), "--no-figures")
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "again" / "table3.md").read_text() == table


def test_report_loader_round_trip(tmp_path):
    """The loader rebuilds the scenario and metrics exactly as the study wrote them."""
    from humads_pin.experiments.study import run_study
    from humads_pin.scenario.scenario import load_scenario
    from humads_pin.store.study import load_study, write_study

    base = tmp_path / "short.toml"
    base.write_text("[timing]\nsettle_s = 0.5\nanalysis_s = 1.0\n[ads]\ntorque_limit_nm = 4.0\n")
    sc = load_scenario(base)
    runs = run_study(sc, [("conflict1", "tense"), ("ads_only", "tense")], progress=False)
    write_study(runs, tmp_path, figures=False)
    back = load_study(tmp_path / "overtake.h5")
    assert [(r.condition, r.mode) for r in back] == [(r.condition, r.mode) for r in runs]
    assert back[0].scenario == sc
    assert back[0].metrics == runs[0].metrics
    assert back[1].metrics["ads_saturated"] is runs[1].metrics["ads_saturated"]
    every = sc.simulation.log_every
    assert back[0].dt_s == pytest.approx(runs[0].dt_s * every)
    assert (back[0].signals["ads_torque"] == runs[0].signals["ads_torque"][::every]).all()


def test_a_mistyped_subcommand_gets_a_did_you_mean():
    """The group loads its subcommands lazily; an unknown one still gets one line with the
    nearest name."""
    res = _run("sceanrios")
    assert res.returncode == 2
    assert "No such command 'sceanrios'" in res.stderr and "'scenarios'" in res.stderr
