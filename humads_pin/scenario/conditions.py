"""Shared-control conditions of the overtaking study (paper section IV.C), as a registry.

Each condition says whether the driver's hands are on the wheel, whether the ADS acts, which
reasoning parameters the ADS uses and which path it wants.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from humads_pin.blocks.controller import DRIVER_MODES, DriverGains, driver_mode
from humads_pin.core.errors import lookup

if TYPE_CHECKING:
    from humads_pin.blocks.reasoning import ReasoningParams
    from humads_pin.scenario.scenario import Scenario


@dataclass(frozen=True)
class Condition:
    """One shared-control condition: hands on or off, ADS on or off, its reasoning and path."""

    name: str
    label: str
    description: str
    driver_on_wheel: bool
    ads_active: bool
    #: ADS reasoning parameters, from the scenario.
    ads_reasoning: Callable[[Scenario], ReasoningParams]
    #: True: the ADS keeps the lane it starts in (Conflict-I); False: it follows the reference.
    ads_keeps_lane: bool = False


def _driver(s: Scenario) -> ReasoningParams:
    return s.driver


def _conflict2(s: Scenario) -> ReasoningParams:
    return s.ads.conflict2_reasoning


CONDITIONS: dict[str, Condition] = {
    c.name: c
    for c in (
        Condition("mc", "MC", "manual control, no ADS (SAE level 0)", True, False, _driver),
        Condition(
            "no_conflict",
            "No Conflict",
            "ADS with the driver's path and reasoning",
            True,
            True,
            _driver,
        ),
        Condition(
            "conflict1",
            "Conflict-I",
            "ADS keeps the current lane while the driver overtakes",
            True,
            True,
            _driver,
            ads_keeps_lane=True,
        ),
        Condition(
            "conflict2",
            "Conflict-II",
            "ADS overtakes too, with h = 1.5 rad/m, tau_sw = 0.05 s",
            True,
            True,
            _conflict2,
        ),
        Condition(
            "ads_only",
            "ADS only",
            "hands off, the ADS drives (verification mode)",
            False,
            True,
            _driver,
        ),
    )
}

#: Generic names of the road scenarios (``humads run``) -> the study's condition: the assist off,
#: on the driver's path, or on its own (conflicting) path ([road] ads_path).
CONDITION_ALIASES = {"manual": "mc", "assisted": "no_conflict", "conflict": "conflict1"}

#: The paper's Table III conditions, in its column order.
STUDY_CONDITIONS = ("mc", "no_conflict", "conflict1", "conflict2")


def condition(name: str) -> Condition:
    """The condition named ``name``, or an InputError listing the allowed ones."""
    return lookup(CONDITIONS, name, "condition")


#: Mode label of runs without the driver on the wheel (the driver's gains play no role).
HANDS_OFF_MODE = "hands_off"


def plan_runs(
    conditions: Sequence[str],
    modes: Sequence[str],
    available: Mapping[str, DriverGains] | None = None,
) -> list[tuple[str, str]]:
    """(condition, mode) pairs; a hands-off condition runs once whatever the modes.

    ``available``: the scenario's modes (default: the paper's tense and relaxed); every mode
    must be one of them.
    """
    pairs = []
    for c in conditions:
        cond = condition(c)
        for m in modes if cond.driver_on_wheel else modes[:1]:
            driver_mode(m, DRIVER_MODES if available is None else available)
            pairs.append((c, m))
    return pairs
