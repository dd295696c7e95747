import numpy as np
import pytest

from tests.grasp.helpers import can_object, wrap_pose
from zerodex.grasp.closing import ClosingSettings, close_fingers
from zerodex.grasp.hand_model import HandModel, command_from_normalized, command_limits_rad
from zerodex.grasp.scene import GraspScene


@pytest.fixture(scope="module")
def scene():
    return GraspScene(can_object(), HandModel.load())


def test_fingers_stop_at_first_contact_without_penetrating(scene):
    T = wrap_pose(60.0, 0.01)
    settings = ClosingSettings()
    r = close_fingers(scene, T, command_from_normalized(np.array([0, 0, 0, 0, 0, 0.3])), settings)
    assert "thumb" in r.touched and len(r.touched) >= 3
    scene.set_grasp(T, r.q_grasp_rad)
    lim = command_limits_rad()
    for finger, dof in (("index", 3), ("middle", 2), ("ring", 1), ("thumb", 4)):
        if finger not in r.touched:
            continue
        assert 0.0 < scene.finger_distance(finger) < 0.002
        q = r.q_grasp_rad.copy()
        q[dof] = min(q[dof] + 2 * settings.resolution_rad, lim[dof, 1])
        scene.set_fingers(q)
        assert scene.finger_distance(finger) <= 0.0  # a little further closed would touch
    assert np.all(r.q_squeeze_rad >= r.q_grasp_rad) and np.all(r.q_squeeze_rad <= lim[:, 1])


def test_a_finger_with_nothing_to_touch_closes_fully(scene):
    T = wrap_pose(60.0, 0.01)
    T[:3, 3] += np.array([0.3, 0.0, 0.0])  # far from the can
    r = close_fingers(scene, T, np.zeros(6))
    assert r.touched == ()
    assert np.allclose(r.q_grasp_rad[:5], command_limits_rad()[:5, 1])
