"""The faults of issue 20 fixed as mechanisms: each test names the mechanism it checks and
fails without it (before/after: docs/faults.md).

- parameters refused by their own key before any derived check (core/errors.check_ranges);
- a diverging run prints one line: no NumPy warnings, no NumPy reprs (experiments/run.py
  quiet_numerics, core/errors.plain);
- a write error (disk full, quota, file-size limit) is one line, exit 3, keeps what was
  finished and leaves no temporary file (core/files.atomic_path, store/hdf5.new_hdf5);
- a plug-in misbehaving as a process (exits, hangs, prints, raises KeyboardInterrupt, changes
  the scenario it was handed) fails only its run, in one line (experiments/run.run_isolated,
  core/forked.fork_each, sim/builder.build_assist);
- road geometry a car cannot drive is refused by key before any work (blocks/road.py);
- a stop during a later run keeps the finished runs (experiments/road.run_scenario);
- planned work is bounded before it is planned (scenario/sweep_spec.check_planned);
- a local Dask cluster serves no dashboard and warns about no port (experiments/sweep.py).
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import json
import math
import socket
import subprocess
import sys
import warnings
from pathlib import Path

import h5py
import pytest
from click.testing import CliRunner

from humads_pin.cli import group
from humads_pin.core.errors import InputError, SimulationError

ROOT = Path(__file__).resolve().parents[1]
#: lane_departure cut to 1 s: the shortest bundled road run.
SHORT_ROAD = "analysis_s = 1.0 #"


def _humads(tmp_path: Path, monkeypatch, *args: str) -> tuple[int, str, str]:
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(group, list(args), catch_exceptions=False)
    return res.exit_code, res.stdout, res.stderr


def _one_line(err: str) -> str:
    lines = [ln for ln in err.strip().splitlines() if ln.startswith("error: ")]
    assert len(lines) == 1 and lines[0] == err.strip().splitlines()[-1], err
    return lines[0]


def _short_road(tmp_path: Path, extra: str = "") -> Path:
    text = (ROOT / "scenarios" / "lane_departure.toml").read_text()
    p = tmp_path / "road.toml"
    p.write_text(text.replace("analysis_s = ", SHORT_ROAD) + extra)
    return p


def _leftovers(folder: Path) -> list[Path]:
    return [p for p in folder.rglob(".*.tmp-*")] if folder.exists() else []


# ------------------------------------------------------------ parameters by their key --


def test_a_yaw_inertia_out_of_range_is_refused_by_its_key(tmp_path, monkeypatch):
    # Before: "the run starts at 11.1 m/s: allowed >= 3.52e+09 m/s", naming no parameter.
    (tmp_path / "s.toml").write_text("[vehicle]\nyaw_inertia_kgm2 = 1e-6\n")
    code, _, err = _humads(tmp_path, monkeypatch, "run", "s.toml")
    line = _one_line(err)
    assert code == 2 and "vehicle" in line and "yaw_inertia_kgm2=1e-06 is invalid" in line, err


def test_every_vehicle_parameter_has_a_range_checked_by_name():
    from humads_pin.blocks.vehicle import VehicleParams

    # Every number; the model and parameter-set names are checked by their registries and the
    # tyre table by TyreParams (tests/test_single_track.py).
    names = {f.name for f in dataclasses.fields(VehicleParams)} - {"model", "params", "tyre"}
    assert set(VehicleParams.RANGES) == names
    for name, (lo, hi, _, _) in VehicleParams.RANGES.items():
        for bad in (hi * 10.0 + 1.0, lo / 10.0 if lo > 0 else None):
            if bad is None:
                continue
            with pytest.raises(InputError, match=f"^{name}=") as e:
                VehicleParams(**{name: bad})
            assert "allowed values are in" in str(e.value)
        VehicleParams(**{name: hi})  # the bounds themselves are allowed
        if lo > 0:
            VehicleParams(**{name: lo})


# ------------------------------------------------------------- numerics off the screen --


def test_a_diverging_run_is_one_line_without_numpy_warnings_or_reprs(tmp_path, monkeypatch):
    # Before: two RuntimeWarning lines with source paths, then "delta_sw=np.float64(nan)".
    from humads_pin.experiments.run import run_one
    from humads_pin.scenario.scenario import load_scenario

    sc = load_scenario(_short_road(tmp_path, "[column]\nstiffness_nm_per_rad = 1e9\n"))
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        with pytest.raises(SimulationError) as e:
            run_one(sc, "ads_only", None)
    assert not [w for w in seen if issubclass(w.category, RuntimeWarning)], seen
    assert "np.float64" not in str(e.value) and "nan" in str(e.value)
    code, _, err = _humads(tmp_path, monkeypatch, "run", "road.toml", "--condition", "ads_only")
    assert code == 3 and "np." not in _one_line(err), err


def test_a_car_braking_to_a_crawl_names_the_scenario_keys_of_its_step(default_scenario):
    """The linear car's RK4 bound in a run names the keys that set the car's step: it said
    "dt_s=0.02 is too large" of a scenario whose simulation.dt_s is 0.005 (the car steps at
    simulation.dt_s x outer_every)."""
    from humads_pin.experiments.run import run_one

    sc = default_scenario
    ref = dataclasses.replace(
        sc.reference, final_speed_mps=0.01, speed_rise_start_s=13.5, speed_rise_duration_s=0.2
    )
    timing = dataclasses.replace(sc.timing, settle_s=0.05, analysis_s=3.0)
    with pytest.raises(SimulationError) as e:
        run_one(dataclasses.replace(sc, reference=ref, timing=timing), "mc", "tense")
    line = str(e.value)
    assert "too large for RK4" in line and "simulation.dt_s x simulation.outer_every" in line


def test_numpy_reprs_in_any_error_show_plainly():
    import numpy as np

    exc = SimulationError(f"x={np.float64(1.5)!r}, y={np.int64(3)!r}, z={np.float32(math.nan)!r}")
    assert str(exc) == "x=1.5, y=3, z=nan"


# ------------------------------------------------------------------ a full disk --


_FULL_DISK_SCRIPT = """
import resource, sys
import humads_pin.store.road as road
from humads_pin.cli import main

write = road.write_runs

def limited(*args, **kwargs):
    # The limit starts once the runs are done: numba's and Matplotlib's caches stay writable.
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, hard))
    return write(*args, **kwargs)

road.write_runs = limited
import humads_pin.experiments.road as exp
exp.write_runs = limited
sys.argv = ["humads", *sys.argv[1:]]
main()
"""


def test_a_road_run_on_a_full_disk_is_one_line_and_leaves_nothing(tmp_path):
    # A real write error from the kernel: a file-size limit (RLIMIT_FSIZE, what a quota does
    # to a writer). Before: SIGXFSZ (or, on a full disk, SIGSEGV after a dozen h5py
    # tracebacks) and a temporary file left in the folder.
    _short_road(tmp_path)
    out = subprocess.run(
        [sys.executable, "-c", _FULL_DISK_SCRIPT, "run", "road.toml", "--out", "o"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 3, (out.returncode, out.stderr[-2000:])
    line = _one_line(out.stderr)
    assert "cannot write" in line and "run.h5" in line and "File too large" in line, line
    assert not _leftovers(tmp_path / "o") and not (tmp_path / "o" / "run.h5").exists()


@contextlib.contextmanager
def _disk_full_after(monkeypatch, n_ok: int):
    """Writes through core.files fail with ENOSPC after ``n_ok`` files, half-way through."""
    from humads_pin.core import files

    count = [0]
    real_open = open

    class Full:
        def __init__(self, fh):
            self.fh = fh

        def write(self, data):
            self.fh.write(bytes(data)[: len(data) // 2])
            raise OSError(errno.ENOSPC, "No space left on device")

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

    def fake_open(path, mode="r", *args, **kwargs):
        fh = real_open(path, mode, *args, **kwargs)
        if "w" in mode:
            count[0] += 1
            if count[0] > n_ok:
                return Full(fh)
        return fh

    monkeypatch.setattr(files, "open", fake_open, raising=False)
    yield count


def test_a_sweep_on_a_full_disk_keeps_its_finished_runs(tmp_path, monkeypatch):
    _short_road(tmp_path)
    (tmp_path / "spec.toml").write_text(
        'scenario = "road.toml"\nconditions = ["mc"]\nmodes = ["tense"]\n[parameters]\n'
        '"driver.steering_delay_s" = [0.1, 0.12, 0.14]\n'
    )
    with _disk_full_after(monkeypatch, 2):
        code, _, err = _humads(tmp_path, monkeypatch, "sweep", "spec.toml", "--out", "o")
    assert code == 3 and "No space left on device" in _one_line(err), err
    parts = sorted((tmp_path / "o" / "sweep.parts").glob("*.h5"))
    assert len(parts) == 2  # the two finished runs are kept, whole
    for p in parts:
        with h5py.File(p, "r") as f:
            assert f["run"].attrs["status"] == "ok"
    assert not _leftovers(tmp_path / "o")


# ------------------------------------------------------------ plug-ins as processes --

PLUGINS = """
import os, signal, time

class Exits:
    def torque(self, obs):
        os._exit(0)

class Hangs:
    def torque(self, obs):
        while True:
            time.sleep(0.01)

class Prints:
    def torque(self, obs):
        print("plug-in chatter")
        return 0.0

class Interrupts:
    def torque(self, obs):
        raise KeyboardInterrupt

class Mutates:
    def reset(self, scenario):
        scenario.modes["relaxed"] = scenario.modes["tense"]
        object.__setattr__(scenario, "name", "changed")

    def torque(self, obs):
        return 0.0

class StopsTheSecondRun:
    # Sends SIGTERM to the humads process (HUMADS_TEST_PID) during the second run.
    def reset(self, scenario):
        mark = os.environ["HUMADS_TEST_MARK"]
        self.second = os.path.exists(mark)
        open(mark, "a").close()

    def torque(self, obs):
        if self.second:
            os.kill(int(os.environ["HUMADS_TEST_PID"]), signal.SIGTERM)
            while True:
                time.sleep(0.01)
        return 0.0
"""


def _assist(tmp_path: Path, cls: str, *extra: str) -> tuple[str, ...]:
    (tmp_path / "plugins.py").write_text(PLUGINS)
    _short_road(tmp_path)
    return ("run", "road.toml", "--condition", "assisted", "--assist", f"plugins.py:{cls}", *extra)


def test_a_plug_in_that_ends_its_process_fails_its_run(tmp_path, monkeypatch):
    # Before: exit 0, no output, an empty folder.
    args = _assist(tmp_path, "Exits", "--out", "o")
    code, out, err = _humads(tmp_path, monkeypatch, *args)
    assert code == 3 and "exited with code 0 before returning a result" in _one_line(err), err
    assert out == "" and not (tmp_path / "o").exists()


def test_a_plug_in_that_never_returns_hits_the_wall_clock_limit(tmp_path, monkeypatch):
    # Before: the command hung with no sign of life.
    from humads_pin.experiments import run

    monkeypatch.setattr(run, "SIGN_OF_LIFE_EVERY_S", 0.2)
    code, _, err = _humads(
        tmp_path, monkeypatch, *_assist(tmp_path, "Hangs", "--time-limit-s", "1")
    )
    assert code == 3 and "exceeded the wall-clock limit of 1 s" in _one_line(err), err
    assert "still running after" in err  # the sign of life, on stderr


def test_a_plug_in_that_prints_leaves_the_json_intact(tmp_path, monkeypatch):
    code, out, err = _humads(tmp_path, monkeypatch, *_assist(tmp_path, "Prints", "--json"))
    assert code == 0, err
    assert json.loads(out)["runs"][0]["assist"].endswith("plugins.py:Prints")


@pytest.mark.parametrize("forked", [True, False])
def test_a_plug_in_keyboard_interrupt_is_its_failure_not_a_stop(tmp_path, monkeypatch, forked):
    # Before: "error: interrupted", exit 130, as if the user had pressed Ctrl-C.
    from humads_pin.experiments import run

    if not forked:  # the run in this process (no fork possible): the handler tells them apart
        monkeypatch.setattr(run, "can_fork", lambda: False)
    code, _, err = _humads(tmp_path, monkeypatch, *_assist(tmp_path, "Interrupts"))
    assert code == 3 and "KeyboardInterrupt" in _one_line(err) and "not a stop" in err, err


def test_a_plug_in_reset_cannot_change_the_scenario_it_was_handed(tmp_path):
    # Before: the live scenario was handed over: a relaxed run after it ran tense.
    from humads_pin.experiments.road import road_scenario
    from humads_pin.experiments.run import run_one

    _assist(tmp_path, "Mutates")
    sc = road_scenario(tmp_path / "road.toml", assist=f"{tmp_path / 'plugins.py'}:Mutates")
    relaxed = sc.modes["relaxed"]
    run_one(sc, "no_conflict", "tense")
    assert sc.modes["relaxed"] == relaxed and sc.name == "lane_departure"


def test_a_stop_during_the_second_run_keeps_the_first(tmp_path, monkeypatch):
    # Before: SIGTERM in the second run of --mode both removed the folder and the first run.
    import os

    monkeypatch.setenv("HUMADS_TEST_MARK", str(tmp_path / "mark"))
    monkeypatch.setenv("HUMADS_TEST_PID", str(os.getpid()))
    args = _assist(tmp_path, "StopsTheSecondRun", "--mode", "both", "--out", "o")
    code, _, err = _humads(tmp_path, monkeypatch, *args)
    assert code == 130, err
    with h5py.File(tmp_path / "o" / "run.h5", "r") as f:
        assert [f["runs"][k].attrs["mode"] for k in f["runs"]] == ["tense"]
    assert not _leftovers(tmp_path / "o")


# ------------------------------------------------------------------- road geometry --


@pytest.mark.parametrize(
    ("segment", "key"),
    [
        ('type = "arc"\nlength_m = 200\ncurvature_per_m = 1e300', "curvature_per_m=1e+300"),
        (
            'type = "clothoid"\nlength_m = 200\nstart_curvature_per_m = 0\n'
            "end_curvature_per_m = 10",
            "end_curvature_per_m=10",
        ),
        ('type = "straight"\nlength_m = 1e9', "length_m=1e+09"),
    ],
)
def test_a_segment_no_car_can_drive_is_refused_by_its_key(tmp_path, monkeypatch, segment, key):
    # Before: the arc was scored as the driver's failure; a clothoid to 1e6 1/m hung.
    text = f'score = "lane_departure"\n[road]\nkind = "segments"\n[[road.segments]]\n{segment}\n'
    (tmp_path / "s.toml").write_text(text)
    code, _, err = _humads(tmp_path, monkeypatch, "run", "s.toml", "--out", "o")
    line = _one_line(err)
    assert code == 2 and "road.segments[0]" in line and key in line, err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("rows", "fragment"),
    [
        ("0,0\n50,0\n100,0\n60,0.5\n20,1\n", "line 4 turns the path by 179 degrees"),
        ("0,0\n50,0\n50.000000001,0\n100,0\n", "line 4 is 1e-09 m from the point before"),
        ("0,0\n10,0\n10.5,0.5\n11,0\n20,0\n", "line 4 bends the path to a radius of 0.5 m"),
    ],
)
def test_a_csv_path_no_car_can_drive_is_refused(tmp_path, monkeypatch, rows, fragment):
    # Before: a path doubling back was scored as a divergence, close points as a pass.
    (tmp_path / "p.csv").write_text("x_m,y_m\n" + rows)
    (tmp_path / "s.toml").write_text(
        'score = "lane_departure"\n[road]\nkind = "csv"\ncsv = "p.csv"\n'
    )
    code, _, err = _humads(tmp_path, monkeypatch, "run", "s.toml")
    assert code == 2 and fragment in _one_line(err), err


@pytest.mark.parametrize(
    ("key", "value", "fragment"),
    [
        ("driver_offset_m", 8.0, "allowed |driver_offset_m| <= 6 m on this path"),
        ("start_offset_m", -7.0, "allowed |start_offset_m| <= 6 m on this path"),
        ("ads_offset_m", 1e6, "allowed |ads_offset_m| <= 50 m"),
    ],
)
def test_an_offset_beyond_the_path_radius_is_refused_by_its_key(
    tmp_path, monkeypatch, key, value, fragment
):
    text = (
        f'score = "lane_departure"\n[road]\nkind = "segments"\n{key} = {value}\n'
        '[[road.segments]]\ntype = "arc"\nlength_m = 30\ncurvature_per_m = 0.1\n'
    )
    (tmp_path / "s.toml").write_text(text)
    code, _, err = _humads(tmp_path, monkeypatch, "run", "s.toml")
    line = _one_line(err)
    assert code == 2 and f"road.{key}=" in line and fragment in line, err


# -------------------------------------------------------------- bounded planned work --


def test_a_population_is_bounded_before_it_is_planned(tmp_path, monkeypatch):
    # Before: populations had no cap (180,000 runs planned silently for 40 s). The bound is
    # lowered here so the check shows without planning a big population.
    from humads_pin.experiments import population
    from humads_pin.scenario import sweep_spec

    monkeypatch.setattr(sweep_spec, "MAX_RUNS", 10)
    spec = (ROOT / "scenarios" / "population_example.toml").read_text()
    spec = spec.replace(
        'scenario = "overtake.toml"', f'scenario = "{ROOT}/scenarios/overtake.toml"'
    )
    (tmp_path / "pop.toml").write_text(spec.replace("n = 50", "n = 6"))  # 6 x 2 = 12 runs
    sampled = []
    monkeypatch.setattr(population, "sample_drivers", lambda s: sampled.append(s) or [])
    code, _, err = _humads(tmp_path, monkeypatch, "population", "pop.toml", "--out", "o")
    assert code == 2 and "plans 12 runs; allowed: at most 10" in _one_line(err), err
    assert not sampled and not (tmp_path / "o").exists()


# ---------------------------------------------------------------------- Dask quiet --


def test_a_local_dask_cluster_serves_no_dashboard_and_warns_of_no_port(capfd):
    # Before: "Port 8787 is already in use" warnings and an HTTP server on 8787 (or the next).
    from humads_pin.experiments.sweep import dask_client

    hold = socket.socket()
    with contextlib.suppress(OSError):  # take 8787 unless something already has
        hold.bind(("", 8787))
        hold.listen()
    try:
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            with dask_client(1, None, 1) as client:
                port = client.scheduler_info()["services"].get("dashboard")
                assert client.submit(math.sqrt, 4.0).result() == 2.0
    finally:
        hold.close()
    assert port != 8787
    assert not [w for w in seen if "already in use" in str(w.message)], seen
    assert "already in use" not in capfd.readouterr().err


def test_the_docs_list_every_fault_with_its_exit_code():
    text = (ROOT / "docs" / "faults.md").read_text()
    for fragment in ("exit 3", "exit 2", "exit 130", "--time-limit-s", "WriteError"):
        assert fragment in text
