import numpy as np
import pytest

from zerodex.actions import ActionStore, align_action, tool_use_trajectory
from zerodex.actions.transfer import LIFT_CLEARANCE_M

from .conftest import box_object, straight_action


def test_the_skills_samples_and_timing_lie_inside_the_binding_range():
    action = straight_action(length_m=0.2, rate_hz=50.0)
    tool = box_object("tool", (0.04, 0.04, 0.04), (0.0, -0.3, 0.0))
    wall = box_object("wall", (0.05, 0.3, 0.2), (0.0, -0.1, 0.0))
    X_app, X_term = np.array([0.1, 0.1, 0.05]), np.array([0.1, 0.3, 0.05])
    traj = tool_use_trajectory(action, X_app, X_term, tool, [wall])
    aligned = align_action(action, X_app, X_term, tool.T_world_obj)
    a, b = traj.binding_range
    assert b - a == action.n_samples and traj.dt_s == pytest.approx(action.dt_s)
    assert np.allclose(traj.T_world_obj[a:b], aligned.T_world_obj)
    assert [p[0] for p in traj.phases] == ["lift", "carry", "lower", "skill", "put_down"]
    assert traj.phase("skill") == (a, b) and traj.kind == "push" and traj.release_at_end
    assert np.allclose(traj.T_world_obj[0], tool.T_world_obj)
    # the free phases clear the wall's top by the clearance (the frame is at the box's bottom)
    la, lb = traj.phase("carry")
    assert np.all(traj.T_world_obj[la:lb, 2, 3] >= 0.2 + LIFT_CLEARANCE_M - 1e-9)
    # put down where it lay, 1 cm up, in its original orientation
    assert np.allclose(traj.T_world_obj[-1, :3, 3], tool.T_world_obj[:3, 3] + [0, 0, 0.01])
    steps = np.linalg.norm(np.diff(traj.T_world_obj[:, :3, 3], axis=0), axis=1)
    assert steps.max() <= max(0.25 * traj.dt_s, float(np.max(np.linalg.norm(np.diff(aligned.T_world_obj[:, :3, 3], axis=0), axis=1)))) + 1e-9


def test_a_hold_plan_ends_at_the_skills_last_pose_without_release():
    action = straight_action(length_m=0.2, rate_hz=50.0)
    tool = box_object("tool", (0.04, 0.04, 0.04), (0.0, -0.3, 0.0))
    traj = tool_use_trajectory(action, np.array([0.1, 0.1, 0.05]), np.array([0.1, 0.3, 0.05]), tool, put_down=False)
    assert traj.binding_range[1] == traj.n_samples and not traj.release_at_end
    assert traj.phases[-1][0] == "skill"


def test_a_builtin_pour_holds_over_the_mug_tilted():
    pour = ActionStore.builtin().get("pour")
    kettle = box_object("kettle", (0.15, 0.15, 0.2), (0.0, -0.2, 0.0), category="kettle")
    mug = box_object("mug", (0.08, 0.08, 0.1), (0.1, 0.1, 0.0), category="mug")
    opening = np.array([0.1, 0.1, 0.1])
    traj = tool_use_trajectory(pour, opening, None, kettle, [mug], put_down=False)
    aligned = align_action(pour, opening, None, kettle.T_world_obj)
    assert np.allclose(aligned.anchors_world[1], opening)
    tilt = np.degrees(np.arccos(traj.T_world_obj[-1, 2, 2]))
    assert tilt == pytest.approx(55.0, abs=0.5)


def test_a_skill_starting_straight_above_the_tool_is_reached_by_one_vertical_lift():
    action = straight_action(length_m=0.2, rate_hz=50.0)
    tool = box_object("tool", (0.04, 0.04, 0.04), (0.1, 0.1, 0.0))
    wall = box_object("wall", (0.05, 0.3, 0.2), (0.4, 0.1, 0.0))
    X_app = np.array([0.1, 0.1, 0.08])  # 8 cm straight above where the tool lies
    traj = tool_use_trajectory(action, X_app, np.array([0.3, 0.1, 0.08]), tool, [wall], put_down=False)
    assert [p[0] for p in traj.phases] == ["lift", "skill"]
    a, b = traj.phase("lift")
    xy = traj.T_world_obj[a:traj.binding_range[0] + 1, :2, 3]
    assert np.allclose(xy, xy[0], atol=1e-9)  # straight up: no travel-height detour over the wall
    assert traj.T_world_obj[:traj.binding_range[0] + 1, 2, 3].max() == pytest.approx(0.08)
