"""Reports of any study: every figure for every single condition and mode, the paper's values
only on the paper's scenario, and one-line errors (nothing written) on damaged study files."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from humads_pin.analysis.metrics import NOT_PAPER_SCENARIO
from humads_pin.analysis.report import lateral_error_markdown, table3_markdown
from humads_pin.plots.study import FIGURES
from humads_pin.store.study import write_study

# One manual run (no ADS figure has a run), one ADS run of the other mode, the hands-off run
# (no driver figure has a run): every way a figure can find nothing to show.
PAIRS = [
    ("mc", "tense"),
    ("conflict1", "relaxed"),
    ("ads_only", "hands_off"),
]


def _report(args: list[str]):
    from humads_pin.cli import group

    return CliRunner().invoke(group, ["report", *args], catch_exceptions=False)


@pytest.mark.parametrize("pair", PAIRS, ids=["__".join(p) for p in PAIRS])
def test_every_figure_for_a_single_run(study, tmp_path, pair):
    """A study of one condition and mode writes all figures and tables, and report redraws
    them (a figure with nothing to show is a labelled "no run of this kind" panel)."""
    # write_study draws the same figures as report (one write_report); report checks them here.
    written = write_study([study[pair]], tmp_path, figures=pair == ("mc", "tense"))
    expected = {"overtake.h5", "table3.md", *(FIGURES if pair == ("mc", "tense") else ())}
    assert {p.name for p in written} == expected
    res = _report([str(tmp_path / "overtake.h5"), "--out", str(tmp_path / "again")])
    assert res.exit_code == 0, res.stderr
    for name in FIGURES:
        assert (tmp_path / "again" / name).stat().st_size > 1000, name


def test_empty_panel_says_so(study):
    from humads_pin.plots.study import NO_RUN, fig10_column_torque, fig13_workload

    for fn in (fig10_column_torque, fig13_workload):
        fig = fn([study[("ads_only", "hands_off")]])
        texts = [t.get_text() for ax in fig.axes for t in ax.texts]
        assert any(NO_RUN in t for t in texts), fn.__name__


def test_paper_values_only_on_the_paper_scenario(study):
    runs = [study[("mc", "tense")], study[("conflict1", "tense")]]
    assert "paper [m]" in lateral_error_markdown(runs)
    assert " / " in table3_markdown(runs) and NOT_PAPER_SCENARIO not in table3_markdown(runs)
    sc = runs[0].scenario
    custom = dataclasses.replace(sc, ads=dataclasses.replace(sc.ads, torque_limit_nm=4.0))
    changed = [dataclasses.replace(r, scenario=custom) for r in runs]
    for text in (lateral_error_markdown(changed), table3_markdown(changed)):
        assert "paper" not in text.split("\n")[0] or NOT_PAPER_SCENARIO in text
        assert NOT_PAPER_SCENARIO in text
    assert " / " not in table3_markdown(changed)
    from humads_pin.plots.study import fig13_workload

    fig = fig13_workload(changed)
    labels = [h.get_label() for ax in fig.axes for h in ax.get_lines()]
    assert not any(lab.startswith("paper") for lab in labels)
    assert NOT_PAPER_SCENARIO in [t.get_text() for t in fig.texts]


def _damage(h5: Path, how: str) -> None:
    if how == "bytes":
        with h5py.File(h5) as f:
            chunk = f["runs/mc__tense/signals/steering_angle"].id.get_chunk_info(0)
        raw = bytearray(h5.read_bytes())
        rng = np.random.default_rng(3)
        raw[chunk.byte_offset + 8 : chunk.byte_offset + 72] = rng.integers(
            0, 256, 64, dtype=np.uint8
        ).tobytes()
        h5.write_bytes(bytes(raw))
        return
    with h5py.File(h5, "a") as f:
        g = f["runs/mc__tense"]
        if how == "attribute":
            g.attrs["dt_s"] = "fast"
        else:
            del g["signals/y_ref"]


@pytest.mark.parametrize(
    ("how", "fragment"),
    [
        ("bytes", "run 'mc__tense' cannot be read"),
        ("attribute", "run 'mc__tense' cannot be read (ValueError"),
        ("signal", "run 'mc__tense' lacks signal(s) y_ref"),
    ],
)
def test_report_on_a_damaged_study(study, tmp_path, how, fragment):
    write_study([study[("mc", "tense")]], tmp_path, figures=False)
    _damage(tmp_path / "overtake.h5", how)
    res = _report([str(tmp_path / "overtake.h5"), "--out", str(tmp_path / "rep")])
    lines = res.stderr.strip().splitlines()
    assert res.exit_code == 2 and len(lines) == 1, res.stderr
    assert fragment in lines[0], lines[0]
    assert not (tmp_path / "rep").exists()


def test_output_folder_in_use_is_refused(tmp_path):
    """One lock for every command writing a folder: a second writer gets one line."""
    from humads_pin.core.errors import InputError
    from humads_pin.store.outdir import output_folder

    with output_folder(tmp_path / "o") as out:
        (out / ".x.h5.tmp-1").write_text("left by a killed writer")
        with (
            pytest.raises(InputError, match="is in use by another humads command"),
            output_folder(out),
        ):
            pass
    with output_folder(tmp_path / "o") as out:
        assert not (out / ".x.h5.tmp-1").exists()  # cleaned under the lock
    with pytest.raises(InputError), output_folder(tmp_path / "new" / "deep"):
        raise InputError("bad")
    assert not (tmp_path / "new").exists()  # a folder the command created is removed again


def test_reference_csv_hash_in_provenance_and_no_paper_column(tmp_path):
    """A run on a recorded reference: its SHA-256 is in the file; no paper comparison."""
    import hashlib
    import json

    from humads_pin.blocks.reference import save_reference_csv, synthetic_overtake
    from humads_pin.cli.overtake import main

    csv = tmp_path / "ref.csv"
    save_reference_csv(synthetic_overtake(), csv)
    args = ["--condition", "ads_only", "--reference-csv", str(csv), "--out", str(tmp_path / "o")]
    res = CliRunner().invoke(main, args, catch_exceptions=False)
    assert res.exit_code == 0, res.stderr
    with h5py.File(tmp_path / "o" / "overtake.h5") as f:
        params = json.loads(f.attrs["parameters"])
    assert params["reference_csv_sha256"] == hashlib.sha256(csv.read_bytes()).hexdigest()
    assert NOT_PAPER_SCENARIO in (tmp_path / "o" / "table3.md").read_text()
    assert "paper [m]" not in res.stdout


def test_sweep_axis_labels_name_words_and_units():
    from humads_pin.store.sweep import pretty_label

    assert pretty_label("ads.gain_nm_per_rad") == "ads gain [N m/rad]"
    assert pretty_label("peak_lateral_error_m") == "peak lateral error [m]"
    assert (
        pretty_label("right_elbow_actuation_effort_nms") == "right elbow actuation effort [N m s]"
    )


def test_layout_version_0_2_read_newer_refused(study, tmp_path):
    """Every result file carries humads_pin_layout; a 0.2 file (no attribute: version 2) is
    read, a newer version is refused with one line naming it (exit 2, nothing written)."""
    from humads_pin.store.runs import LAYOUT_ATTR, LAYOUT_VERSION
    from humads_pin.store.study import load_study

    write_study([study[("mc", "tense")]], tmp_path, figures=False)
    path = tmp_path / "overtake.h5"
    with h5py.File(path, "a") as f:
        assert f.attrs[LAYOUT_ATTR] == LAYOUT_VERSION
        del f.attrs[LAYOUT_ATTR]  # what humads-pin 0.2 wrote
    (old,) = load_study(path)
    assert old.metrics == study[("mc", "tense")].metrics
    with h5py.File(path, "a") as f:
        f.attrs[LAYOUT_ATTR] = LAYOUT_VERSION + 1
    res = _report([str(path), "--out", str(tmp_path / "newer")])
    assert res.exit_code == 2
    assert (
        res.stderr.strip().splitlines()
        == [
            res.stderr.strip(),
        ]
        and f"layout version {LAYOUT_VERSION + 1}" in res.stderr
    )
    assert not (tmp_path / "newer").exists()
