import numpy as np

from zerodex.bench.motion_problems import RELEASE_HEIGHT_M, scenario_problem, top_down_candidates
from tests.motion.helpers import box_object


def test_scenario_problem_moves_the_target_from_its_pose_to_above_the_destination():
    p = scenario_problem("throw_away_trash", 100)
    assert p.object_name == "trash" and p.destination == "bin"
    by_name = {o.name: o for o in p.known}
    assert np.allclose(p.T_world_obj_traj[0], by_name["trash"].T_world_obj)
    bin_top = by_name["bin"].mesh_world().vertices[:, 2].max()
    trash_low = (by_name["trash"].mesh_world().vertices[:, 2] - by_name["trash"].T_world_obj[2, 3]).min()
    end = p.T_world_obj_traj[-1]
    assert end[2, 3] + trash_low > bin_top + RELEASE_HEIGHT_M - 1e-6
    steps = np.linalg.norm(np.diff(p.T_world_obj_traj[:, :3, 3], axis=0), axis=1)
    assert steps.max() <= 0.25 * p.dt_s + 1e-9
    assert len(p.candidates) == 16


def test_grasps_from_above_face_the_object_and_keep_the_fingers_off_the_table():
    obj = box_object("b", (0.1, 0.0, 0.80), (0.05, 0.05, 0.10))
    for g in top_down_candidates(obj, table_top_z_m=0.75):
        T_world_palm = obj.T_world_obj @ g.T_obj_palm
        to_centre = obj.T_world_obj[:3, 3] - T_world_palm[:3, 3]
        assert to_centre @ T_world_palm[:3, 2] > 0  # the palm faces the object
        assert T_world_palm[2, 3] >= 0.75 + 0.02


def test_tool_skills_start_and_end_at_rest_and_return_the_object_above_its_rest():
    from zerodex.bench.motion_problems import TOOL_SKILLS, tool_trajectory, transfer_trajectory
    from zerodex.actions import transfer_trajectory as actions_transfer

    obj = box_object("cup", (0.1, 0.0, 0.80), (0.06, 0.06, 0.10))
    for skill in TOOL_SKILLS:
        tool = tool_trajectory(obj, skill, table_top_z_m=0.75)
        T = tool.T_world_obj_traj
        a, b = tool.binding_range
        assert 0 < a < b < len(T)
        assert np.allclose(T[0], obj.T_world_obj)
        assert np.allclose(T[-1][:3, 3], obj.T_world_obj[:3, 3] + [0, 0, RELEASE_HEIGHT_M])
        p = T[a:b, :3, 3]
        step = np.linalg.norm(np.diff(p, axis=0), axis=1)
        assert step[0] < 0.01 and step[-1] < 0.02, skill  # the skill starts and ends slow
        assert np.all(T[a:b, 2, 3] - 0.05 > 0.75), skill  # the cup's bottom stays above the table
    rot = tool_trajectory(obj, "pour", 0.75).T_world_obj_traj
    tilt = np.degrees(np.arccos(np.clip(rot[:, 2, 2], -1, 1))).max()
    assert 85.0 < tilt <= 90.0 + 1e-6
    # One copy of the transfer: the bench's is the actions package's.
    others = []
    assert np.allclose(transfer_trajectory(obj, np.array([0.3, 0.2]), 0.75, others),
                       actions_transfer(obj, np.array([0.3, 0.2]), 0.75, others).T_world_obj)


def test_a_held_object_whose_own_path_meets_an_obstacle_is_named_and_what_it_rests_on_is_not():
    from zerodex.bench.motion_problems import held_path_obstacles
    from tests.motion.helpers import TABLE_TOP_Z_M, planning_model, table

    z = TABLE_TOP_Z_M + 0.05  # a 10 cm cup resting on the table
    cup = box_object("cup", (0.10, -0.15, z), (0.06, 0.06, 0.10))
    post = box_object("post", (0.10, 0.05, z), (0.04, 0.04, 0.10), fixed=True)
    model = planning_model([table(), cup, post])

    def slide(dy: float, lift: float) -> np.ndarray:
        """Up by `lift`, along +y by `dy`, and back down to the table (1 cm steps)."""
        T = np.repeat(cup.T_world_obj[None], 1, axis=0)
        pts = [(0, 0, h) for h in np.arange(0.0, lift + 1e-9, 0.01)]
        pts += [(0, y, lift) for y in np.arange(0.01, dy + 1e-9, 0.01)]
        pts += [(0, dy, h) for h in np.arange(lift, -1e-9, -0.01)]
        out = np.repeat(T, len(pts), axis=0).copy()
        out[:, :3, 3] += np.array(pts)
        return out

    low = held_path_obstacles(model, "cup", slide(0.30, 0.02))  # 2 cm up: through the post
    assert set(low) == {"post"} and low["post"] > 1
    assert held_path_obstacles(model, "cup", slide(0.30, 0.15)) == {}  # lifted over it: clear
    assert held_path_obstacles(model, "cup", slide(0.10, 0.0)) == {}  # dragged on the table, short of it
