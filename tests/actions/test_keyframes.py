import numpy as np
import pytest

from zerodex.actions import ActionError, Keyframe, smooth_keyframes
from zerodex.actions.keyframes import pose, rot_z


def test_minimum_jerk_segment_starts_and_ends_at_rest():
    frames = [Keyframe(0.0, pose(np.eye(3), [0, 0, 0])), Keyframe(1.0, pose(rot_z(1.0), [0.1, 0, 0]))]
    T = smooth_keyframes(frames, 100.0)
    assert T.shape == (101, 4, 4)
    x = T[:, 0, 3]
    assert x[0] == 0 and x[-1] == pytest.approx(0.1)
    v = np.diff(x) * 100
    assert v[0] < 0.01 and v[-1] < 0.01
    assert v.max() == pytest.approx(1.875 * 0.1, rel=0.02)  # the minimum-jerk peak 15/8 D/T
    assert np.allclose(T[50, :3, :3], rot_z(0.5), atol=1e-9)


def test_a_keyframe_velocity_is_kept():
    frames = [Keyframe(0.0, pose(np.eye(3), [0, 0, 0.1])), Keyframe(0.2, pose(np.eye(3), [0, 0, 0.0]), (0, 0, -0.8)),
              Keyframe(0.4, pose(np.eye(3), [0, 0, -0.01]))]
    T = smooth_keyframes(frames, 1000.0)
    vz = np.gradient(T[:, 2, 3], 1e-3)
    assert vz[200] == pytest.approx(-0.8, abs=0.02)


def test_keyframe_times_must_increase():
    with pytest.raises(ActionError, match="increase"):
        smooth_keyframes([Keyframe(0.0, np.eye(4)), Keyframe(0.0, np.eye(4))], 50.0)
