"""The support plane: closed-form heights in the object frame, bad input, and the template sampler
dropping every candidate whose hand would reach into the table."""

import numpy as np
import pytest

from tests.grasp.helpers import CAN_HEIGHT_M, can_object, can_side_region, wrap_pose
from zerodex.grasp.errors import GraspError
from zerodex.grasp.hand_model import command_from_normalized
from zerodex.grasp.scene import GraspScene
from zerodex.grasp.support import SupportPlane
from zerodex.grasp.template import TemplateSettings, sample_template_grasps


def _rot_x(deg):
    a = np.radians(deg)
    T = np.eye(4)
    T[1:3, 1:3] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
    return T


def test_the_world_table_in_the_object_frame_has_closed_form_heights():
    T = _rot_x(90.0)
    T[:3, 3] = [0.3, -0.1, 0.80]
    plane = SupportPlane.from_world(T, top_z_m=0.75, clearance_m=0.004)
    assert np.allclose(plane.normal_obj, [0.0, 1.0, 0.0])  # world up is the object's +y after 90 deg about x
    # object point p -> world z = 0.80 + (R p)_z = 0.80 + p_y: 5 cm above the table at p = 0
    assert plane.height_m(np.zeros(3))[0] == pytest.approx(0.05)
    assert plane.height_m([[0.0, -0.05, 0.3]])[0] == pytest.approx(0.0, abs=1e-12)
    assert plane.clears(0.004) and not plane.clears(0.0039)


@pytest.mark.parametrize("kwargs,match", [
    ({"normal_obj": [0.0, 0.0, 0.0], "offset_m": 0.0}, "non-zero"),
    ({"normal_obj": [0.0, 0.0, 1.0], "offset_m": np.nan}, "finite"),
    ({"normal_obj": [0.0, 0.0, 1.0], "offset_m": 0.0, "clearance_m": -0.001}, "clearance"),
])
def test_a_bad_plane_names_the_field(kwargs, match):
    with pytest.raises(GraspError, match=match):
        SupportPlane(**kwargs)


def test_the_lowest_hand_point_is_the_lowest_hull_vertex():
    scene = GraspScene(can_object())
    scene.set_grasp(wrap_pose(), command_from_normalized(np.zeros(6)))
    points = scene.hand_points_obj()
    plane = SupportPlane([0.0, 0.0, 1.0], -CAN_HEIGHT_M / 2)
    assert scene.lowest_hand_height_m(plane) == pytest.approx(points[:, 2].min() + CAN_HEIGHT_M / 2)
    lifted = wrap_pose()
    lifted[2, 3] += 0.02
    scene.set_grasp(lifted, command_from_normalized(np.zeros(6)))
    assert scene.lowest_hand_height_m(plane) == pytest.approx(points[:, 2].min() + CAN_HEIGHT_M / 2 + 0.02)


def test_the_template_keeps_no_candidate_that_reaches_into_the_table():
    obj = can_object()
    p, n = can_side_region(obj)
    keep = p[:, 2] < -0.01  # the band's lower part: the wraps there reach under the can's foot
    settings = TemplateSettings(surface_points=2, max_validations=0, thumb_rotations_01=(0.6,))
    table = SupportPlane([0.0, 0.0, 1.0], -CAN_HEIGHT_M / 2 + 0.02)  # a table 2 cm above the can's foot
    free = sample_template_grasps(GraspScene(obj), p[keep], n[keep], settings)
    on_table = sample_template_grasps(GraspScene(obj), p[keep], n[keep], settings, support=table)
    assert on_table.support_rejected > 0 and len(on_table.grasps) < len(free.grasps)
    scene = GraspScene(obj)
    for g in on_table.grasps:  # open, and closed to first contact (or to the table top)
        for q in (g.q_pregrasp_rad, g.q_grasp_rad):
            scene.set_grasp(g.T_obj_palm, q)
            assert scene.lowest_hand_height_m(table) >= table.clearance_m - 1e-9


def test_a_finger_that_reaches_the_support_first_stops_on_it():
    from zerodex.grasp.closing import close_fingers

    scene = GraspScene(can_object())
    T = wrap_pose(angle_deg=60.0)
    q_open = command_from_normalized(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.6]))
    # "up" along the palm's -y and -z (its back, the thumb's side): the closing fingers come down
    # towards a plane across it, 2 cm past where the open hand reaches
    up = -(T[:3, 1] + T[:3, 2]) / np.sqrt(2.0)
    free = close_fingers(scene, T, q_open)
    scene.set_fingers(free.q_grasp_rad)
    closed_low = (scene.hand_points_obj() @ up).min()
    scene.set_grasp(T, q_open)
    open_low = (scene.hand_points_obj() @ up).min()
    assert closed_low < open_low - 0.01
    plane = SupportPlane(up, 0.5 * (open_low + closed_low) - 0.006, clearance_m=0.006)
    blocked = close_fingers(scene, T, q_open, support=plane)
    scene.set_fingers(blocked.q_grasp_rad)
    assert scene.lowest_hand_height_m(plane) >= plane.clearance_m - 1e-9  # stopped on it
    assert scene.lowest_hand_height_m(plane) <= plane.clearance_m + 0.01  # and not far above it
    assert len(blocked.touched) < len(free.touched)
