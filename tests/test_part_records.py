"""A part file's record as this process remembers it equals the record read back from disk,
and the attributes' checksum computed from the values equals the one read from the file: the
fast path of a sweep's journal (store/sweep.py ``write_part``, ``read_records``) against the
slow one, for ok, failed and signal-carrying parts; a part changed on disk after it was written
is not trusted from memory."""

from __future__ import annotations

import math
from pathlib import Path

import h5py
import numpy as np
import pytest

from humads_pin.scenario.scenario import load_scenario
from humads_pin.scenario.sweep_spec import RunSpec
from humads_pin.store import sweep as st


def _run(run_id: str, scenario=None) -> RunSpec:
    values = (("driver", 3), ("body.sex", "female"), ("body.stature_m", 1.62), ("flag", True))
    return RunSpec(run_id, "no_conflict", "tense", values, scenario, "")


def _results() -> dict[str, dict]:
    rng = np.random.default_rng(5)
    metrics = {f"m{k:02d}_nm": float(rng.normal()) for k in range(12)}
    metrics |= {"ads_saturated": True, "z_first_alphabetically_last": 2, "nan_metric_m": math.nan}
    metrics |= {"Upper_case_key_s": np.float64(0.25), "np_flag": np.bool_(False)}
    ok = {
        "status": "ok",
        "error": "",
        "worker": "host:1",
        "metrics": metrics,
        "wall_time_s": 0.123,
        "sim_time_s": 22.0,
        "dt_s": 0.001,
        "log_every": 10,
        "joint_names": ["a", "b"],
        "nominal_joint_torque_nm": [1.0, 2.0],
        "blocks": {"arm": "compiled"},
        "plugins": {},
        "warnings": ["RuntimeWarning: x"],
    }
    failed = {"status": "failed", "error": "SimulationError: diverged at t = 3 s — ünïcode"}
    t = np.arange(5) * 0.01
    signals = ok | {
        "signals": {"time": t, "steering_angle": np.sin(t), "joint_torque": np.ones((5, 2))}
    }
    return {"ok": ok, "failed": failed, "signals": signals}


def _same(a: st.RunRecord, b: st.RunRecord) -> None:
    fields = ("run_id", "status", "error", "has_signals")
    assert [getattr(a, k) for k in fields] == [getattr(b, k) for k in fields]
    assert list(a.metrics) == list(b.metrics)  # the order sweep.csv's columns come in
    for k in a.metrics:
        x, y = a.metrics[k], b.metrics[k]
        assert type(x) is type(y), k
        assert x == y or (math.isnan(x) and math.isnan(y)), k
    assert type(a.wall_time_s) is type(b.wall_time_s)
    wa, wb = a.wall_time_s, b.wall_time_s
    assert wa == wb or (math.isnan(wa) and math.isnan(wb))


@pytest.mark.parametrize("with_scenario", [False, True])
def test_remembered_records_equal_records_read_back(tmp_path, with_scenario):
    scenario = load_scenario(None) if with_scenario else None
    out = tmp_path / "out"
    (out / st.PARTS_DIR).mkdir(parents=True)
    runs = {name: _run(f"{name}{'s' if with_scenario else ''}", scenario) for name in _results()}
    for name, res in _results().items():
        st.write_part(out, runs[name], res)
    remembered = st.read_records(out, list(runs.values()))
    st.forget_records()
    fresh = st.read_records(out, list(runs.values()))
    assert set(remembered) == set(fresh) == {r.run_id for r in runs.values()}
    for rid in fresh:
        _same(remembered[rid], fresh[rid])
    # Every part's stored checksum is that of its attributes as read back (else read_records
    # would have refused it); the one computed from the values is that same checksum.
    for run in runs.values():
        with h5py.File(st.part_path(out, run.run_id), "r") as f:
            assert f.attrs[st.ATTRS_CHECKSUM] == st.attrs_sha256(f)
    assert fresh[runs["signals"].run_id].has_signals


def test_checksum_from_values_equals_the_file_or_declines(tmp_path):
    from humads_pin.store.hdf5 import Signal, new_hdf5, write_group

    root = {"a_str": "x", "layout": 4, "created": "2026-01-01T00:00:00+00:00"}
    tree = {
        "run": {
            "status": "ok",
            "empty": "",
            "big": 2**40,
            "flag": True,
            "f32": np.float32(1.5),
            "json": {"nested": {"deep": 1.0}},
            "listed": [1, 2, 3],
            "metrics": {},
        }
    }
    with new_hdf5(tmp_path / "a.h5") as f:
        for k, v in root.items():
            f.attrs[k] = v
        write_group(f, tree)
        assert st.tree_attrs_sha256(root, tree) == st.attrs_sha256(f)
    # What it does not reproduce it declines (the caller reads the file instead).
    assert st.tree_attrs_sha256(root, {"x": Signal(np.zeros(3), "m")}) is None
    assert st.tree_attrs_sha256({"nul": "a\0b"}, {}) is None


def test_a_part_changed_after_it_was_written_is_not_trusted_from_memory(tmp_path):
    out = tmp_path / "out"
    (out / st.PARTS_DIR).mkdir(parents=True)
    run = _run("victim")
    res = _results()["ok"]
    path = st.write_part(out, run, res)
    assert run.run_id in st.read_records(out, [run])
    raw = bytearray(path.read_bytes())
    packed = np.float64(res["metrics"]["m03_nm"]).tobytes()
    at = raw.find(packed)
    assert at >= 0
    raw[at + 5] ^= 0x10
    path.write_bytes(bytes(raw))
    assert run.run_id not in st.read_records(out, [run])
    # Put back as written: trusted again (its bytes are the ones remembered).
    raw[at + 5] ^= 0x10
    path.write_bytes(bytes(raw))
    assert run.run_id in st.read_records(out, [run])
    Path(path).unlink()
    assert st.read_records(out, [run]) == {}


def _contents(path: Path) -> dict[str, dict]:
    """Every object of an HDF5 file: its kind, attributes (as bytes) and dimension scales."""
    out: dict[str, dict] = {}
    with h5py.File(path, "r") as f:

        def visit(name, obj):
            attrs = {
                k: st._attr_bytes(v) for k, v in obj.attrs.items() if k not in st._SCALE_BOOKKEEPING
            }
            dims = (
                [[s.name for s in d.values()] for d in obj.dims]
                if isinstance(obj, h5py.Dataset)
                else []
            )
            data = (
                obj[()].tobytes()
                if isinstance(obj, h5py.Dataset) and obj.dtype.kind != "O"
                else b""
            )
            out[name] = {"kind": type(obj).__name__, "attrs": attrs, "dims": dims, "data": data}

        f.visititems(visit)
        out["/"] = {k: st._attr_bytes(v) for k, v in f.attrs.items() if k != "created_utc"}
    return out


def test_combined_file_from_remembered_parts_equals_the_general_copy(tmp_path):
    import dataclasses

    from humads_pin.scenario.sweep_spec import SweepSpec

    out = tmp_path / "out"
    (out / st.PARTS_DIR).mkdir(parents=True)
    runs = [_run(name, load_scenario(None)) for name in _results()]
    for run, res in zip(runs, _results().values(), strict=True):
        st.write_part(out, run, res)
    spec = SweepSpec(tmp_path / "s.toml", "s", None, ("no_conflict",), ("tense",), (), None, "")
    records = st.read_records(out, runs)
    fast = _contents(st.rebuild_combined(out, spec, runs, {"seed": 1}, records))
    # Records that are not the remembered ones: every part opened and copied the general way.
    slow = {k: dataclasses.replace(v) for k, v in records.items()}
    general = _contents(st.rebuild_combined(out, spec, runs, {"seed": 1}, slow))
    assert fast.keys() == general.keys()
    assert fast == general
    with h5py.File(out / st.COMBINED, "r") as f:
        assert f.attrs["n_ok"] == 2 and f.attrs["n_failed"] == 1 and f.attrs["complete"]
        assert "computed_created_utc" in f[f"runs/{runs[0].run_id}"].attrs


@pytest.mark.parametrize(
    "value", ["", "text", "ünïcode — dash", 0.1, -0.0, math.nan, math.inf, 3, -(2**63), 2**63 - 1]
)
def test_fast_attributes_are_the_ones_h5py_writes(tmp_path, value):
    """store.hdf5.set_attr writes the attribute h5py's ``attrs[key] = value`` writes: the same
    HDF5 type (class, size, string encoding), shape and value read back; what it does not
    write itself (other types, an existing name) goes through h5py."""
    from humads_pin.store.hdf5 import new_hdf5, set_attr

    with new_hdf5(tmp_path / "a.h5") as f:
        f.attrs["slow"] = value
        set_attr(f, "fast", value)
        set_attr(f, "array", np.arange(3.0))  # through h5py
        set_attr(f, "slow", "replaced")  # exists: through h5py
        assert f.attrs["slow"] == "replaced"
    with new_hdf5(tmp_path / "b.h5") as f:
        f.attrs["slow"] = value
        slow = f.attrs.get_id("slow")
        set_attr(f, "fast", value)
        fast = f.attrs.get_id("fast")
        assert fast.get_type() == slow.get_type()
        assert fast.get_type().get_class() == slow.get_type().get_class()
        assert fast.get_space().shape == slow.get_space().shape
        assert st._attr_bytes(f.attrs["fast"]) == st._attr_bytes(f.attrs["slow"])
        assert type(f.attrs["fast"]) is type(f.attrs["slow"])
        if isinstance(value, str):
            assert fast.get_type().get_cset() == slow.get_type().get_cset()
            assert fast.get_type().is_variable_str() == slow.get_type().is_variable_str()
    with h5py.File(tmp_path / "a.h5", "r") as f:
        assert list(f.attrs["array"]) == [0.0, 1.0, 2.0]
