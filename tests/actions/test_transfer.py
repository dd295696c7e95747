import numpy as np
import pytest

from zerodex.actions import ActionError, transfer_trajectory
from zerodex.actions.transfer import LIFT_CLEARANCE_M, RELEASE_HEIGHT_M, object_bounds_world

from .conftest import box_object


def test_transfer_clears_every_obstacle_and_ends_above_the_place():
    obj = box_object("cube", (0.05, 0.05, 0.05), (0.0, -0.2, 0.0))
    tall = box_object("tall", (0.08, 0.08, 0.30), (0.0, 0.0, 0.0))
    traj = transfer_trajectory(obj, np.array([0.0, 0.2]), 0.02, [tall])
    z_bottom = traj.T_world_obj[:, 2, 3]  # the frame is at the cube's bottom
    xy = traj.T_world_obj[:, :2, 3]
    over_tall = np.all(np.abs(xy - [0.0, 0.0]) < 0.04 + 0.025 + 1e-9, axis=1)
    assert over_tall.any()
    assert np.all(z_bottom[over_tall] >= 0.30 + LIFT_CLEARANCE_M - 1e-9)
    assert np.allclose(traj.T_world_obj[-1, :3, 3], [0.0, 0.2, 0.02 + RELEASE_HEIGHT_M])
    assert np.allclose(traj.T_world_obj[:, :3, :3], obj.T_world_obj[:3, :3])
    assert traj.kind == "transfer" and traj.binding_range is None and traj.release_at_end
    assert [p[0] for p in traj.phases] == ["lift", "carry", "lower"]
    steps = np.linalg.norm(np.diff(traj.T_world_obj[:, :3, 3], axis=0), axis=1)
    assert steps.max() <= 0.25 * 0.05 + 1e-9


def test_transfer_lift_is_vertical_first():
    obj = box_object("cube", (0.05, 0.05, 0.05), (0.1, -0.2, 0.0))
    traj = transfer_trajectory(obj, np.array([0.1, 0.2]), 0.0)
    a, b = traj.phase("lift")
    assert np.allclose(traj.T_world_obj[a:b, :2, 3], [0.1, -0.2])
    assert traj.T_world_obj[b - 1, 2, 3] >= object_bounds_world(obj)[1][2] + LIFT_CLEARANCE_M - 0.05 - 1e-9


def test_transfer_rejects_a_bad_place():
    obj = box_object("cube", (0.05, 0.05, 0.05), (0.0, 0.0, 0.0))
    with pytest.raises(ActionError, match="place_xy_world"):
        transfer_trajectory(obj, np.array([np.nan, 0.0]), 0.0)


def test_the_carry_clears_what_it_passes_over_not_what_stands_beside_the_way_nor_its_own_top():
    from zerodex.actions.transfer import obstacles_under_path

    obj = box_object("pot", (0.2, 0.2, 0.15), (0.0, -0.3, 0.0))
    beside = box_object("bottle", (0.06, 0.06, 0.30), (0.25, 0.0, 0.0))   # 0.15 m off the way, taller than all
    under = box_object("stove", (0.2, 0.2, 0.08), (0.0, 0.0, 0.0))         # on the way
    traj = transfer_trajectory(obj, np.array([0.0, 0.3]), 0.0, [beside, under])
    z = traj.T_world_obj[:, 2, 3]  # the frame is at the pot's bottom
    assert z.max() == pytest.approx(0.08 + LIFT_CLEARANCE_M)  # over the stove, not over the bottle or its own top
    assert [o.name for o in obstacles_under_path(obj, obj.T_world_obj, traj.T_world_obj[-1], [beside, under])] == ["stove"]
    # nothing on the way: lifted by the clearance alone
    alone = transfer_trajectory(obj, np.array([0.0, 0.3]), 0.0, [beside])
    assert alone.T_world_obj[:, 2, 3].max() == pytest.approx(LIFT_CLEARANCE_M)
    # an object turning on its way sweeps more than its ends: a long bar turned a quarter over a post
    bar = box_object("bar", (0.6, 0.04, 0.04), (0.0, 0.0, 0.0))
    post = box_object("post", (0.04, 0.04, 0.2), (0.2, 0.2, 0.0))
    T_to = bar.T_world_obj.copy()
    T_to[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    assert [o.name for o in obstacles_under_path(bar, bar.T_world_obj, T_to, [post])] == ["post"]
    assert obstacles_under_path(bar, bar.T_world_obj, bar.T_world_obj, [post]) == []
