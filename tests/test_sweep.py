"""Parameter sweeps: spec planning, a 2-worker Dask cluster, failures, resume, Ctrl-C."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from humads_pin.core.errors import InputError
from humads_pin.scenario.sweep_spec import (
    canonical_hash,
    load_sweep_spec,
    plan,
    run_identity,
    sample_points,
)

ROOT = Path(__file__).resolve().parents[1]
#: A short run: 1.5 s simulated at 2 ms.
SHORT_BASE = "[timing]\nsettle_s = 0.5\nanalysis_s = 1.0\n[simulation]\ndt_s = 0.002\n"


def _spec(tmp_path: Path, body: str, base: str = SHORT_BASE, name: str = "spec.toml") -> Path:
    (tmp_path / "base.toml").write_text(base)
    p = tmp_path / name
    p.write_text('scenario = "base.toml"\n' + body)
    return p


def _plan(path: Path):
    from humads_pin.scenario.sweep_spec import base_scenario

    spec = load_sweep_spec(path)
    return spec, plan(spec, base_scenario(spec))


# ------------------------------------------------------------------ planning (no cluster) --


def test_grid_product_ids_and_hands_off(tmp_path):
    p = _spec(
        tmp_path,
        'conditions = ["no_conflict", "ads_only"]\nmodes = ["tense", "relaxed"]\n'
        "[parameters]\n"
        "ads.gain_nm_per_rad = [36.0, 72.7]\n"  # TOML-dotted key, same as quoted
        '"ads.torque_limit_nm" = { start = 2.0, stop = 8.0, num = 4 }\n',
    )
    spec, runs = _plan(p)
    assert spec.parameter_names == ("ads.gain_nm_per_rad", "ads.torque_limit_nm")
    # 2 x 4 points x (no_conflict tense, relaxed + ads_only once)
    assert len(runs) == 8 * 3
    assert {r.mode for r in runs if r.condition == "ads_only"} == {"hands_off"}
    assert sorted({r.value_dict["ads.torque_limit_nm"] for r in runs}) == [2.0, 4.0, 6.0, 8.0]
    r = runs[0]
    assert r.scenario.ads.gain_nm_per_rad == 36.0 and r.scenario.timing.analysis_s == 1.0
    # Ids as run_identity computes them converting each run's scenario itself (the planner
    # converts a point's scenario once for its three runs).
    assert [x.run_id for x in runs] == [
        canonical_hash(run_identity(x.scenario, x.condition, x.mode)) for x in runs
    ]
    assert [x.run_id for x in _plan(p)[1]] == [x.run_id for x in runs]  # stable
    assert len({x.run_id for x in runs}) == len(runs)


def test_lhs_and_random_samples(tmp_path):
    body = (
        'conditions = ["mc"]\nmodes = ["relaxed"]\n[parameters]\n'
        '"driver.steering_gain_rad_per_m" = { low = 0.5, high = 1.5 }\n'
        '"ads.gain_nm_per_rad" = { low = 10.0, high = 1000.0, scale = "log" }\n'
        '[sample]\nmethod = "{m}"\nn = 8\nseed = {s}\n'
    )
    spec, runs = _plan(_spec(tmp_path, body.replace("{m}", "lhs").replace("{s}", "3")))
    assert len(runs) == 8
    h = np.array([r.value_dict["driver.steering_gain_rad_per_m"] for r in runs])
    g = np.array([r.value_dict["ads.gain_nm_per_rad"] for r in runs])
    assert h.min() >= 0.5 and h.max() <= 1.5 and g.min() >= 10.0 and g.max() <= 1000.0
    # Latin hypercube: one point in each of the 8 strata of every dimension.
    assert sorted(np.floor((h - 0.5) * 8).astype(int)) == list(range(8))
    assert sorted(np.floor(np.log10(g / 10.0) / 2 * 8).astype(int)) == list(range(8))
    again = sample_points([a for a in spec.axes], spec.sample)
    assert [pt["driver.steering_gain_rad_per_m"] for pt in again] == list(h)
    _, other = _plan(_spec(tmp_path, body.replace("{m}", "random").replace("{s}", "4"), name="b"))
    assert {r.run_id for r in other}.isdisjoint({r.run_id for r in runs})


def test_invalid_combination_is_a_failed_run_not_a_spec_error(tmp_path, monkeypatch):
    import humads_pin.scenario.sweep_spec as ss

    real = ss.build_scenario

    def picky(base, values):  # a cross-field rule that only the combination breaks
        if values.get("ads.gain_nm_per_rad") == 2.0 and values.get("ads.torque_limit_nm") == 9.0:
            raise InputError("gain 2 with limit 9 is not allowed")
        return real(base, values)

    monkeypatch.setattr(ss, "build_scenario", picky)
    _, runs = _plan(
        _spec(
            tmp_path,
            'conditions = ["mc"]\nmodes = ["relaxed"]\n[parameters]\n'
            '"ads.gain_nm_per_rad" = [1.0, 2.0]\n'
            '"ads.torque_limit_nm" = [5.0, 9.0]\n',
        )
    )
    bad = [r for r in runs if r.scenario is None]
    assert len(runs) == 4 and len(bad) == 1
    assert bad[0].error == "InputError: gain 2 with limit 9 is not allowed"
    base = ss.base_scenario(load_sweep_spec(tmp_path / "spec.toml"))
    old_id = {"base": run_identity(base, "mc", "relaxed"), "values": bad[0].value_dict}
    assert bad[0].run_id == canonical_hash(old_id)


def test_worker_reuses_models_and_reports_failures_as_data(tmp_path):
    import humads_pin.experiments.sweep as sw

    _, runs = _plan(
        _spec(
            tmp_path,
            'conditions = ["no_conflict"]\nmodes = ["relaxed"]\n'
            '[parameters]\n"ads.gain_nm_per_rad" = [50.0, 60.0]\n'
            '"timing.analysis_s" = [1.0, 60.0]\n',
        )
    )
    from humads_pin.experiments import run

    run.clear_models()
    out = [sw.run_record(r.scenario, r.condition, r.mode, save_signals=True) for r in runs]
    assert len(run.cached_keys()) == 1  # the ADS gain and the duration do not touch the model
    assert [o["status"] for o in out] == ["ok", "failed", "ok", "failed"]
    assert out[1]["error"].startswith("InputError: reference covers")
    every = runs[0].scenario.simulation.log_every
    assert out[0]["signals"]["time"][1] == pytest.approx(every * out[0]["dt_s"])


# --------------------------------------------------------------------- on a Dask cluster --


def _groups(h5: Path) -> dict[str, dict]:
    with h5py.File(h5) as f:
        return {
            k: {
                "attrs": dict(g.attrs),
                "metrics": dict(g["metrics"].attrs),
                "parameters": dict(g["parameters"].attrs),
                "signals": sorted(g["signals"]) if "signals" in g else [],
            }
            for k, g in f["runs"].items()
        }


def test_sweep_records_failures_and_retries_only_them(tmp_path, scheduler):
    from humads_pin.experiments.sweep import run_sweep

    # timing.analysis_s = 60 overruns the 40 s reference: those runs fail, the rest go on.
    p = _spec(
        tmp_path,
        'conditions = ["no_conflict", "ads_only"]\nmodes = ["relaxed"]\n'
        '[parameters]\n"ads.torque_limit_nm" = [2.5, 5.0]\n'
        '"timing.analysis_s" = [1.0, 60.0]\n',
    )
    out = tmp_path / "out"
    res = run_sweep(p, out, scheduler=scheduler, save_signals=True, progress=False)
    assert (res.n_planned, res.n_skipped, res.n_run, res.n_failed) == (8, 0, 8, 4)
    runs = _groups(out / "sweep.h5")
    assert len(runs) == 8
    failed = [g for g in runs.values() if g["attrs"]["status"] == "failed"]
    assert len(failed) == 4
    assert all("reference covers" in g["attrs"]["error"] for g in failed)
    assert all(g["parameters"]["timing.analysis_s"] == 60.0 for g in failed)
    ok = [g for g in runs.values() if g["attrs"]["status"] == "ok"]
    assert all(np.isfinite(g["metrics"]["peak_lateral_error_m"]) for g in ok)
    assert all("ads_torque" in g["signals"] for g in ok)
    with h5py.File(out / "sweep.h5") as f:
        assert f.attrs["n_ok"] == 4 and f.attrs["n_failed"] == 4 and f.attrs["complete"]
        assert "git_revision" in f.attrs and "spec_toml" in f.attrs and "command_line" in f.attrs
        assert json.loads(f.attrs["parameters"])["conditions"] == ["no_conflict", "ads_only"]
        key = next(k for k, g in runs.items() if g["attrs"]["status"] == "ok")
        assert f[f"runs/{key}/signals/ads_torque"].attrs["units"] == "N m"
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    assert len(rows) == 8 and {r["status"] for r in rows} == {"ok", "failed"}
    assert (out / "plots" / "peak_lateral_error_m.png").is_file()
    # Second call: the 4 ok runs are skipped, the 4 failed ones retried (and fail again).
    res2 = run_sweep(p, out, scheduler=scheduler, plots=False, progress=False)
    assert (res2.n_skipped, res2.n_run, res2.n_failed) == (4, 4, 4)


def test_resume_runs_only_missing(tmp_path, scheduler):
    from humads_pin.experiments.sweep import run_sweep

    p = _spec(
        tmp_path,
        'conditions = ["no_conflict"]\nmodes = ["relaxed"]\n[parameters]\n'
        '"ads.gain_nm_per_rad" = { start = 20.0, stop = 120.0, num = 6 }\n',
    )
    out = tmp_path / "out"
    first = run_sweep(p, out, scheduler=scheduler, max_runs=2, plots=False, progress=False)
    assert first.n_run == 2 and first.n_not_ok == 4
    with h5py.File(out / "sweep.h5") as f:
        assert f.attrs["n_ok"] == 2 and f.attrs["n_pending"] == 4 and not f.attrs["complete"]
    mtimes = {q.name: q.stat().st_mtime_ns for q in (out / "sweep.parts").iterdir()}
    second = run_sweep(p, out, scheduler=scheduler, plots=False, progress=False)
    assert (second.n_skipped, second.n_run, second.n_not_ok) == (2, 4, 0)
    assert all((out / "sweep.parts" / n).stat().st_mtime_ns == t for n, t in mtimes.items())
    third = run_sweep(p, out, scheduler=scheduler, plots=False, progress=False)
    assert (third.n_skipped, third.n_run) == (6, 0)


def _ctrl_c_after_first_part(p: Path, out: Path, *extra: str) -> tuple[subprocess.Popen, str, int]:
    """Start the sweep command as a program in its own process group, send SIGINT to the
    group (Ctrl-C in a terminal) once the first part file exists; (process, stderr, parts)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "humads_pin.sweep", str(p), "--out", str(out), *extra],
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    parts = out / "sweep.parts"
    deadline = time.monotonic() + 90
    while not (parts.is_dir() and any(parts.glob("*.h5"))) and proc.poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=600)
    return proc, err, len(list(parts.glob("*.h5")))


def test_ctrl_c_keeps_completed_runs_then_resume_completes(tmp_path, scheduler):
    """SIGINT to the whole process group, like Ctrl-C in a terminal; default local cluster."""
    from humads_pin.experiments.sweep import run_sweep

    base = SHORT_BASE.replace("analysis_s = 1.0", "analysis_s = 12.0")
    p = _spec(
        tmp_path,
        'conditions = ["no_conflict"]\nmodes = ["relaxed"]\n[parameters]\n'
        '"ads.torque_limit_nm" = { start = 1.0, stop = 7.0, num = 12 }\n',
        base=base,
    )
    out = tmp_path / "out"
    proc, err, n_done = _ctrl_c_after_first_part(p, out, "--workers", "1")
    if proc.returncode == 0:
        pytest.skip("the sweep finished before the interrupt arrived")
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == "error: interrupted"
    assert 0 < n_done < 12
    assert not [q for q in out.rglob(".*tmp-*")]  # no half-written file
    with h5py.File(out / "sweep.h5") as f:  # rebuilt on the interrupt, readable
        assert f.attrs["n_ok"] == n_done and f.attrs["n_pending"] == 12 - n_done
    res = run_sweep(p, out, scheduler=scheduler, plots=False, progress=False)
    assert (res.n_skipped, res.n_run, res.n_not_ok) == (n_done, 12 - n_done, 0)


def test_divergence_bound_on_a_logged_trajectory():
    """The plant's bound over a log: NaN in an angle or a joint speed >= 100 rad/s diverges; a
    quiet trajectory does not (the sweep's check, one mechanism with the plant's)."""
    from humads_pin.blocks.plant import check_trajectory
    from humads_pin.core.errors import SimulationError

    t = np.arange(10) * 0.005
    check_trajectory(t, {"steering_angle": np.sin(t), "joints": np.zeros((10, 8))})
    fast = np.r_[np.zeros(5), np.full(5, 1.0)]  # 1 rad in 5 ms = 200 rad/s
    with pytest.raises(SimulationError, match=r"diverged at t=0\.0250 s: steering_angle speed"):
        check_trajectory(t, {"steering_angle": fast})
    nan = np.zeros((10, 8))
    nan[7, 3] = np.nan
    with pytest.raises(SimulationError, match=r"t=0\.0350 s: joints not finite"):
        check_trajectory(t, {"joints": nan})


def test_diverged_hands_off_run_is_a_failed_sweep_run(tmp_path, scheduler):
    """An ADS with a huge gain and limit, hands off: the run diverges (plant bound) and the
    sweep records it as failed with one line; the sane run is ok."""
    from humads_pin.experiments.sweep import run_sweep

    p = _spec(
        tmp_path,
        'conditions = ["ads_only"]\nmodes = ["relaxed"]\n[parameters]\n'
        '"ads.gain_nm_per_rad" = [72.7, 1e9]\n"ads.torque_limit_nm" = [1e9]\n',
    )
    out = tmp_path / "out"
    res = run_sweep(p, out, scheduler=scheduler, plots=False, progress=False)
    assert (res.n_run, res.n_failed) == (2, 1)
    runs = _groups(out / "sweep.h5")
    failed = [g for g in runs.values() if g["attrs"]["status"] == "failed"]
    assert len(failed) == 1 and failed[0]["parameters"]["ads.gain_nm_per_rad"] == 1e9
    assert failed[0]["attrs"]["error"].startswith("SimulationError: arm-wheel dynamics diverged")


def test_damaged_part_is_rerun(tmp_path, scheduler):
    """Bytes overwritten inside a dataset of a part file: the part no longer counts as done
    (its checksum fails), the run is re-run and its signals read back."""
    from humads_pin.experiments.sweep import run_sweep

    p = _spec(
        tmp_path,
        'conditions = ["no_conflict"]\nmodes = ["relaxed"]\n[parameters]\n'
        '"ads.gain_nm_per_rad" = [50.0, 70.0]\n',
    )
    out = tmp_path / "out"
    first = run_sweep(p, out, scheduler=scheduler, save_signals=True, plots=False, progress=False)
    assert first.n_failed == 0
    part = sorted((out / "sweep.parts").iterdir())[0]
    with h5py.File(part) as f:
        ds = f["run/signals/steering_angle"]
        chunk = ds.id.get_chunk_info(0)  # gzip: chunked storage
        offset, size = chunk.byte_offset, chunk.size
    raw = bytearray(part.read_bytes())
    rng = np.random.default_rng(7)
    raw[offset + size // 4 : offset + size // 4 + 64] = rng.integers(
        0, 256, 64, dtype=np.uint8
    ).tobytes()
    part.write_bytes(bytes(raw))
    second = run_sweep(p, out, scheduler=scheduler, save_signals=True, plots=False, progress=False)
    assert (second.n_skipped, second.n_run, second.n_not_ok) == (1, 1, 0)
    with h5py.File(out / "sweep.h5") as f:
        assert f.attrs["complete"]
        for g in f["runs"].values():
            assert np.isfinite(g["signals/steering_angle"][()]).all()


# ------------------------------------------------------- on this machine, without Dask --

_FOUR_RUNS = (
    'conditions = ["no_conflict", "conflict1"]\nmodes = ["relaxed"]\n[parameters]\n'
    '"ads.gain_nm_per_rad" = [50.0, 90.0]\n'
)


def _metrics_by_run(h5: Path) -> dict[str, dict]:
    return {k: g["metrics"] for k, g in _groups(h5).items()}


def _workers(h5: Path) -> list[str]:
    return [g["attrs"]["worker"] for g in _groups(h5).values()]


def test_short_sweep_runs_here_and_equals_dask(tmp_path, scheduler, monkeypatch):
    """Without --workers/--scheduler a short sweep never starts Dask; its results are the
    Dask path's, bit for bit."""
    import humads_pin.experiments.sweep as sw

    p = _spec(tmp_path, _FOUR_RUNS)

    def no_dask(*args, **kwargs):
        raise AssertionError("a short sweep started Dask")

    with monkeypatch.context() as m:
        m.setattr(sw, "dask_client", no_dask)
        here = sw.run_sweep(p, tmp_path / "here", progress=False)
    assert (here.n_run, here.n_failed) == (4, 0)
    # A forked process of its own per run.
    pids = [int(w.split(":")[1]) for w in _workers(tmp_path / "here" / "sweep.h5")]
    assert len(set(pids)) == 4 and os.getpid() not in pids
    dask = sw.run_sweep(p, tmp_path / "dask", scheduler=scheduler, plots=False, progress=False)
    assert dask.n_run == 4
    assert _metrics_by_run(tmp_path / "here/sweep.h5") == _metrics_by_run(
        tmp_path / "dask/sweep.h5"
    )
    assert sorted(p.name for p in (tmp_path / "here" / "plots").glob("*.png"))


_CRASHING_ASSIST = """
import os


class Crash:
    def __init__(self, mode: float = 0.0):
        self.mode = mode

    def torque(self, obs):
        if obs.time_s > 0.2:
            if self.mode == 1.0:
                os._exit(7)
            if self.mode == 2.0:
                import ctypes

                ctypes.string_at(0)
        return 0.0
"""


def test_a_plug_in_that_kills_its_process_fails_its_run_only(tmp_path):
    """A segfault or os._exit in an assist takes its own run down, named in one line; the
    other runs finish, and a resume retries only the two that died."""
    import humads_pin.experiments.sweep as sw

    (tmp_path / "crash.py").write_text(_CRASHING_ASSIST)
    base = SHORT_BASE + '[ads]\ncontroller = "crash.py:Crash"\n'
    p = _spec(
        tmp_path,
        'conditions = ["no_conflict"]\nmodes = ["relaxed"]\n[parameters]\n'
        '"ads.params.mode" = [1.0, 0.0, 2.0, 0.5]\n',
        base=base,
    )
    res = sw.run_sweep(p, tmp_path / "out", plots=False, progress=False)
    assert (res.n_run, res.n_failed) == (4, 2)
    errors = {
        g["parameters"]["ads.params.mode"]: g["attrs"]["error"]
        for g in _groups(tmp_path / "out" / "sweep.h5").values()
    }
    assert errors[1.0] == (
        "its process exited with code 7 before returning a result (run no_conflict relaxed)"
    )
    assert errors[2.0] == "its process died of SIGSEGV (run no_conflict relaxed)"
    assert errors[0.0] == errors[0.5] == ""
    again = sw.run_sweep(p, tmp_path / "out", plots=False, progress=False)
    assert (again.n_skipped, again.n_run, again.n_failed) == (2, 2, 2)


def test_projected_long_sweep_hands_the_rest_to_dask(tmp_path, scheduler, monkeypatch):
    """Once the runs left are projected to outlast Dask's start-up, they go to Dask."""
    import contextlib

    import humads_pin.experiments.sweep as sw

    calls = []
    real = sw.dask_client

    @contextlib.contextmanager
    def test_cluster(workers, sched, n_tasks):
        calls.append((workers, sched, n_tasks))
        with real(None, scheduler, n_tasks) as client:  # the test's cluster stands in
            yield client

    monkeypatch.setattr(sw, "LOCAL_WORK_S", 0.0)
    monkeypatch.setattr(sw, "dask_client", test_cluster)
    n_here = min(os.cpu_count() or 1, 4)  # one run per core starts before any is timed
    if n_here == 4:
        pytest.skip("4 cores: every run starts before the first is timed")
    res = sw.run_sweep(_spec(tmp_path, _FOUR_RUNS), tmp_path / "out", plots=False, progress=False)
    assert (res.n_run, res.n_failed, res.n_not_ok) == (4, 0, 0)
    assert calls == [(None, None, 4 - n_here)]  # a local cluster for the runs left
    workers = {g["attrs"]["worker"] for g in _groups(tmp_path / "out" / "sweep.h5").values()}
    assert len(workers) == n_here + 1  # a child per run here, then the one Dask worker


def test_ctrl_c_on_the_local_path_keeps_runs_and_leaves_no_process(tmp_path):
    """SIGINT to the process group while forked workers run: exit 130, the finished runs
    saved, every process of the group gone, and a resume completes."""
    from humads_pin.experiments.sweep import run_sweep

    base = (
        "[timing]\nsettle_s = 0.5\nanalysis_s = 12.0\n"
        '[simulation]\ndt_s = 0.002\nengine = "reference"\n'
    )
    p = _spec(
        tmp_path,
        'conditions = ["no_conflict"]\nmodes = ["relaxed"]\n[parameters]\n'
        # Four slow runs on the two forked workers: two rounds, so the interrupt (sent at the
        # first part) always finds runs left; the resume then runs only the two or three left
        # with the reference engine (six cost the suite three more such runs for no new check).
        '"ads.torque_limit_nm" = { start = 1.0, stop = 7.0, num = 4 }\n',
        base=base,
    )
    out = tmp_path / "out"
    proc, err, n_done = _ctrl_c_after_first_part(p, out)
    if proc.returncode == 0:
        pytest.skip("the sweep finished before the interrupt arrived")
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == "error: interrupted"
    assert 0 < n_done < 4
    assert not [q for q in out.rglob(".*tmp-*")]
    deadline = time.monotonic() + 10
    while True:  # the forked workers die with the sweep (killed, or PDEATHSIG)
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        assert time.monotonic() < deadline, "a process of the sweep outlived it"
        time.sleep(0.05)
    with h5py.File(out / "sweep.h5") as f:
        assert f.attrs["n_ok"] == n_done
    res = run_sweep(p, out, plots=False, progress=False)
    assert (res.n_skipped, res.n_run, res.n_not_ok) == (n_done, 4 - n_done, 0)


# ----------------------------------------------------------------------------- plots --


def _fake_records(runs, metrics):
    from humads_pin.store.sweep import RunRecord

    return {r.run_id: RunRecord(r.run_id, "ok", "", metrics(r)) for r in runs}


def test_plotted_metrics_leave_out_what_does_not_vary():
    from humads_pin.store.sweep import RunRecord, plotted_metrics

    nan = float("nan")
    recs = [
        RunRecord("a", "ok", "", {"x_m": 1.0, "c_m": 2.0, "flag": True, "u_m": nan, "g_m": nan}),
        RunRecord("b", "ok", "", {"x_m": 3.0, "c_m": 2.0, "flag": False, "u_m": nan, "g_m": 1.0}),
    ]
    keys, constant = plotted_metrics(recs)
    # x varies; g is undefined in one run (that varies too); c is one value; u is never defined.
    assert keys == ["x_m", "g_m"] and constant == ["c_m", "u_m"]


def test_plots_blitted_drawn_whole_and_forked_agree(tmp_path):
    """The blitted figures match whole draws (but for a few pixels where a marker meets a
    spine: draw order), and two processes write the same bytes as one."""
    import matplotlib.image

    from humads_pin.store import sweep as store

    spec, runs = _plan(
        _spec(
            tmp_path,
            'conditions = ["no_conflict", "conflict1"]\nmodes = ["tense", "relaxed"]\n'
            "[parameters]\n"
            '"ads.gain_nm_per_rad" = [40.0, 70.0, 100.0]\n'
            '"ads.torque_limit_nm" = [2.0, 4.0, 6.0, 8.0]\n',
        )
    )

    def metrics(r):
        v = r.value_dict
        k = 1.0 + ("conflict" in r.condition) + 0.5 * (r.mode == "tense")
        g, lim = v["ads.gain_nm_per_rad"], v["ads.torque_limit_nm"]
        return {"peak_a_m": k * g * lim, "peak_b_nm": k / g + lim**2, "const_n": 3.0}

    records = _fake_records(runs, metrics)
    (tmp_path / "one").mkdir()
    (tmp_path / "two").mkdir()
    one = store.write_plots(tmp_path / "one", spec, runs, records, processes=1)
    two = store.write_plots(tmp_path / "two", spec, runs, records, processes=2)
    assert [p.name for p in one] == [p.name for p in two] == ["peak_a_m.png", "peak_b_nm.png"]
    assert all(a.read_bytes() == b.read_bytes() for a, b in zip(one, two, strict=True))
    whole = tmp_path / "whole"
    whole.mkdir()
    ok = [(r, records[r.run_id]) for r in runs]
    store.draw_plots(whole, spec, ok, ["peak_a_m", "peak_b_nm"], blit=False)
    for p in one:
        a = matplotlib.image.imread(p)
        b = matplotlib.image.imread(whole / p.name)
        assert a.shape == b.shape
        differ = (abs(a - b).max(axis=2) > 1e-6).mean()
        assert differ < 1e-3, (p.name, differ)
    # The two figures differ from each other (the data and labels did change).
    a, b = (matplotlib.image.imread(p) for p in one)
    assert (abs(a - b).max(axis=2) > 1e-6).mean() > 1e-3


def test_a_resume_draws_the_plots_an_interrupt_left_out(tmp_path):
    from humads_pin.store import sweep as store

    spec, runs = _plan(_spec(tmp_path, _FOUR_RUNS))
    records = _fake_records(
        runs, lambda r: {"a_m": r.value_dict["ads.gain_nm_per_rad"], "b_n": len(r.condition)}
    )
    (tmp_path / "out").mkdir()
    a, b = store.write_plots(tmp_path / "out", spec, runs, records)
    b.unlink()  # the drawing was interrupted after the first figure
    before = a.stat().st_mtime_ns
    again = store.write_plots(tmp_path / "out", spec, runs, records, missing_only=True)
    assert again == [a, b] and b.is_file()
    assert a.stat().st_mtime_ns == before  # kept: the records did not change


def test_a_closed_stdout_does_not_stop_the_sweep(tmp_path):
    """With stdout closed (a daemon, `>&-`) the sweep still runs and writes everything."""
    p = _spec(
        tmp_path,
        'conditions = ["no_conflict"]\nmodes = ["relaxed"]\n[parameters]\n'
        '"ads.gain_nm_per_rad" = [50.0, 90.0]\n',
    )
    proc = subprocess.run(
        [sys.executable, "-m", "humads_pin.sweep", str(p), "--out", str(tmp_path / "out")],
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        stdin=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: os.close(1),
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    with h5py.File(tmp_path / "out" / "sweep.h5") as f:
        assert f.attrs["n_ok"] == 2
    # One figure per metric that varies between the two runs (store.sweep.plotted_metrics):
    # which ones do on this straight hold is rounding noise, so the count is not fixed.
    from humads_pin.store.sweep import plotted_metrics, read_records

    _spec_read, runs = _plan(p)
    records = read_records(tmp_path / "out", runs)
    keys, _constant = plotted_metrics(list(records.values()))
    assert len(keys) > 0
    drawn = {f.stem for f in (tmp_path / "out" / "plots").glob("*.png")}
    assert drawn >= set(keys), sorted(set(keys) - drawn)


def test_a_swallowed_interrupt_stops_the_sweep_at_the_next_run(tmp_path):
    """A Ctrl-C that Python ignored (raised inside a finaliser) is recorded in io.stop; the
    sweep stops before its next run, with the combined file written."""
    from humads_pin.core import stop
    from humads_pin.experiments.sweep import run_sweep

    p = _spec(tmp_path, _FOUR_RUNS)
    stop.REQUESTED.set()
    try:
        with pytest.raises(KeyboardInterrupt):
            run_sweep(p, tmp_path / "out", plots=False, progress=False)
    finally:
        stop.REQUESTED.clear()
    with h5py.File(tmp_path / "out" / "sweep.h5") as f:
        assert f.attrs["n_pending"] == 4 and not f.attrs["complete"]


def test_a_swept_unknown_score_kind_is_bad_input_before_any_run(tmp_path):
    from click.testing import CliRunner

    from humads_pin.cli.sweep import main

    (tmp_path / "base.toml").write_text("[timing]\nanalysis_s = 2.0\n")
    spec = tmp_path / "sp.toml"
    spec.write_text(
        'scenario = "base.toml"\nconditions = ["conflict1"]\n'
        '[parameters]\n"score" = ["overtake", "overtak"]\n'
    )
    out = tmp_path / "o"
    res = CliRunner().invoke(main, [str(spec), "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert "did you mean 'overtake'" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not out.exists()
