"""The URDFs: generated file up to date, valid, physically plausible."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from humads_pin.blocks.body import (
    ARM_JOINTS,
    FOREARM,
    HAND,
    UPPER_ARM,
    URDF_FILES,
    WHEEL_JOINT,
    Segment,
    urdf_dir,
    urdf_text,
)
from humads_pin.core.errors import InputError


@pytest.mark.parametrize("fname", sorted(URDF_FILES))
def test_committed_urdf_is_not_stale(fname):
    committed = (urdf_dir() / fname).read_text()
    assert committed == urdf_text(URDF_FILES[fname]), (
        f"urdf/{fname} is stale: regenerate with `humads urdf --out urdf`"
    )


@pytest.mark.parametrize("fname", sorted(URDF_FILES))
def test_urdf_valid_and_inertias_physical(fname):
    robot = yourdfpy.URDF.load(str(urdf_dir() / fname), load_meshes=False, build_scene_graph=True)
    assert robot.validate()
    n_inertial = 0
    for link in robot.robot.links:
        if link.inertial is None:
            continue
        n_inertial += 1
        assert link.inertial.mass > 0
        inertia = np.asarray(link.inertial.inertia)
        eig = np.linalg.eigvalsh(inertia)
        assert eig.min() > 0, link.name
        a, b, c = eig
        assert a + b >= c, f"{link.name} violates the triangle inequality"
    assert n_inertial == 7  # 2 x (upper arm, forearm, hand) + wheel


def test_pinocchio_structure(driver_model):
    names = [driver_model.names[i] for i in range(1, driver_model.njoints)]
    assert sorted(names) == sorted((*ARM_JOINTS, WHEEL_JOINT))
    assert driver_model.nq == driver_model.nv == 9
    # Arm mass per side from de Leva (1996): 2.10 + 1.25 + 0.47 kg; wheel 1.2 kg ESTIMATE.
    expected = 2 * (UPPER_ARM.mass_kg + FOREARM.mass_kg + HAND.mass_kg) + 1.2
    assert pin.computeTotalMass(driver_model) == pytest.approx(expected)


def _erd_human_urdf():
    from importlib import metadata

    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        return None
    for f in dist.files or ():
        if str(f).endswith("human_description/robots/human.urdf"):
            return dist.locate_file(f)
    return None


def test_segment_masses_close_to_example_robot_data_human():
    """Our de Leva masses and example-robot-data's human URDF should tell the same story."""
    path = _erd_human_urdf()
    if path is None:
        pytest.skip("example-robot-data human.urdf not installed")
    human = yourdfpy.URDF.load(str(path), load_meshes=False, build_scene_graph=False)
    masses = {lk.name: lk.inertial.mass for lk in human.robot.links if lk.inertial is not None}
    # docs/literature.md: upper arm 1.8 kg, forearm 1.28 kg in example-robot-data.
    assert masses["right_upperarm"] == pytest.approx(UPPER_ARM.mass_kg, rel=0.2)
    assert masses["right_lowerarm"] == pytest.approx(FOREARM.mass_kg, rel=0.2)


def test_geometry_of_grips(driver_model):
    """Grips at 3 and 9 o'clock, symmetric, at the rim radius; CCW (seen by driver) = +angle."""
    data = driver_model.createData()
    q = pin.neutral(driver_model)
    pin.forwardKinematics(driver_model, data, q)
    pin.updateFramePlacements(driver_model, data)
    r = data.oMf[driver_model.getFrameId("rim_grip_right")].translation.copy()
    left = data.oMf[driver_model.getFrameId("rim_grip_left")].translation.copy()
    assert r[1] < 0 < left[1]
    assert np.linalg.norm(r - left) == pytest.approx(2 * 0.19)
    q[-1] = 0.1
    pin.forwardKinematics(driver_model, data, q)
    pin.updateFramePlacements(driver_model, data)
    assert data.oMf[driver_model.getFrameId("rim_grip_right")].translation[2] > r[2]


def test_bad_segment_rejected():
    with pytest.raises(InputError, match="mass_kg"):
        Segment(-1.0, 0.3, 0.1, 0.01, 0.01, 0.001)
    with pytest.raises(InputError, match="triangle"):
        Segment(1.0, 0.3, 0.1, 0.01, 0.001, 0.001)


def test_urdf_command_writes_the_bundled_files(tmp_path):
    from click.testing import CliRunner

    from humads_pin.cli import group

    res = CliRunner().invoke(group, ["urdf", "--out", str(tmp_path / "u")], catch_exceptions=False)
    assert res.exit_code == 0, res.stderr
    for fname in URDF_FILES:
        assert (tmp_path / "u" / fname).read_text() == urdf_text(URDF_FILES[fname])
    res = CliRunner().invoke(group, ["urdf", "--help"], catch_exceptions=False)
    assert res.exit_code == 0 and "--out" in res.stdout
