"""The expensive, reusable parts of a run, built once per body and step: the Pinocchio model,
the posture table, the nominal torques and the cabin's twin model."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pinocchio as pin

from humads_pin.blocks.cabin import CabinLoads
from humads_pin.blocks.planner import PostureTable
from humads_pin.blocks.plant import ArmWheelPlant, driver_model, driver_urdf_xml
from humads_pin.core.errors import InputError
from humads_pin.core.files import to_jsonable
from humads_pin.scenario.scenario import Scenario

__all__ = ["Models", "nominal_torque"]


#: ``Models.cache_key`` of the scenario parts last asked about, by the parts' ids (the parts
#: themselves held with it): a population asks for each run's key twice (batching, then the
#: model cache) and a scenario's JSON costs ~0.5 ms; its runs share the parts (frozen
#: dataclasses, replaced, never changed in place).
_KEYS: dict[tuple[int, ...], tuple[tuple[Any, ...], str]] = {}
_KEYS_MAX = 64


class Models:
    """The expensive, reusable parts of a run: the Pinocchio model and the posture table."""

    @staticmethod
    def cache_key(scenario: Scenario) -> str:
        """Equal for scenarios that give the same Models (what __init__ reads)."""
        parts = (scenario.grip, scenario.column, scenario.simulation, scenario.body)
        ids = tuple(map(id, parts))
        hit = _KEYS.get(ids)
        if hit is not None:
            return hit[1]
        key = json.dumps(to_jsonable(list(parts)), sort_keys=True)
        if len(_KEYS) >= _KEYS_MAX:
            _KEYS.pop(next(iter(_KEYS)))
        _KEYS[ids] = (parts, key)  # the parts held: their ids stay theirs while cached
        return key

    def __init__(self, scenario: Scenario) -> None:
        self.model = driver_model(scenario.body)  # the bundled URDF, or a scaled body
        sim = scenario.simulation
        plant = ArmWheelPlant(
            self.model, scenario.grip, scenario.column, sim.dt_s, grip_scheme=sim.grip_scheme
        )
        self.table = PostureTable(plant)
        plant.set_state(np.r_[self.table.q_nominal, 0.0])
        try:
            plant.check_step_stable()
        except InputError as exc:
            raise InputError(f"{scenario.source}: simulation.dt_s: {exc}") from None
        #: Gravity torques of the nominal posture (zero steering, at rest, hands unloaded) [N m].
        self.nominal_torque_nm = nominal_torque(plant, self.table)
        self._body = scenario.body
        self._cabin_twin: Any = None

    def cabin_loads(self) -> CabinLoads:
        """A new cabin-load evaluator of this body (blocks/cabin.py; own state per run), sharing
        the free-flyer twin model, built on first use."""
        xml = driver_urdf_xml(self._body)
        if self._cabin_twin is None:
            self._cabin_twin = CabinLoads.twin(xml)
        return CabinLoads(xml, self.model, self._cabin_twin)


def nominal_torque(plant: ArmWheelPlant, table: PostureTable) -> np.ndarray:
    """Gravity torques of the nominal posture (zero steering, at rest, hands unloaded) [N m]."""
    q = np.r_[table.q_nominal, 0.0]
    return pin.computeGeneralizedGravity(plant.model, plant.model.createData(), q)[: plant.n_arm]
