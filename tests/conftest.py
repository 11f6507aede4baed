"""Shared, expensive fixtures: models and posture tables are built once per session."""

from __future__ import annotations

import pytest

from humads_pin.dynamics import FREE_COLUMN, ArmWheelPlant, load_model
from humads_pin.planner import PostureTable


@pytest.fixture(scope="session")
def driver_model():
    return load_model("driver_wheel.urdf")


@pytest.fixture(scope="session")
def validation_model():
    return load_model("arms_validation.urdf")


@pytest.fixture(scope="session")
def posture_table(driver_model):
    return PostureTable(ArmWheelPlant(driver_model))


@pytest.fixture(scope="session")
def validation_table(validation_model):
    return PostureTable(ArmWheelPlant(validation_model, column=FREE_COLUMN))
