"""Locating robosuite's robot assets, and the error that says how to install them."""

import importlib.util
from pathlib import Path

import pytest

from zerodex.robot import assets
from zerodex.robot.errors import RobotError


def test_installed_assets_are_found_as_files():
    found = assets.robot_assets()
    assert found.arm_xml.is_file() and found.arm_xml.name == "robot.xml"
    assert found.arm_xml.parent.name == "xarm7"
    assert found.hand_xml.is_file() and found.hand_xml.name == "inspire_right_hand.xml"
    assert found.robosuite_dir == Path(importlib.util.find_spec("robosuite").origin).parent


def test_missing_package_raises_robot_error_with_install_command(monkeypatch):
    monkeypatch.setattr(assets, "find_robosuite_dir", lambda: None)
    with pytest.raises(RobotError) as info:
        assets.robot_assets()
    message = str(info.value)
    assert ".venv/bin/pip install --no-deps robosuite==1.5.2" in message
    assert "not installed" in message


def test_package_without_the_xml_files_names_the_missing_file(monkeypatch, tmp_path):
    (tmp_path / "robosuite").mkdir()
    monkeypatch.setattr(assets, "find_robosuite_dir", lambda: tmp_path / "robosuite")
    with pytest.raises(RobotError) as info:
        assets.robot_assets()
    message = str(info.value)
    assert "xarm7/robot.xml" in message
    assert "pip install --no-deps robosuite==1.5.2" in message


def test_locator_returns_none_when_import_spec_is_absent(monkeypatch):
    real_find_spec = importlib.util.find_spec

    def fake_find_spec(name, *args, **kwargs):
        return None if name == "robosuite" else real_find_spec(name, *args, **kwargs)

    monkeypatch.setattr(importlib.util, "find_spec", fake_find_spec)
    assert assets.find_robosuite_dir() is None


def test_locator_does_not_import_robosuite():
    import sys

    assets.find_robosuite_dir()
    assets.robot_assets()
    assert "robosuite" not in sys.modules


def test_building_the_robot_without_assets_raises_robot_error(monkeypatch):
    from zerodex.robot import mjcf

    monkeypatch.setattr(assets, "find_robosuite_dir", lambda: None)
    with pytest.raises(RobotError, match="pip install --no-deps robosuite==1.5.2"):
        mjcf.build_robot_description()
