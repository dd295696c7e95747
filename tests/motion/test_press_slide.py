"""The press on a flat object's top and the drag along the table: geometry and inputs (the drag
in physics is tested end to end in tests/cli/test_motion_cli.py)."""

import numpy as np
import pytest
import trimesh

from zerodex.grasp.hand_model import HandModel
from zerodex.known_objects import KnownObject
from zerodex.motion.errors import MotionError
from zerodex.motion.press_slide import (
    MIN_PRESSING_FINGERS,
    PRESS_DEPTH_M,
    press_candidate,
    slide_trajectory,
)


@pytest.fixture(scope="module")
def hand():
    return HandModel.load()


def _slab(thickness_m=0.008, yaw_deg=20.0):
    T = np.eye(4)
    a = np.radians(yaw_deg)
    T[:3, :3] = [[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]]
    T[:3, 3] = (0.15, -0.2, 0.75 + thickness_m / 2)
    return KnownObject("trash", "wrapper", trimesh.creation.box((0.11, 0.06, thickness_m)), T)


def test_the_drag_moves_the_object_along_the_line_and_keeps_its_orientation():
    T0 = _slab().T_world_obj
    traj = slide_trajectory(T0, (0, -2), 0.12, speed_m_s=0.05, dt_s=0.02)
    assert np.allclose(traj[0], T0) and np.allclose(traj[-1][:3, 3], T0[:3, 3] + (0, -0.12, 0))
    assert np.allclose(traj[:, :3, :3], T0[:3, :3])
    step = np.linalg.norm(np.diff(traj[:, :3, 3], axis=0), axis=1)
    assert step[0] < 1e-4 and step[-1] < 1e-4  # it starts and stops smoothly
    assert step.max() <= 1.5 * 0.05 * 0.02 + 1e-12  # the smoothstep peaks at 1.5 x the mean speed
    assert len(traj) == int(np.ceil(0.12 / 0.05 / 0.02)) + 1


def test_the_press_puts_at_least_two_fingertips_on_the_top_and_commands_them_past_it(hand):
    slab = _slab()
    c = press_candidate(hand, slab, (1, 0))
    T_world_palm = slab.T_world_obj @ c.T_obj_palm
    top = slab.mesh_world().vertices[:, 2].max()
    pressing = [i for i in range(4) if c.hand_closed_rad[i] > 0]
    assert len(pressing) >= MIN_PRESSING_FINGERS and c.hand_closed_rad[4:].tolist() == [0.0, 0.0]
    pressed = hand.fingertips_world(T_world_palm, c.hand_closed_rad)
    opened = hand.fingertips_world(T_world_palm, c.hand_open_rad)
    for i in pressing:
        assert pressed[i, 2] <= top - PRESS_DEPTH_M + 1e-3  # past the top by the depth (the scan's step)
        assert pressed[i, 2] > top - PRESS_DEPTH_M - 5e-3
        assert opened[i, 2] > top  # the pregrasp is clear of it
    centre = slab.T_world_obj[:3, 3]
    assert np.linalg.norm(pressed[pressing, :2].mean(axis=0) - centre[:2]) < 0.03  # over its middle
    assert T_world_palm[2, 2] < -0.8  # the palm faces down, pitched
    assert T_world_palm[:2, 0] @ (1, 0) > 0  # the fingers point the way asked


def test_a_thin_object_is_pressed_no_deeper_than_it_is_thick(hand):
    slab = _slab(thickness_m=0.003)
    c = press_candidate(hand, slab, (1, 0))
    pressed = hand.fingertips_world(slab.T_world_obj @ c.T_obj_palm, c.hand_closed_rad)
    table = 0.75
    assert all(pressed[i, 2] > table - 1e-3 for i in range(4) if c.hand_closed_rad[i] > 0)  # 1 mm deep at most


def test_bad_inputs_are_motion_errors(hand):
    with pytest.raises(MotionError, match="direction_world"):
        slide_trajectory(np.eye(4), (0, 0), 0.1)
    with pytest.raises(MotionError, match="distance"):
        slide_trajectory(np.eye(4), (1, 0), -0.1)
    with pytest.raises(MotionError, match="fingers_world"):
        press_candidate(hand, _slab(), (0, 0))
    with pytest.raises(MotionError, match="pitch_deg"):
        press_candidate(hand, _slab(), (1, 0), pitch_deg=95.0)
    with pytest.raises(MotionError, match="fingertips reach"):
        press_candidate(hand, _slab(), (1, 0), lower_m=0.0, depth_m=0.2)


def test_a_press_on_the_table_is_let_go_only_with_tips_at_release(hand):
    from zerodex.execution.support import settle_on_supports
    from zerodex.motion import Infeasible, ManipulationSettings, build_planning_model, plan_manipulation
    from zerodex.motion.press_slide import SLIDE_DT_S
    from zerodex.sim.env import SimEnv

    with SimEnv("throw_away_trash", 1, views=1) as env:
        known, _ = settle_on_supports(env.known_objects())
        q0, T_base = env.robot_state().q_arm_rad, env.T_world_base()
    wrapper = next(k for k in known if k.name == "trash")
    candidate = press_candidate(hand, wrapper, (1, 0))
    traj = slide_trajectory(wrapper.T_world_obj, (0, -1), 0.06)
    model = build_planning_model(list(known), T_base, supports=("table",))
    strict = plan_manipulation(model, "trash", candidate, traj, SLIDE_DT_S, q0, ManipulationSettings())
    assert isinstance(strict, Infeasible) and strict.segment == "release" and "table" in strict.reason
    plan = plan_manipulation(model, "trash", candidate, traj, SLIDE_DT_S, q0, ManipulationSettings(tips_at_release=True))
    assert not isinstance(plan, Infeasible), plan
    assert [s.kind for s in plan.segments][-3:] == ["release", "retreat", "return"]


def test_edge_drags_end_past_an_edge_shortest_or_nearest_a_point_first():
    from zerodex.motion.press_slide import EDGE_OVERHANG_M, edge_drags

    T = np.eye(4)
    T[:3, 3] = (0.0, 0.0, 0.73)
    table = KnownObject("table", "table", trimesh.creation.box((1.2, 0.9, 0.04)), T, fixed=True)  # y edges at +-0.45
    slab = _slab(yaw_deg=0.0)  # centred at (0.15, -0.2), 6 cm across y
    drags = edge_drags(slab, table)
    assert [round(float(d[1]), 6) for d in drags] == sorted(round(float(d[1]), 6) for d in drags)
    direction, distance = drags[0]
    assert np.allclose(direction, (0, -1)) and distance == pytest.approx(0.45 - 0.2 - 0.03 + min(EDGE_OVERHANG_M, 0.02))
    ends = [slab.T_world_obj[:2, 3] + d * s for d, s in drags]
    assert all(abs(abs(e[1]) - (0.45 - 0.03 + 0.02)) < 1e-9 for e in ends)  # every end 2 cm over an edge
    base = (-0.40, 0.0)
    near = edge_drags(slab, table, toward_xy=base)
    first_end = slab.T_world_obj[:2, 3] + near[0][0] * near[0][1]
    assert np.linalg.norm(first_end - base) == pytest.approx(min(np.linalg.norm(e - base) for e in ends))
    assert first_end[0] < 0.15 - 0.3  # the drag that ends nearest the base, along the edge towards it
