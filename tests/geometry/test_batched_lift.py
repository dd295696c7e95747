"""The batched robust lift: per point the same result as `robust_lift` (outliers, nulls, the angle
floor, distortion), view-order and block-size independence, failures and bad inputs."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zerodex.geometry import (
    BatchLiftResult,
    Camera,
    GeometryError,
    Rig,
    T_world_cam_look_at,
    accepted,
    intrinsics_from_vertical_fov,
    robust_lift,
    robust_lift_batch,
)
from zerodex.geometry import batched_lift
from zerodex.geometry.batched_lift import STATUS_NO_PAIR_IN_FRONT, STATUS_OK, STATUS_TOO_FEW_VIEWS


def random_rig(rng, views, distorted=False, stereo=False):
    """`views` cameras around a table at random azimuths, heights and fields of view; optionally
    with lens distortion and with the first two a narrow stereo pair."""
    cams = []
    for i in range(views):
        width, height = (640, 480) if rng.random() < 0.7 else (1280, 720)
        K = intrinsics_from_vertical_fov(width, height, np.deg2rad(rng.uniform(45.0, 70.0)))
        azimuth = rng.uniform(0.0, 2 * np.pi)
        radius = rng.uniform(0.8, 1.5)
        eye = np.array([radius * np.cos(azimuth), radius * np.sin(azimuth), rng.uniform(0.3, 1.0)])
        if stereo and i == 1:
            eye = cams[0].T_world_cam[:3, 3] + rng.uniform(-0.06, 0.06, 3)
        dist = (rng.uniform(-0.3, 0.1), rng.uniform(-0.05, 0.1), 0.0, 0.0, 0.0) if distorted and rng.random() < 0.5 else ()
        target = rng.uniform([-0.05, -0.05, 0.05], [0.05, 0.05, 0.15])
        cams.append(Camera(f"cam{i}", K, width, height, T_world_cam_look_at(eye, target), np.array(dist, float)))
    return Rig(tuple(cams))


def random_observations(rng, rig, n_points, sigma_px, outlier_p, null_p):
    """(N, V, 2) answers: noisy projections of table points, some replaced by uniform pixels
    (wrong answers), some by NaN (null answers)."""
    points = np.column_stack([rng.uniform(-0.2, 0.2, n_points), rng.uniform(-0.2, 0.2, n_points), rng.uniform(0.0, 0.3, n_points)])
    uv = np.stack([cam.project_points(points) for cam in rig], axis=1) + rng.normal(0.0, sigma_px, (n_points, len(rig), 2))
    draw = rng.random((n_points, len(rig)))
    for v, cam in enumerate(rig):
        wrong = draw[:, v] < outlier_p
        uv[wrong, v] = rng.uniform([0, 0], [cam.width, cam.height], (int(wrong.sum()), 2))
    uv[draw > 1.0 - null_p] = np.nan
    return points, uv


def single_lifts(rig, uv, **kwargs):
    out = []
    for row in uv:
        obs = {cam.name: (None if np.isnan(row[v, 0]) else row[v]) for v, cam in enumerate(rig)}
        out.append(robust_lift(rig, obs, **kwargs))
    return out


def assert_same_lift(single, batched):
    assert single.ok == batched.ok
    assert single.reason == batched.reason
    assert single.null_views == batched.null_views and single.outlier_views == batched.outlier_views
    assert single.support_views == batched.support_views and single.support == batched.support
    assert single.seed_pair == batched.seed_pair
    assert single.num_observed == batched.num_observed and single.num_views == batched.num_views
    assert dict(single.thresholds_px) == pytest.approx(dict(batched.thresholds_px), abs=1e-12)
    assert set(single.errors_px) == set(batched.errors_px)
    for name, error in single.errors_px.items():
        assert batched.errors_px[name] == pytest.approx(error, abs=1e-6)
    if single.ok:
        assert np.linalg.norm(single.point_world - batched.point_world) < 1e-9
        assert abs(single.triangulation_angle_deg - batched.triangulation_angle_deg) < 1e-9


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    views=st.integers(2, 7),
    sigma_px=st.floats(0.5, 8.0),  # noise-free answers tie every pair to rounding: any seed is right
    outlier_p=st.floats(0.0, 0.5),
    null_p=st.floats(0.0, 0.4),
    distorted=st.booleans(),
    stereo=st.booleans(),
    min_angle_deg=st.sampled_from([0.0, 5.0, 10.0, 30.0]),
)
def test_every_point_matches_the_single_point_lift(seed, views, sigma_px, outlier_p, null_p, distorted, stereo, min_angle_deg):
    rng = np.random.default_rng(seed)
    rig = random_rig(rng, views, distorted=distorted, stereo=stereo and views >= 3)
    _, uv = random_observations(rng, rig, 24, sigma_px, outlier_p, null_p)
    batch = robust_lift_batch(rig, uv, min_angle_deg=min_angle_deg)
    assert len(batch) == 24
    for i, single in enumerate(single_lifts(rig, uv, min_angle_deg=min_angle_deg)):
        assert_same_lift(single, batch.lift_result(i))
        assert bool(batch.accepted(0.5, min_angle_deg)[i]) == accepted(single, 0.5, min_angle_deg)


def test_clean_answers_lift_to_the_points():
    rng = np.random.default_rng(100)
    rig = random_rig(rng, 5)
    points, uv = random_observations(rng, rig, 200, 0.0, 0.0, 0.0)
    batch = robust_lift_batch(rig, uv)
    assert np.all(batch.ok) and np.all(batch.support == 5)
    assert np.max(np.linalg.norm(batch.points_world - points, axis=1)) < 1e-9
    assert np.all(batch.accepted(1.0))


def test_result_does_not_depend_on_the_view_order_or_the_block_size(monkeypatch):
    rng = np.random.default_rng(101)
    rig = random_rig(rng, 6, distorted=True)
    _, uv = random_observations(rng, rig, 60, 4.0, 0.3, 0.2)
    base = robust_lift_batch(rig, uv, min_angle_deg=10.0)
    perm = rng.permutation(6)
    shuffled = robust_lift_batch(Rig(tuple(rig.cameras[i] for i in perm)), uv[:, perm], min_angle_deg=10.0)
    # Matrix products of other sizes may round differently (BLAS kernels): agreement to rounding.
    np.testing.assert_allclose(base.points_world, shuffled.points_world, rtol=0, atol=1e-12)
    assert np.array_equal(base.inliers[:, perm], shuffled.inliers)
    names = np.array(rig.names)
    assert np.array_equal(names[base.seed_pairs[base.ok]], np.array(shuffled.camera_names)[shuffled.seed_pairs[shuffled.ok]])
    monkeypatch.setattr(batched_lift, "_BLOCK_ENTRIES", 1)  # one point per block
    one_by_one = robust_lift_batch(rig, uv, min_angle_deg=10.0)
    np.testing.assert_allclose(base.points_world, one_by_one.points_world, rtol=0, atol=1e-12)
    np.testing.assert_allclose(base.errors_px, one_by_one.errors_px, rtol=0, atol=1e-8)
    assert np.array_equal(base.inliers, one_by_one.inliers) and np.array_equal(base.seed_pairs, one_by_one.seed_pairs)


def test_the_angle_floor_picks_the_wide_pair_over_the_stereo_pair():
    # The closed-form case of test_robust_lift: the left and right rays meet exactly at a point
    # 55 cm off the target; left and side agree on the target.
    K = intrinsics_from_vertical_fov(640, 480, np.deg2rad(60))
    target = np.array([0.0, 0.0, 0.1])
    left = Camera("left", K, 640, 480, T_world_cam_look_at(np.array([-0.04, -1.0, 0.4]), target))
    right = Camera("right", K, 640, 480, T_world_cam_look_at(np.array([0.04, -1.0, 0.4]), target))
    side = Camera("side", K, 640, 480, T_world_cam_look_at(np.array([0.9, -0.3, 0.5]), target))
    ray = target - left.T_world_cam[:3, 3]
    wrong = target - 0.55 * ray / np.linalg.norm(ray)
    uv = np.stack([left.project_points(target[None])[0], right.project_points(wrong[None])[0], side.project_points(target[None])[0] + [3.0, 0.0]])[None]
    plain = robust_lift_batch([left, right, side], uv)
    floored = robust_lift_batch([left, right, side], uv, min_angle_deg=10.0)
    assert plain.seed_pairs[0].tolist() == [0, 1] and np.linalg.norm(plain.points_world[0] - wrong) < 1e-6
    assert not plain.accepted(0.5, 10.0)[0]
    assert floored.seed_pairs[0].tolist() == [0, 2] and np.linalg.norm(floored.points_world[0] - target) < 0.01
    assert floored.accepted(0.5, 10.0)[0] and floored.triangulation_angle_deg[0] > 60.0


def test_points_with_fewer_than_two_answers_or_no_pair_in_front_fail():
    rng = np.random.default_rng(102)
    rig = random_rig(rng, 3)
    points, uv = random_observations(rng, rig, 3, 0.0, 0.0, 0.0)
    uv[0, 1:] = np.nan  # one answer
    uv[1, :] = np.nan  # none
    batch = robust_lift_batch(rig, uv)
    assert batch.status.tolist() == [STATUS_TOO_FEW_VIEWS, STATUS_TOO_FEW_VIEWS, STATUS_OK]
    assert np.all(np.isnan(batch.points_world[:2])) and np.all(np.isnan(batch.errors_px[:2]))
    assert batch.support[:2].tolist() == [0, 0] and not batch.accepted(0.0)[:2].any()
    assert "at least two" in batch.lift_result(0).reason
    assert batch.lift_result(-1).ok
    # Both cameras moved behind the point along their axes: no pair triangulates in front.
    moved = []
    for cam in rig.cameras[:2]:
        T = cam.T_world_cam.copy()
        T[:3, 3] = 2 * points[2] - T[:3, 3]
        moved.append(cam.with_pose(T))
    behind = robust_lift_batch(moved, uv[2:, :2])
    assert behind.status.tolist() == [STATUS_NO_PAIR_IN_FRONT]
    assert "in front" in behind.lift_result(0).reason


def test_an_empty_batch_and_read_only_arrays():
    rig = random_rig(np.random.default_rng(103), 4)
    empty = robust_lift_batch(rig, np.zeros((0, 4, 2)))
    assert isinstance(empty, BatchLiftResult) and len(empty) == 0 and empty.points_world.shape == (0, 3)
    _, uv = random_observations(np.random.default_rng(104), rig, 5, 1.0, 0.0, 0.0)
    batch = robust_lift_batch(rig, uv)
    with pytest.raises(ValueError):
        batch.points_world[0, 0] = 1.0
    with pytest.raises(GeometryError, match="out of range"):
        batch.lift_result(5)


def test_bad_inputs_raise():
    rig = random_rig(np.random.default_rng(105), 3)
    good = np.zeros((2, 3, 2))
    with pytest.raises(GeometryError, match=r"shape \(N, 3, 2\)"):
        robust_lift_batch(rig, np.zeros((2, 2, 2)))
    partial = good.copy()
    partial[1, 2, 0] = np.nan
    with pytest.raises(GeometryError, match="point 1, camera 'cam2'"):
        robust_lift_batch(rig, partial)
    infinite = good.copy()
    infinite[0, 0, 1] = np.inf
    with pytest.raises(GeometryError, match="point 0, camera 'cam0'"):
        robust_lift_batch(rig, infinite)
    with pytest.raises(GeometryError, match="duplicate camera name 'cam0'"):
        robust_lift_batch([rig["cam0"], rig["cam0"]], np.zeros((1, 2, 2)))
    with pytest.raises(GeometryError, match="epsilon"):
        robust_lift_batch(rig, good, epsilon_px=0.0)
    with pytest.raises(GeometryError, match="min_angle_deg"):
        robust_lift_batch(rig, good, min_angle_deg=180.0)
    with pytest.raises(GeometryError, match="tau_frac"):
        robust_lift_batch(rig, good).accepted(2.0)
