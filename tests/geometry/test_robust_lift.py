"""The robust lift: consensus over view pairs, outlier and null views, acceptance, order invariance."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from zerodex.geometry import (
    Camera,
    GeometryError,
    Rig,
    T_world_cam_look_at,
    intrinsics_from_vertical_fov,
)
from zerodex.geometry.robust_lift import (
    DEFAULT_EPSILON_PX_AT_640X480,
    accepted,
    robust_lift,
)


def ring_rig(n, size=(640, 480), dist=()):
    K = intrinsics_from_vertical_fov(size[0], size[1], np.deg2rad(55.0))
    K[0, 2], K[1, 2] = (size[0] - 1) / 2, (size[1] - 1) / 2
    cams = []
    for i in range(n):
        angle = 2 * np.pi * i / n + 0.2
        eye = np.array([1.1 * np.cos(angle), 1.1 * np.sin(angle), 0.7 + 0.05 * i])
        cams.append(Camera(f"view{i}", K, size[0], size[1], T_world_cam_look_at(eye, [0.0, 0.0, 0.1]), np.array(dist, float)))
    return Rig(tuple(cams))


def exact_observations(rig, point):
    return {cam.name: cam.project_points(point)[0] for cam in rig}


POINT = np.array([0.06, -0.04, 0.15])


def test_exact_answers_lift_to_the_point_with_full_support():
    rig = ring_rig(4)
    result = robust_lift(rig, exact_observations(rig, POINT))
    assert result.ok
    assert np.allclose(result.point_world, POINT, atol=1e-9)
    assert result.support == 4 and result.support_views == rig.names
    assert result.outlier_views == () and result.null_views == ()
    assert max(result.errors_px.values()) < 1e-6
    assert result.num_observed == result.num_views == 4
    assert accepted(result) and result.is_accepted(1.0)


def test_lift_recovers_the_point_with_40_percent_outlier_views():
    rig = ring_rig(5)
    rng = np.random.default_rng(7)
    obs = {name: uv + rng.normal(0.0, 2.0, 2) for name, uv in exact_observations(rig, POINT).items()}
    obs["view1"] = np.array([30.0, 450.0])  # gross outliers: wrong object
    obs["view3"] = np.array([600.0, 40.0])
    result = robust_lift(rig, obs)
    assert result.support == 3
    assert result.outlier_views == ("view1", "view3")
    assert result.support_views == ("view0", "view2", "view4")
    assert np.linalg.norm(result.point_world - POINT) < 0.01
    assert result.errors_px["view1"] > DEFAULT_EPSILON_PX_AT_640X480
    assert accepted(result)  # 3 >= 0.5 * 5
    assert not accepted(result, tau_frac=0.8)
    assert result.refined


def test_refinement_uses_only_inliers_and_beats_the_seed_candidate():
    rig = ring_rig(6)
    rng = np.random.default_rng(1)
    obs = {name: uv + rng.normal(0.0, 3.0, 2) for name, uv in exact_observations(rig, POINT).items()}
    obs["view5"] = np.array([100.0, 100.0])
    result = robust_lift(rig, obs)
    inliers = [rig[n] for n in result.support_views]
    from zerodex.geometry.triangulation import triangulate

    reference = triangulate(inliers, np.stack([obs[c.name] for c in inliers]))
    assert result.support_views == tuple(f"view{i}" for i in range(5))
    assert np.allclose(result.point_world, reference.point_world, atol=1e-7)


def test_null_and_missing_views_are_skipped():
    rig = ring_rig(5)
    obs = exact_observations(rig, POINT)
    obs["view0"] = None
    del obs["view4"]
    result = robust_lift(rig, obs)
    assert result.null_views == ("view0", "view4")
    assert result.num_observed == 3 and result.num_views == 5
    assert set(result.errors_px) == {"view1", "view2", "view3"}
    assert np.allclose(result.point_world, POINT, atol=1e-9)
    assert accepted(result)  # 3 >= 2.5
    obs["view1"] = None
    two = robust_lift(rig, obs)
    assert two.support == 2 and not accepted(two)  # 2 < 0.5 * 5


def test_fewer_than_two_answers_yield_a_failed_result():
    rig = ring_rig(3)
    obs = {"view0": exact_observations(rig, POINT)["view0"], "view1": None}
    result = robust_lift(rig, obs)
    assert not result.ok and result.point_world is None
    assert result.support == 0 and not accepted(result)
    assert "at least two" in result.reason


def test_lift_never_counts_a_view_the_point_is_behind():
    rig = ring_rig(3)
    obs = exact_observations(rig, POINT)
    cam = rig["view2"]
    # Move view2 behind the point along its axis, keeping its answer: the point is behind it now.
    T = cam.T_world_cam.copy()
    T[:3, 3] = 2 * POINT - T[:3, 3]
    moved = Rig((rig["view0"], rig["view1"], cam.with_pose(T)))
    result = robust_lift(moved, obs)
    assert result.support_views == ("view0", "view1")
    assert result.errors_px["view2"] == float("inf")
    assert np.allclose(result.point_world, POINT, atol=1e-9)


def test_no_pair_in_front_of_its_cameras_fails():
    rig = ring_rig(2)
    obs = exact_observations(rig, POINT)
    moved = []
    for cam in rig:
        T = cam.T_world_cam.copy()
        T[:3, 3] = 2 * POINT - T[:3, 3]
        moved.append(cam.with_pose(T))
    result = robust_lift(moved, obs)
    assert not result.ok
    assert "in front" in result.reason


def test_threshold_scales_with_image_diagonal():
    small, large = ring_rig(6), ring_rig(6, size=(1280, 960))
    small_result = robust_lift(small, exact_observations(small, POINT))
    large_result = robust_lift(large, exact_observations(large, POINT))
    assert small_result.thresholds_px["view0"] == pytest.approx(20.0)
    assert large_result.thresholds_px["view0"] == pytest.approx(40.0)
    # A 35 px miss is an outlier at 640x480 but an inlier at 1280x960 (worth 17.5 px there).
    for rig, expect in ((small, 5), (large, 6)):
        obs = exact_observations(rig, POINT)
        obs["view0"] = obs["view0"] + [35.0, 0.0]
        assert robust_lift(rig, obs).support == expect


@pytest.mark.parametrize("truth_noise_px, wrong_noise_px", [(0.3, 6.0), (6.0, 0.3)])
def test_ties_in_support_go_to_the_lower_inlier_error(truth_noise_px, wrong_noise_px):
    # Four answers split 2 + 2 between two different 3D points: both pairs' candidates have
    # support 2, and the pair whose answers agree more tightly wins.
    from zerodex.geometry.triangulation import triangulate

    rig = ring_rig(4)
    truth = exact_observations(rig, POINT)
    other = np.array([-0.15, 0.12, 0.05])
    wrong = exact_observations(rig, other)
    rng = np.random.default_rng(5)
    obs = {
        "view0": truth["view0"] + rng.normal(0, truth_noise_px, 2),
        "view2": truth["view2"] + rng.normal(0, truth_noise_px, 2),
        "view1": wrong["view1"] + rng.normal(0, wrong_noise_px, 2),
        "view3": wrong["view3"] + rng.normal(0, wrong_noise_px, 2),
    }
    pair_error = {
        pair: triangulate([rig[n] for n in pair], np.stack([obs[n] for n in pair])).reprojection_errors_px.sum()
        for pair in (("view0", "view2"), ("view1", "view3"))
    }
    result = robust_lift(rig, obs)
    assert result.support == 2
    assert result.support_views == min(pair_error, key=pair_error.get)
    expected_point = POINT if truth_noise_px < wrong_noise_px else other
    assert np.linalg.norm(result.point_world - expected_point) < 0.02


@given(perm=st.permutations(list(range(6))), seed=st.integers(0, 2**16))
def test_lift_is_invariant_to_view_order(perm, seed):
    rig = ring_rig(6)
    rng = np.random.default_rng(seed)
    obs = {name: uv + rng.normal(0.0, 4.0, 2) for name, uv in exact_observations(rig, POINT).items()}
    for name in rng.choice(rig.names, size=2, replace=False):
        obs[str(name)] = rng.uniform([0, 0], [640, 480])
    if rng.random() < 0.3:
        obs["view0"] = None
    base = robust_lift(rig, obs)
    shuffled_rig = Rig(tuple(rig.cameras[i] for i in perm))
    shuffled_obs = {rig.names[i]: obs[rig.names[i]] for i in reversed(perm)}
    other = robust_lift(shuffled_rig, shuffled_obs)
    assert np.array_equal(base.point_world, other.point_world)
    assert base.support_views == other.support_views
    assert dict(base.errors_px) == dict(other.errors_px)


def test_unknown_camera_and_bad_pixels_raise():
    rig = ring_rig(2)
    with pytest.raises(GeometryError, match="no camera named 'nope'"):
        robust_lift(rig, {"nope": (1.0, 2.0)})
    with pytest.raises(GeometryError, match="view1.*finite"):
        robust_lift(rig, {"view0": (1.0, 2.0), "view1": (np.nan, 3.0)})
    with pytest.raises(GeometryError, match="epsilon"):
        robust_lift(rig, {}, epsilon_px=0.0)
    with pytest.raises(GeometryError, match="tau_frac"):
        accepted(robust_lift(rig, {}), tau_frac=1.5)


def test_distorted_views_are_undistorted_before_the_consensus():
    rig = ring_rig(3, dist=(-0.25, 0.07, 0.0, 0.0, 0.0))
    result = robust_lift(rig, exact_observations(rig, POINT))
    assert result.support == 3
    assert np.allclose(result.point_world, POINT, atol=1e-8)


def test_narrow_baseline_agreement_is_not_accepted_with_an_angle_floor():
    from zerodex.geometry import Camera, T_world_cam_look_at, intrinsics_from_vertical_fov
    from zerodex.geometry.robust_lift import accepted, robust_lift

    K = intrinsics_from_vertical_fov(640, 480, np.deg2rad(60))
    target = np.array([0.0, 0.0, 0.0])
    left = Camera("left", K, 640, 480, T_world_cam_look_at(np.array([-0.05, -1.0, 0.3]), target))
    right = Camera("right", K, 640, 480, T_world_cam_look_at(np.array([0.05, -1.0, 0.3]), target))
    side = Camera("side", K, 640, 480, T_world_cam_look_at(np.array([1.0, 0.0, 0.3]), target))
    obs = {c.name: c.project_points(target[None])[0] for c in (left, right)}
    obs["side"] = None
    lift = robust_lift([left, right, side], obs)
    assert 5.0 < lift.triangulation_angle_deg < 6.5
    assert accepted(lift, 0.5) and not accepted(lift, 0.5, min_angle_deg=10.0)
    obs["side"] = side.project_points(target[None])[0]
    wide = robust_lift([left, right, side], obs)
    assert wide.triangulation_angle_deg > 60 and accepted(wide, 0.5, min_angle_deg=10.0)


# --- the triangulation-angle floor applied while scoring ----------------------------------------
def stereo_and_side_rig(half_baseline_m=0.04):
    """A stereo pair 1 m in front of the target (rays about 4.5 degrees apart) and one side view."""
    K = intrinsics_from_vertical_fov(640, 480, np.deg2rad(60))
    left = Camera("left", K, 640, 480, T_world_cam_look_at(np.array([-half_baseline_m, -1.0, 0.4]), STEREO_TARGET))
    right = Camera("right", K, 640, 480, T_world_cam_look_at(np.array([half_baseline_m, -1.0, 0.4]), STEREO_TARGET))
    side = Camera("side", K, 640, 480, T_world_cam_look_at(np.array([0.9, -0.3, 0.5]), STEREO_TARGET))
    return left, right, side


STEREO_TARGET = np.array([0.0, 0.0, 0.1])


def stereo_misfit_observations(cams, depth_offset_m, side_offset_px):
    """Left and side see the target (side off by `side_offset_px`); right sees the point
    `depth_offset_m` along the left ray towards the left camera. The left and right rays then meet
    exactly at that wrong point (zero error, support 2), while the left + side candidate has support
    2 with a small error: the error tie-break alone picks the narrow pair."""
    left, right, side = cams
    ray = STEREO_TARGET - left.T_world_cam[:3, 3]
    wrong = STEREO_TARGET - depth_offset_m * ray / np.linalg.norm(ray)
    obs = {
        "left": left.project_points(STEREO_TARGET[None])[0],
        "right": right.project_points(wrong[None])[0],
        "side": side.project_points(STEREO_TARGET[None])[0] + np.asarray(side_offset_px, float),
    }
    return obs, wrong


def test_angle_floor_picks_the_wide_pair_where_the_error_tie_break_picks_the_stereo_pair():
    cams = stereo_and_side_rig()
    obs, wrong = stereo_misfit_observations(cams, 0.55, (3.0, 0.0))
    plain = robust_lift(cams, obs)
    assert plain.seed_pair == ("left", "right") and plain.support_views == ("left", "right")
    assert np.linalg.norm(plain.point_world - wrong) < 1e-6  # 55 cm off the target
    assert plain.triangulation_angle_deg < 10.0 and not accepted(plain, 0.5, min_angle_deg=10.0)

    floored = robust_lift(cams, obs, min_angle_deg=10.0)
    assert floored.seed_pair == ("left", "side") and floored.support_views == ("left", "side")
    assert floored.outlier_views == ("right",)
    assert np.linalg.norm(floored.point_world - STEREO_TARGET) < 0.01
    assert floored.triangulation_angle_deg > 60.0
    assert accepted(floored, 0.5, min_angle_deg=10.0)


@given(
    depth_offset_m=st.floats(0.45, 0.7),
    side_dir=st.floats(0.0, 2 * np.pi),
    side_px=st.floats(0.5, 4.0),
    min_angle_deg=st.floats(15.0, 40.0),  # the narrow pair spans at most 13 degrees at its wrong point
)
def test_angle_floor_recovers_the_target_from_any_narrow_misfit(depth_offset_m, side_dir, side_px, min_angle_deg):
    cams = stereo_and_side_rig()
    obs, _ = stereo_misfit_observations(cams, depth_offset_m, side_px * np.array([np.cos(side_dir), np.sin(side_dir)]))
    lift = robust_lift(cams, obs, min_angle_deg=min_angle_deg)
    assert "side" in lift.support_views and lift.support == 2
    assert np.linalg.norm(lift.point_world - STEREO_TARGET) < 0.015  # 4 px at 1 m: about 1 cm
    assert lift.triangulation_angle_deg >= min_angle_deg and accepted(lift, 0.5, min_angle_deg=min_angle_deg)


def test_among_equal_support_a_wide_seed_beats_a_narrow_one():
    # All three views agree (support 3 for every pair, every inlier set spans the side view); the
    # floor prefers a seed pair whose own rays are wide. Refined on the same inliers, the point is
    # the same as without the floor.
    cams = stereo_and_side_rig()
    rng = np.random.default_rng(3)
    obs = {c.name: c.project_points(STEREO_TARGET[None])[0] + rng.normal(0.0, 1.0, 2) for c in cams}
    plain = robust_lift(cams, obs)
    floored = robust_lift(cams, obs, min_angle_deg=10.0)
    assert plain.support == floored.support == 3
    assert "side" in floored.seed_pair
    assert np.allclose(floored.point_world, plain.point_world, atol=1e-6)


@given(seed=st.integers(0, 2**16), min_angle_deg=st.floats(1e-6, 5.0))
def test_a_floor_every_ring_pair_clears_leaves_the_result_unchanged(seed, min_angle_deg):
    # Ring views are 60 degrees apart: every candidate with two or more inliers qualifies, so the
    # ranking reduces to the paper's (support, then error), the behaviour of min_angle_deg = 0.
    rig = ring_rig(6)
    rng = np.random.default_rng(seed)
    obs = {name: uv + rng.normal(0.0, 4.0, 2) for name, uv in exact_observations(rig, POINT).items()}
    for name in rng.choice(rig.names, size=int(rng.integers(0, 4)), replace=False):
        obs[str(name)] = rng.uniform([0, 0], [640, 480])
    if rng.random() < 0.3:
        obs["view0"] = None
    base = robust_lift(rig, obs)
    floored = robust_lift(rig, obs, min_angle_deg=min_angle_deg)
    assert np.array_equal(base.point_world, floored.point_world)
    assert base.seed_pair == floored.seed_pair and base.support_views == floored.support_views
    assert dict(base.errors_px) == dict(floored.errors_px)
    assert base.triangulation_angle_deg == floored.triangulation_angle_deg


@given(perm=st.permutations(list(range(5))), seed=st.integers(0, 2**16), min_angle_deg=st.floats(0.0, 60.0))
def test_lift_with_an_angle_floor_is_invariant_to_view_order(perm, seed, min_angle_deg):
    left, right, side = stereo_and_side_rig()
    ring = ring_rig(2).cameras
    cams = (left, right, side) + ring
    rng = np.random.default_rng(seed)
    obs = {c.name: c.project_points(STEREO_TARGET[None])[0] + rng.normal(0.0, 5.0, 2) for c in cams}
    for name in rng.choice([c.name for c in cams], size=2, replace=False):
        obs[str(name)] = rng.uniform([0, 0], [640, 480])
    base = robust_lift(cams, obs, min_angle_deg=min_angle_deg)
    shuffled = tuple(cams[i] for i in perm)
    other = robust_lift(shuffled, {c.name: obs[c.name] for c in reversed(shuffled)}, min_angle_deg=min_angle_deg)
    assert np.array_equal(base.point_world, other.point_world)
    assert base.support_views == other.support_views and base.seed_pair == other.seed_pair
    assert base.triangulation_angle_deg == other.triangulation_angle_deg


@pytest.mark.parametrize("bad", [-1.0, 180.0, float("nan")])
def test_a_bad_angle_floor_raises(bad):
    with pytest.raises(GeometryError, match="min_angle_deg"):
        robust_lift(ring_rig(2), {}, min_angle_deg=bad)
