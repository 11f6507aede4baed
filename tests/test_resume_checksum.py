"""A resume trusts nothing without a checksum: a flipped byte in a metric of a population's part
file is detected, that run is recomputed and the combined files and percentiles come out as
before; a finished folder's manifest answers a no-op resume, and any damage to what it vouches
for sends the resume down the full path."""

from __future__ import annotations

import struct
from pathlib import Path

import h5py
import pytest

from humads_pin.experiments.population import (
    PERCENTILES_CSV,
    load_population_spec,
    plan_population,
    run_population,
)
from humads_pin.experiments.resume import noop_resume
from humads_pin.scenario.scenario import load_scenario
from humads_pin.store.manifest import MANIFEST
from humads_pin.store.sweep import COMBINED, PARTS_DIR, part_path, read_records

SPEC = """conditions = ["no_conflict"]
modes = ["tense"]
female_fraction = 0.5
scenario = "short.toml"
[sample]
method = "lhs"
n = 3
seed = 7
[body.male]
stature_m = { dist = "normal", mean = 1.756, sd = 0.069, low = 1.52, high = 2.00 }
mass_kg = { dist = "lognormal", mean = 85.5, sd = 14.2, low = 50.0, high = 150.0 }
[body.female]
stature_m = { dist = "normal", mean = 1.629, sd = 0.064, low = 1.41, high = 1.85 }
mass_kg = { dist = "lognormal", mean = 67.8, sd = 11.4, low = 40.0, high = 120.0 }
"""


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished 3-run population of a 4 s overtaking run, and its spec."""
    from humads_pin.core.resources import data_dir

    root = tmp_path_factory.mktemp("pop")
    text = (data_dir("scenarios") / "overtake.toml").read_text()
    # A 6 s run (2 s settling, 4 s analysed): the test is about files, not physics.
    assert "analysis_s = 20.0" in text
    (root / "short.toml").write_text(text.replace("analysis_s = 20.0", "analysis_s = 4.0"))
    assert load_scenario(root / "short.toml").timing.duration_s == 6.0
    spec = root / "pop.toml"
    spec.write_text(SPEC)
    out = root / "out"
    res = run_population(spec, out, progress=False)
    assert res.n_run == 3 and res.n_not_ok == 0
    return spec, out


def _flip_metric_byte(path: Path, metric: str) -> float:
    """Flip one byte of the stored float64 of ``metric`` in the raw bytes of a part file, as
    a disk or a careless edit would; returns the value before."""
    with h5py.File(path, "r") as f:
        value = float(f["run/metrics"].attrs[metric])
    raw = bytearray(path.read_bytes())
    packed = struct.pack("<d", value)
    at = raw.find(packed)
    assert at >= 0 and raw.find(packed, at + 1) < 0, "the metric's bytes occur exactly once"
    raw[at + 5] ^= 0x10  # a mantissa byte: the value changes by ~1e-6 relative, still finite
    path.write_bytes(bytes(raw))
    with h5py.File(path, "r") as f:  # HDF5 itself reads the damaged value without complaint
        assert float(f["run/metrics"].attrs[metric]) != value
    return value


def test_a_flipped_metric_byte_is_recomputed_not_trusted(finished, tmp_path):
    import shutil

    spec_src, out_src = finished
    root = tmp_path / "copy"
    shutil.copytree(spec_src.parent, root)
    spec, out = root / "pop.toml", root / "out"
    before_pct = (out / PERCENTILES_CSV).read_text()
    with h5py.File(out / COMBINED, "r") as f:
        before = {
            k: float(g["metrics"].attrs["peak_lateral_error_m"]) for k, g in f["runs"].items()
        }
    sp = load_population_spec(spec)
    runs = plan_population(sp, load_scenario(sp.scenario_path))
    victim = runs[1]
    _flip_metric_byte(part_path(out, victim.run_id), "peak_lateral_error_m")
    # The damaged part is not a record (main trusted it: its metric reached sweep.h5).
    assert victim.run_id not in read_records(out, runs)
    assert len(read_records(out, runs)) == len(runs) - 1
    # Neither the manifest's fast path trusts it: the part's bytes changed.
    assert noop_resume(spec, out) is None
    res = run_population(spec, out, progress=False)
    assert res.n_run == 1 and res.n_skipped == len(runs) - 1 and res.n_not_ok == 0
    with h5py.File(out / COMBINED, "r") as f:
        after = {k: float(g["metrics"].attrs["peak_lateral_error_m"]) for k, g in f["runs"].items()}
    assert after == before  # recomputed to the same bytes (runs are deterministic)
    assert (out / PERCENTILES_CSV).read_text() == before_pct


def test_noop_resume_is_answered_by_the_manifest_and_damage_to_it_is_not(finished, tmp_path):
    import json
    import shutil

    spec_src, _ = finished
    root = tmp_path / "copy"
    shutil.copytree(spec_src.parent, root)
    spec, out = root / "pop.toml", root / "out"
    res = noop_resume(spec, out)
    assert res is not None and res.n_planned == 3 and res.n_skipped == 3 and res.n_run == 0
    assert {p.name for p in res.files} >= {COMBINED, PERCENTILES_CSV, "sweep.csv"}
    # A derived file changed: not trusted.
    pct = out / PERCENTILES_CSV
    data = pct.read_bytes()
    pct.write_bytes(data.replace(b"0.", b"1.", 1))
    assert noop_resume(spec, out) is None
    pct.write_bytes(data)
    assert noop_resume(spec, out) is not None
    # The manifest edited (a run's status, its checksum left): not trusted.
    m = out / MANIFEST
    body = json.loads(m.read_text())
    m_text = m.read_text()
    body["runs"][0][2] = "ok "
    m.write_text(json.dumps(body))
    assert noop_resume(spec, out) is None
    m.write_text(m_text)
    # The spec changed (another seed plans other runs): not a no-op.
    spec.write_text(spec.read_text().replace("seed = 7", "seed = 8"))
    assert noop_resume(spec, out) is None
    # A part without its attributes' checksum (an older layout) counts as not done.
    spec.write_text(SPEC)
    sp = load_population_spec(spec)
    runs = plan_population(sp, load_scenario(sp.scenario_path))
    with h5py.File(part_path(out, runs[0].run_id), "r+") as f:
        del f.attrs["attrs_sha256"]
    assert runs[0].run_id not in read_records(out, runs)
    assert len(list((out / PARTS_DIR).glob("*.h5"))) == 3


def test_batches_keep_bodies_together_and_balance_workers(finished):
    from humads_pin.experiments.sweep import BATCH_MAX_RUNS, batches
    from humads_pin.sim.models import Models

    spec, _ = finished
    sp = load_population_spec(spec)
    runs = plan_population(sp, load_scenario(sp.scenario_path))
    two = [r for r in runs for _ in range(2)]  # every body twice (two conditions' worth)
    for workers in (1, 2, 8):
        got = batches(two, workers)
        assert [r for b in got for r in b] == two  # every run once, in plan order
        assert all(0 < len(b) <= BATCH_MAX_RUNS for b in got)
        # A body's runs share one batch (they share one Models): none split across two.
        homes = {}
        for i, b in enumerate(got):
            for r in b:
                homes.setdefault(Models.cache_key(r.scenario), set()).add(i)
        assert all(len(h) == 1 for h in homes.values())


def test_a_batch_whose_process_dies_is_rerun_one_run_per_process(finished, tmp_path, monkeypatch):
    """A run that kills its process (a crashing plug-in) fails alone, with its line; the runs
    its batch finished before keep the parts the child wrote (not run again, known to the
    parent without reading them); the rest are recomputed in processes of their own."""
    import os

    import humads_pin.experiments.sweep as sw
    from humads_pin.store.sweep import known_part

    spec, _ = finished
    sp = load_population_spec(spec)
    runs = plan_population(sp, load_scenario(sp.scenario_path))
    victim = runs[1].run_id
    real = sw.run_task
    started = tmp_path / "started.txt"

    def crashing(run, save_signals=False):
        with open(started, "a") as fh:  # every start, whatever process it is in
            fh.write(run.run_id + "\n")
        if run.run_id == victim:
            os._exit(3)  # the forked child dies (the monkeypatch is inherited)
        return real(run, save_signals)

    monkeypatch.setattr(sw, "run_task", crashing)
    monkeypatch.setattr(sw, "batches", lambda rs, workers: [list(rs)])  # one batch of all
    out = tmp_path / "out"
    (out / PARTS_DIR).mkdir(parents=True)
    failed, rest = sw._run_here_batched(runs, out, False, sw.Progress(len(runs), False))
    assert (failed, rest) == (1, [])
    recs = read_records(out, runs)
    assert {k: v.status for k, v in recs.items()} == {
        r.run_id: ("failed" if r.run_id == victim else "ok") for r in runs
    }
    assert "died" in recs[victim].error or "exit" in recs[victim].error
    ids = started.read_text().split()
    assert [ids.count(r.run_id) for r in runs] == [1, 2, 1]  # runs[0] kept from the batch
    assert known_part(out, runs[0].run_id)[1] == recs[runs[0].run_id]


def test_fast_paths_give_the_slow_paths_tables_byte_for_byte(finished, tmp_path):
    """The population as run (batches in forked children, parts remembered by the process that
    wrote them, the checksum of attributes from their values, the outputs drawn side by side)
    against the slow paths: every run again in this process, one at a time, and every table
    rebuilt from the parts read back from disk. sweep.csv, the percentiles and the
    sensitivity are identical byte for byte."""
    from humads_pin.experiments.population import (
        SENSITIVITY_CSV,
        write_population_outputs,
    )
    from humads_pin.experiments.sweep import run_record
    from humads_pin.store.runs import stored_metrics
    from humads_pin.store.sweep import SUMMARY_CSV, forget_records, write_csv

    spec, out = finished
    sp = load_population_spec(spec)
    runs = plan_population(sp, load_scenario(sp.scenario_path))
    forget_records()  # nothing remembered: every part read and verified from disk
    records = read_records(out, runs)
    assert len(records) == len(runs)
    for r in runs:  # each run alone, here: the same metrics as the batch's child computed
        res = run_record(r.scenario, r.condition, r.mode)
        assert res["status"] == "ok"
        want = {k: (bool(v) if isinstance(v, int) else v) for k, v in
                stored_metrics(res["metrics"]).items()}  # fmt: skip
        assert records[r.run_id].metrics == want
    slow = tmp_path / "slow"
    slow.mkdir()
    write_csv(slow, sp, runs, records)
    write_population_outputs(slow, sp, runs, records)
    for name in (SUMMARY_CSV, PERCENTILES_CSV, SENSITIVITY_CSV):
        assert (slow / name).read_bytes() == (out / name).read_bytes(), name


def test_a_part_a_batch_child_cannot_write_fails_the_population_with_its_line(
    finished, tmp_path, monkeypatch
):
    """A child's part that cannot be written (a full disk) comes back to the parent, whose
    own write of it fails with the same one line; the parts written before are kept."""
    import humads_pin.experiments.sweep as sw
    from humads_pin.core.errors import WriteError

    spec, _ = finished
    sp = load_population_spec(spec)
    runs = plan_population(sp, load_scenario(sp.scenario_path))
    real = sw.write_part

    def full_after_first(out, run, result):
        if run.run_id != runs[0].run_id:
            raise WriteError(f"cannot write {run.run_id}.h5: No space left on device")
        return real(out, run, result)

    monkeypatch.setattr(sw, "write_part", full_after_first)
    monkeypatch.setattr(sw, "batches", lambda rs, workers: [list(rs)])  # one batch of all
    out = tmp_path / "out"
    (out / PARTS_DIR).mkdir(parents=True)
    with pytest.raises(WriteError, match=f"cannot write {runs[1].run_id}.h5: No space"):
        sw._run_here_batched(runs, out, False, sw.Progress(len(runs), False))
    assert list(read_records(out, runs)) == [runs[0].run_id]
