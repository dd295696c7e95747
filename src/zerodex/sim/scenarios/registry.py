"""The scenario registry: every TOML file under `scenarios/data/` registers itself by its name."""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from zerodex.sim.errors import SimError
from zerodex.sim.scenarios.spec import ScenarioSpec, load_scenario_file

#: The scenario benchmarks and examples use when none is named.
DEFAULT_SCENARIO = "throw_away_trash"
#: The order `list_scenarios` reports the built-in suite in: the paper's single-step tasks, one
#: task for each built-in atomic action not covered by them (hammer, wok_toss), the long ones.
SUITE_ORDER = (
    "throw_away_trash",
    "place_pot_on_stove",
    "cluttered_precise_pick_place",
    "broom_clean",
    "pour_kettle",
    "hammer",
    "wok_toss",
    "organize_objects",
    "cooking",
)


@dataclass(frozen=True)
class Scenario:
    """A registered scenario: its validated spec and the file it came from."""

    spec: ScenarioSpec
    source: str

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def description(self) -> str:
        """Randomizations and success condition, in prose."""
        return " ".join(self.spec.description.split())

    @property
    def instruction(self) -> str:
        """The main instruction (the first of `spec.instructions`)."""
        return self.spec.instructions[0]


_REGISTRY: dict[str, Scenario] = {}
_LOADED = False


def register_scenario(spec: ScenarioSpec, source: str = "<memory>", replace: bool = False) -> Scenario:
    """Add a scenario; SimError if the name is taken (unless `replace`)."""
    _load_builtin()
    if spec.name in _REGISTRY and not replace:
        raise SimError(f"scenario '{spec.name}' is already registered (from {_REGISTRY[spec.name].source})")
    scenario = Scenario(spec, source)
    _REGISTRY[spec.name] = scenario
    return scenario


def register_scenario_file(path: str | Path, replace: bool = False) -> Scenario:
    """Load a scenario TOML file and register it."""
    return register_scenario(load_scenario_file(path), str(path), replace)


def list_scenarios() -> list[str]:
    """Registered scenario names: the built-in suite in its order, then any others sorted."""
    _load_builtin()
    suite = [n for n in SUITE_ORDER if n in _REGISTRY]
    return suite + sorted(n for n in _REGISTRY if n not in SUITE_ORDER)


def get_scenario(name: str) -> Scenario:
    """The registered scenario `name`; SimError listing the known names otherwise."""
    _load_builtin()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise SimError(f"unknown scenario '{name}'; known: {', '.join(list_scenarios())}") from None


def _load_builtin() -> None:
    global _LOADED
    if _LOADED:
        return
    _LOADED = True
    folder = resources.files("zerodex.sim.scenarios") / "data"
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".toml"):
            with resources.as_file(entry) as path:
                spec = load_scenario_file(path)
            if spec.name != Path(entry.name).stem:
                raise SimError(f"{entry.name}: scenario name '{spec.name}' must match the file name")
            _REGISTRY[spec.name] = Scenario(spec, f"zerodex/sim/scenarios/data/{entry.name}")
