"""Bag of Atomic Actions: stored tool skills, their two-anchor alignment onto a scene, and the
object trajectory the motion stage tracks (a pick-and-place transfer or an aligned skill)."""

from zerodex.actions.action import BUILTIN_CATEGORIES, AtomicAction, relative_to_start, validated_poses
from zerodex.actions.alignment import AlignedAction, Reach, align_action, levelling_rotation
from zerodex.actions.demonstrations import DEMO_RATE_HZ, hammer_demo, pour_demo, sweep_demo, wok_toss_demo
from zerodex.actions.errors import ActionError, ActionFileError, ActionNotFoundError
from zerodex.actions.from_grounding import object_trajectory
from zerodex.actions.keyframes import Keyframe, smooth_keyframes
from zerodex.actions.store import BUILTIN_DIR, ActionStore, action_toml, load_action, save_action
from zerodex.actions.tool_use import tool_use_trajectory
from zerodex.actions.trajectory import TRANSFER, NoTrajectory, ObjectTrajectory
from zerodex.actions.transfer import transfer_trajectory

__all__ = [
    "BUILTIN_CATEGORIES",
    "BUILTIN_DIR",
    "DEMO_RATE_HZ",
    "TRANSFER",
    "ActionError",
    "ActionFileError",
    "ActionNotFoundError",
    "ActionStore",
    "AlignedAction",
    "Reach",
    "AtomicAction",
    "Keyframe",
    "NoTrajectory",
    "ObjectTrajectory",
    "action_toml",
    "align_action",
    "hammer_demo",
    "levelling_rotation",
    "load_action",
    "object_trajectory",
    "pour_demo",
    "relative_to_start",
    "save_action",
    "smooth_keyframes",
    "sweep_demo",
    "tool_use_trajectory",
    "transfer_trajectory",
    "validated_poses",
    "wok_toss_demo",
]
