"""Physics check of a stored action in its scenario: the action aligned to the scene's true apply
point (the scenario's `tool_action` target, where the simulated VLM's apply point comes from) as the
pipeline aligns it to a lifted one, then driven in the settled scene without the robot
(`sim.demo_check`: ideal or compliant drive) and judged by the scenario's success conditions.

It checks the demonstration, not its execution by the arm and hand (that is `zerodex run`).

    from zerodex.bench.demo_check import check_action
    result = check_action("hammer", 0, ActionStore.builtin().get("hammer"), drive="compliant")
"""

from __future__ import annotations

import numpy as np

from zerodex.actions import AtomicAction, align_action
from zerodex.actions.keyframes import Keyframe, smooth_keyframes
from zerodex.sim.demo_check import DemoCheck, check_demonstration
from zerodex.sim.errors import SimError
from zerodex.sim.scenarios.spec import skill_ends_at_destination

#: The drive each built-in skill is checked with (sim.demo_check): a strike must move the peg by
#: its momentum (compliant); a toss is the grip's own motion (ideal).
DRIVE_OF_CATEGORY = {"hammer": "compliant", "wok_toss": "ideal", "pour": "ideal", "sweep": "ideal"}
#: The way from where the tool lies to the skill's start (`reach_start`): clearance above the higher
#: pose (m), time per leg (s), the hold before the skill (s), and the horizontal distance under which
#: the start counts as straight above the rest (m).
APPROACH_CLEARANCE_M, APPROACH_SEGMENT_S, APPROACH_HOLD_S, STRAIGHT_XY_M = 0.05, 1.0, 0.3, 0.03


def aligned_poses(scene, action: AtomicAction) -> tuple[str, np.ndarray]:
    """The scene's tool and the action's poses in the world, aligned to the scene's true
    `tool_action` target (and towards its true `destination` when the skill carries its target
    there, as the simulated VLM's plan then ends at a WAYPOINT: the sweep into the dustpan) from the
    tool's present pose."""
    tool = (scene.roles.get("tool") or (None,))[0]
    if tool is None:
        raise SimError(f"demo check: scenario {scene.name!r} has no tool")
    targets = scene.targets_world()
    X_app = targets["tool_action"]
    X_term = targets.get("destination") if skill_ends_at_destination(scene.scenario.spec) else None
    T_rest = scene.world.T_world_obj(tool)
    skill = align_action(action, X_app, X_term, T_rest).T_world_obj
    return tool, np.concatenate([reach_start(T_rest, skill[0], action.rate_hz), skill[1:]])


def reach_start(T_rest: np.ndarray, T_start: np.ndarray, rate_hz: float) -> np.ndarray:
    """Poses (at `rate_hz`, the last one `T_start`) that take the tool from where it lies to the
    skill's first pose, as a grip would, so that what the tool carries (the wok's food) comes along:
    straight up when the start lies above the rest (within STRAIGHT_XY_M), else up to APPROACH_CLEARANCE_M
    above the higher of the two, across (turning) and down; APPROACH_SEGMENT_S per leg, minimum jerk,
    then a hold of APPROACH_HOLD_S."""
    top = max(T_rest[2, 3], T_start[2, 3]) + APPROACH_CLEARANCE_M
    if np.linalg.norm(T_start[:2, 3] - T_rest[:2, 3]) < STRAIGHT_XY_M:
        way = [T_rest, T_start]
    else:
        up, over = T_rest.copy(), T_start.copy()
        up[2, 3] = over[2, 3] = top
        way = [T_rest, up, over, T_start]
    frames = [Keyframe(i * APPROACH_SEGMENT_S, T) for i, T in enumerate(way)]
    frames.append(Keyframe(frames[-1].t_s + APPROACH_HOLD_S, T_start))
    return smooth_keyframes(frames, rate_hz)


def check_action(scenario: str, seed: int, action: AtomicAction, drive: str | None = None,
                 time_scale: float = 1.0) -> DemoCheck:
    """Align `action` in `scenario`'s settled scene (seed, no robot) and drive it there.
    `drive`: default by the action's category (DRIVE_OF_CATEGORY, else compliant);
    `time_scale` > 1 plays it that many times slower (a slow press, to show that the speed matters)."""
    from zerodex.sim.scene import make_scene

    scene = make_scene(scenario, seed, n_cameras=1, include_robot=False)
    try:
        tool, T = aligned_poses(scene, action)
        drive = drive or DRIVE_OF_CATEGORY.get(action.category, "compliant")
        return check_demonstration(scene, tool, T, action.rate_hz / float(time_scale), drive)
    finally:
        scene.close()
