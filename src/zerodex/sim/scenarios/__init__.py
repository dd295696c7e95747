"""Scenarios: TOML files describing a task's objects, randomizations, roles, targets and success."""

from zerodex.sim.scenarios.registry import (
    DEFAULT_SCENARIO,
    SUITE_ORDER,
    Scenario,
    get_scenario,
    list_scenarios,
    register_scenario,
    register_scenario_file,
)
from zerodex.sim.scenarios.spec import (
    HISTORY_KINDS,
    STATE_KINDS,
    Condition,
    Distractors,
    HoldSpec,
    ObjectEntry,
    ScenarioSpec,
    TargetSpec,
    load_scenario_file,
)

__all__ = [
    "DEFAULT_SCENARIO",
    "HISTORY_KINDS",
    "STATE_KINDS",
    "SUITE_ORDER",
    "Condition",
    "Distractors",
    "HoldSpec",
    "ObjectEntry",
    "Scenario",
    "ScenarioSpec",
    "TargetSpec",
    "get_scenario",
    "list_scenarios",
    "load_scenario_file",
    "register_scenario",
    "register_scenario_file",
]
