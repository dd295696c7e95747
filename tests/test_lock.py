"""The environment is locked: pyproject.toml, requirements.lock and the installed packages agree."""

from __future__ import annotations

import re
import tomllib
from importlib import metadata
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[1]
PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;\\]+)")


def _pins(path: Path) -> dict[str, str]:
    pins: dict[str, str] = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        m = PIN.match(line)
        if m:
            pins[canonicalize_name(m.group(1))] = m.group(2)
    return pins


def _declared() -> list[tuple[str, Requirement]]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    declared = [("dependencies", Requirement(r)) for r in project["project"]["dependencies"]]
    for extra, reqs in project["project"].get("optional-dependencies", {}).items():
        declared += [(f"optional-dependencies.{extra}", Requirement(r)) for r in reqs]
    declared += [("build-system.requires", Requirement(r)) for r in project["build-system"]["requires"]]
    return declared


def lock_mismatches(pins: dict[str, str], declared: list[tuple[str, Requirement]]) -> list[str]:
    """Declared requirements the lock does not pin, or pins at a version outside the specifier."""
    problems = []
    for where, req in declared:
        name = canonicalize_name(req.name)
        if name not in pins:
            problems.append(f"pyproject {where}: {req} is not in requirements.lock (run `make lock`)")
        elif not req.specifier.contains(pins[name], prereleases=True):
            problems.append(f"pyproject {where}: {req} but requirements.lock pins {name}=={pins[name]} (run `make lock`)")
    return problems


def test_every_declared_requirement_is_pinned_within_its_specifier():
    assert lock_mismatches(_pins(ROOT / "requirements.lock"), _declared()) == []


def test_a_requirement_outside_the_lock_is_reported():
    pins = {"numpy": "2.4.6"}
    declared = [("dependencies", Requirement("numpy>=3")), ("dependencies", Requirement("scipy"))]
    problems = lock_mismatches(pins, declared)
    assert len(problems) == 2
    assert "numpy>=3 but requirements.lock pins numpy==2.4.6" in problems[0]
    assert "scipy is not in requirements.lock" in problems[1]


@pytest.mark.parametrize("lock", ["requirements.lock", "requirements-data.lock"])
def test_every_pin_carries_a_hash(lock):
    text = (ROOT / lock).read_text(encoding="utf-8")
    blocks = re.split(r"\n(?=[A-Za-z0-9])", text)
    for block in blocks:
        if PIN.match(block):
            assert "--hash=sha256:" in block, f"{lock}: {block.splitlines()[0]} has no hash"


def test_the_installed_environment_is_the_lock():
    pins = _pins(ROOT / "requirements.lock") | _pins(ROOT / "requirements-data.lock")
    wrong = []
    for name, version in sorted(pins.items()):
        try:
            installed = metadata.version(name)
        except metadata.PackageNotFoundError:
            wrong.append(f"{name}=={version} is not installed")
            continue
        if installed != version:
            wrong.append(f"{name}: installed {installed}, locked {version}")
    assert wrong == [], "the environment differs from the lock (run `make install`): " + "; ".join(wrong)
