import numpy as np
import pytest

from zerodex.motion.approach import approach_poses, backed_off, retreat_poses
from zerodex.motion.errors import MotionError


def test_approach_runs_along_the_palm_z_axis_to_the_grasp():
    T = np.eye(4)
    T[:3, :3] = [[1, 0, 0], [0, -1, 0], [0, 0, -1]]  # palm facing down
    T[:3, 3] = (0.1, 0.2, 0.9)
    poses = approach_poses(T, 0.10, 0.01)
    assert len(poses) == 11 and np.allclose(poses[-1], T)
    assert np.allclose(poses[0][:3, 3], (0.1, 0.2, 1.0))  # 10 cm above: backed off against the approach
    assert np.allclose(np.diff(poses[:, 2, 3]), -0.01)
    assert np.allclose(retreat_poses(T, 0.10, 0.01)[0], T)
    assert np.allclose(backed_off(T, 0.0), T)


def test_bad_step_raises():
    with pytest.raises(MotionError):
        approach_poses(np.eye(4), 0.1, 0.0)


def test_a_tilted_approach_backs_off_against_its_direction_in_the_palm_frame():
    T = np.eye(4)
    T[:3, :3] = [[1, 0, 0], [0, -1, 0], [0, 0, -1]]  # palm facing down, fingertips along world +x
    T[:3, 3] = (0.1, 0.2, 0.9)
    d_palm = np.array([np.sin(np.radians(30)), 0.0, np.cos(np.radians(30))])  # tilted towards the fingertips
    poses = approach_poses(T, 0.10, 0.01, direction_palm=2.0 * d_palm)  # any length: normalised
    assert np.allclose(poses[-1], T)
    assert np.allclose(poses[0][:3, 3], T[:3, 3] - 0.10 * (T[:3, :3] @ d_palm))  # drawn back towards the wrist, above
    assert poses[0][0, 3] < T[0, 3] and poses[0][2, 3] > T[2, 3]
    assert all(np.allclose(p[:3, :3], T[:3, :3]) for p in poses)  # orientation kept all the way
    steps = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)
    assert np.allclose(steps, 0.01)
    assert np.allclose(retreat_poses(T, 0.10, 0.01, d_palm)[::-1], poses)


def test_a_zero_or_non_finite_direction_raises():
    for bad in ((0.0, 0.0, 0.0), (np.nan, 0.0, 1.0), (1.0, 0.0)):
        with pytest.raises(MotionError, match="direction_palm"):
            approach_poses(np.eye(4), 0.1, 0.01, direction_palm=np.array(bad))
