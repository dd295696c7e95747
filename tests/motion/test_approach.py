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
