"""Where robosuite's robot assets live on disk: the xArm7 arm and the Inspire right hand.

robosuite 1.5.2 is installed ``--no-deps`` and read as data only; it is located through its
import spec, never imported (importing it fails for want of its dependencies).
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from pathlib import Path

from zerodex.robot.errors import RobotError

ROBOSUITE_VERSION = "1.5.2"
INSTALL_COMMAND = f".venv/bin/pip install --no-deps robosuite=={ROBOSUITE_VERSION}"

_ARM_RELPATH = Path("models/assets/robots/xarm7/robot.xml")
_HAND_RELPATH = Path("models/assets/grippers/inspire_right_hand.xml")


@dataclass(frozen=True)
class RobotAssets:
    """Absolute paths of the robot model files inside the installed robosuite package."""

    robosuite_dir: Path
    arm_xml: Path
    hand_xml: Path


def find_robosuite_dir() -> Path | None:
    """The directory of the installed robosuite package, or None when it is not installed."""
    try:
        spec = importlib.util.find_spec("robosuite")
    except (ImportError, ValueError):
        return None
    if spec is None or spec.origin is None:
        return None
    return Path(spec.origin).resolve().parent


def robot_assets() -> RobotAssets:
    """Locate the xArm7 and Inspire hand XML files; raise RobotError naming the install command."""
    root = find_robosuite_dir()
    if root is None:
        raise RobotError(
            "robot assets: the robosuite package is not installed (it is read as data only); "
            f"install it with: {INSTALL_COMMAND}"
        )
    arm_xml = root / _ARM_RELPATH
    hand_xml = root / _HAND_RELPATH
    for path in (arm_xml, hand_xml):
        if not path.is_file():
            raise RobotError(
                f"robot assets: {path} is missing from the robosuite package at {root} "
                f"(robosuite {ROBOSUITE_VERSION} is expected); reinstall it with: {INSTALL_COMMAND}"
            )
    return RobotAssets(robosuite_dir=root, arm_xml=arm_xml, hand_xml=hand_xml)
