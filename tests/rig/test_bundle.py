import numpy as np
from scipy.spatial.transform import Rotation

from zerodex.rig.bundle import CameraModel, Observation, bundle_adjust, project_cam


def _T(rotvec, t):
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    T[:3, 3] = t
    return T


def test_projection_matches_opencv_with_distortion():
    import cv2

    rng = np.random.default_rng(0)
    pts = rng.uniform([-0.3, -0.2, 0.8], [0.3, 0.2, 1.5], (50, 3))
    K = np.array([[800.0, 0, 640], [0, 810.0, 480], [0, 0, 1]])
    dist = np.array([-0.1, 0.05, 0.001, -0.002, 0.01])
    ref, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K, dist)
    intr = np.tile([800.0, 810.0, 640.0, 480.0, *dist], (50, 1))
    assert np.max(np.abs(project_cam(pts, intr) - ref.reshape(-1, 2))) < 1e-9


def _synthetic(rng):
    grid = np.array([[x, y, 0.0] for x in np.arange(0, 0.3, 0.05) for y in np.arange(0, 0.2, 0.05)])
    T_cam_ref = np.stack([np.eye(4), _T([0.0, 0.5, 0.0], [-0.5, 0.0, 0.1]), _T([0.0, -0.4, 0.1], [0.45, 0.05, 0.05])])
    T_ref_board = np.stack([_T(rng.normal(0, 0.3, 3), [rng.uniform(-0.2, 0.0), rng.uniform(-0.1, 0.0), rng.uniform(0.9, 1.1)]) for _ in range(5)])
    K = np.array([[900.0, 0, 640], [0, 900.0, 480], [0, 0, 1]])
    cams = [CameraModel(K, np.zeros(4)) for _ in range(3)]
    obs = []
    for c in range(3):
        for f in range(5):
            T = T_cam_ref[c] @ T_ref_board[f]
            p = grid @ T[:3, :3].T + T[:3, 3]
            obs.append(Observation(c, f, grid, project_cam(p, np.tile([900.0, 900.0, 640.0, 480.0, 0, 0, 0, 0], (len(p), 1)))))
    return T_cam_ref, T_ref_board, cams, obs


def test_bundle_adjustment_recovers_perturbed_poses_and_intrinsics_exactly():
    rng = np.random.default_rng(1)
    T_cam_ref, T_ref_board, cams, obs = _synthetic(rng)
    noisy_c = np.stack([T_cam_ref[0]] + [T @ _T(rng.normal(0, 0.01, 3), rng.normal(0, 0.01, 3)) for T in T_cam_ref[1:]])
    noisy_f = np.stack([T @ _T(rng.normal(0, 0.01, 3), rng.normal(0, 0.01, 3)) for T in T_ref_board])
    start = [CameraModel(np.array([[880.0, 0, 630], [0, 890.0, 470], [0, 0, 1]]), np.zeros(4)) for _ in cams]
    res = bundle_adjust(noisy_c, noisy_f, start, obs, reference=0)
    assert res.success and res.rms_px() < 1e-6
    assert np.allclose(res.T_cam_ref, T_cam_ref, atol=1e-7)
    assert all(np.allclose(m.K, cams[0].K, atol=1e-5) for m in res.cameras)


def test_huber_loss_keeps_an_outlier_corner_from_pulling_the_poses():
    rng = np.random.default_rng(2)
    T_cam_ref, T_ref_board, cams, obs = _synthetic(rng)
    bad = obs[4]
    uv = bad.uv_px.copy()
    uv[0] += [40.0, -30.0]
    obs[4] = Observation(bad.camera, bad.frame, bad.points_board_m, uv)
    res = bundle_adjust(T_cam_ref.copy(), T_ref_board.copy(), cams, obs, reference=0, refine_intrinsics=False)
    assert np.abs(res.T_cam_ref[1:, :3, 3] - T_cam_ref[1:, :3, 3]).max() < 2e-4
    assert np.linalg.norm(res.residuals_px, axis=1).max() > 40.0
