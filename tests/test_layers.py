"""The layering of shared/DESIGN.md, held by reading every module's imports (lazy ones included).

Bottom to top: geometry, robot <- vlm <- grounding <- grasp, motion, actions <- execution <- bench
<- cli. `sim/` and `rig/` are environments beside the pipeline; only `bench/` and `cli/` may
import them. Nothing imports `zerodex.cli` but `zerodex.cli` itself.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = "zerodex"

#: Imported by everyone: the error root, atomic file writes, folders written as one unit and worker
#: processes that end with their parent.
FOUNDATION = frozenset({"errors", "atomic", "run_folder", "processes"})
#: Values every layer and environment passes around (a capture, its known objects, its picture,
#: the environment protocol with the trajectory it executes and its report).
LOW_FLOOR = frozenset({"capture", "known_objects", "contact_sheet", "env"})
_BASE = FOUNDATION | {"geometry"}
_PIPELINE_BASE = _BASE | LOW_FLOOR | {"robot"}

#: For each top-level part of `zerodex` (a subpackage or a module), the other parts it may import.
#: A part missing here fails the test: a new package has to take its place in the layering.
ALLOWED: dict[str, frozenset[str]] = {
    "__init__": FOUNDATION,
    "errors": frozenset(),
    "atomic": frozenset({"errors"}),
    "run_folder": frozenset({"errors", "atomic"}),
    "processes": frozenset(),
    "geometry": FOUNDATION,
    "robot": _BASE,
    "contact_sheet": _BASE | LOW_FLOOR,
    "capture": _BASE | LOW_FLOOR,
    "known_objects": _BASE | LOW_FLOOR,
    "env": _BASE | LOW_FLOOR,
    "vlm": _PIPELINE_BASE,
    "grounding": _PIPELINE_BASE | {"vlm"},
    "grasp": _PIPELINE_BASE | {"vlm", "grounding", "motion", "actions"},
    "motion": _PIPELINE_BASE | {"vlm", "grounding", "grasp", "actions"},
    "actions": _PIPELINE_BASE | {"vlm", "grounding", "grasp", "motion"},
    "execution": _PIPELINE_BASE | {"vlm", "grounding", "grasp", "motion", "actions"},
    "sim": _PIPELINE_BASE | {"vlm"},
    "rig": _PIPELINE_BASE | {"vlm"},
    "bench": _PIPELINE_BASE | {"vlm", "grounding", "grasp", "motion", "actions", "execution", "sim", "rig"},
    "cli": _PIPELINE_BASE | {"vlm", "grounding", "grasp", "motion", "actions", "execution", "sim", "rig", "bench"},
}

#: The pipeline's layers, which run the same on a simulator and on a real rig.
PIPELINE = ("geometry", "robot", "vlm", "grounding", "grasp", "motion", "actions", "execution")


def module_name(path: Path, src: Path = SRC) -> str:
    """`src/zerodex/vlm/factory.py` -> "zerodex.vlm.factory" (a package's `__init__` is the package)."""
    parts = list(path.relative_to(src).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imported_modules(source: str, module: str, is_package: bool = False) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in `source`, at any depth (inside functions too).

    Relative imports are resolved against `module`; `from zerodex import sim` yields "zerodex.sim";
    `importlib.import_module("...")` and `__import__("...")` with a constant name count as imports.
    """
    found: list[tuple[int, str]] = []
    package = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            found.append((node.lineno, target))
            if target == PACKAGE:  # from zerodex import sim, vlm
                found += [(node.lineno, f"{PACKAGE}.{alias.name}") for alias in node.names]
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant):
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else func.id if isinstance(func, ast.Name) else ""
            if name in ("import_module", "__import__") and isinstance(node.args[0].value, str):
                found.append((node.lineno, node.args[0].value))
    return found


def part_of(module: str) -> str | None:
    """The top-level part of `zerodex` that `module` belongs to ("vlm" for "zerodex.vlm.factory")."""
    parts = module.split(".")
    if parts[0] != PACKAGE:
        return None
    return parts[1] if len(parts) > 1 else "__init__"


def layer_violations(src: Path = SRC) -> list[str]:
    """One line per import that breaks `ALLOWED`: the importing module, where, what and why."""
    problems: list[str] = []
    for path in sorted((src / PACKAGE).rglob("*.py")):
        module = module_name(path, src)
        part = part_of(module)
        where = path.relative_to(src.parent)
        if part not in ALLOWED:
            problems.append(f"{module} ({where}): part {part!r} has no place in the layering (add it to ALLOWED)")
            continue
        for line, target in imported_modules(path.read_text(encoding="utf-8"), module, path.name == "__init__.py"):
            other = part_of(target)
            if other is None or other == part or other in ALLOWED[part]:
                continue
            allowed = ", ".join(sorted(ALLOWED[part])) or "nothing of zerodex"
            problems.append(f"{module} ({where}:{line}) imports {target}: {part} may import only {allowed}")
    return problems


def test_every_module_respects_the_layering():
    problems = layer_violations()
    assert not problems, "layering broken:\n" + "\n".join(problems)


def test_the_pipeline_never_imports_an_environment_and_only_cli_imports_cli():
    for part in PIPELINE:
        assert not ALLOWED[part] & {"sim", "rig", "bench", "cli"}, part
    assert [p for p, allowed in ALLOWED.items() if "sim" in allowed] == ["bench", "cli"]
    assert not [p for p, allowed in ALLOWED.items() if "cli" in allowed]


@pytest.mark.parametrize(
    "source,expected",
    [
        ("import zerodex.sim.scene\n", "zerodex.sim.scene"),
        ("def f():\n    from zerodex.sim.sim_vlm import SimulatedVLM\n", "zerodex.sim.sim_vlm"),
        ("from zerodex import cli\n", "zerodex.cli"),
        ("from ..sim import world\n", "zerodex.sim"),
        ("import importlib\nimportlib.import_module('zerodex.sim.sim_vlm')\n", "zerodex.sim.sim_vlm"),
        ("if True:\n    class A:\n        def g(self):\n            import zerodex.rig\n", "zerodex.rig"),
    ],
)
def test_the_scanner_sees_lazy_relative_and_dynamic_imports(source, expected):
    assert expected in [name for _, name in imported_modules(source, "zerodex.vlm.factory")]


def test_a_violation_names_the_module_the_line_and_the_import(tmp_path):
    (tmp_path / PACKAGE / "vlm").mkdir(parents=True)
    (tmp_path / PACKAGE / "__init__.py").write_text("")
    (tmp_path / PACKAGE / "vlm" / "__init__.py").write_text("")
    (tmp_path / PACKAGE / "vlm" / "factory.py").write_text("import json\n\n\ndef f():\n    from zerodex.sim import sim_vlm\n")
    (tmp_path / PACKAGE / "teleport.py").write_text("")
    problems = layer_violations(tmp_path)
    assert len(problems) == 2
    assert any("zerodex.vlm.factory" in p and "factory.py:5" in p and "imports zerodex.sim" in p for p in problems)
    assert any("'teleport' has no place" in p for p in problems)
