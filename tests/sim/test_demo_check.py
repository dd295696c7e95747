"""sim.demo_check: the drives follow the poses where nothing touches the tool, and bad input is refused."""

import numpy as np
import pytest

from zerodex.sim.demo_check import _rotvec, check_demonstration
from zerodex.sim.errors import SimError
from zerodex.sim.scene import make_scene


def _rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def test_rotvec_of_known_rotations():
    assert np.allclose(_rotvec(_rot_z(0.3)), [0, 0, 0.3])
    assert np.allclose(_rotvec(np.eye(3)), 0)
    assert np.isclose(np.linalg.norm(_rotvec(_rot_z(np.pi))), np.pi)


@pytest.fixture(scope="module")
def lift():
    """The hammer lifted 10 cm straight up in 1 s and turned 0.5 rad about z, in hammer seed 0."""
    scene = make_scene("hammer", 0, n_cameras=1, include_robot=False)
    T0 = scene.world.T_world_obj("hammer")
    scene.close()
    s = np.linspace(0, 1, 51)
    m = s**3 * (10 - 15 * s + 6 * s * s)
    T = np.tile(T0, (51, 1, 1))
    T[:, 2, 3] += 0.10 * m
    T[:, :3, :3] = np.einsum("nij,jk->nik", np.array([_rot_z(0.5 * x) for x in m]), T0[:3, :3])
    return T


@pytest.mark.parametrize("drive, tol_m", [("ideal", 1e-6), ("compliant", 0.01)])
def test_a_drive_follows_the_poses_in_free_space(lift, drive, tol_m):
    scene = make_scene("hammer", 0, n_cameras=1, include_robot=False)
    try:
        result = check_demonstration(scene, "hammer", lift, 50.0, drive, settle_s=0.2)
    finally:
        scene.close()
    T_end = result.history.T_world_obj["hammer"][-1]
    assert np.linalg.norm(T_end[:3, 3] - lift[-1, :3, 3]) < tol_m
    assert np.linalg.norm(_rotvec(T_end[:3, :3] @ lift[-1, :3, :3].T)) < 0.05
    assert result.moved_down_m("peg") < 1e-3  # nothing touched it


def test_bad_input_is_refused(lift):
    scene = make_scene("hammer", 0, n_cameras=1, include_robot=False)
    try:
        with pytest.raises(SimError, match="drive"):
            check_demonstration(scene, "hammer", lift, 50.0, "rigid")
        with pytest.raises(SimError, match="no object"):
            check_demonstration(scene, "anvil", lift, 50.0)
        with pytest.raises(SimError, match="poses"):
            check_demonstration(scene, "hammer", lift[:1], 50.0)
    finally:
        scene.close()
