"""The seed key: scenario, episode seed and rounded poses decide the draws; rendering does not."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zerodex.geometry.se3 import T_from_R_t, quat_wxyz_to_matrix
from zerodex.sim.sim_vlm.answering import answer_query
from zerodex.sim.sim_vlm.errors import SimVLMError
from zerodex.sim.sim_vlm.profile import load_profile
from zerodex.sim.sim_vlm.seed_key import (
    POSITION_PRECISION_M,
    QUATERNION_PRECISION,
    SeedKey,
    rounded_pose,
)
from zerodex.sim.sim_vlm.truth import LabelledView, SimTruth
from zerodex.vlm.queries import (
    Marker,
    QueryImage,
    RayVoteQuery,
    RolesPlanQuery,
    ViewPointsQuery,
    point_targets_from_plan,
)

from .sim_vlm_toy import PICK_TASK, TOY_PARTS, build_truth, toy_cameras

DEFAULT = load_profile("default")
HARD = load_profile("hard")
PERFECT = load_profile("perfect")


def pose(q_wxyz, t) -> np.ndarray:
    return T_from_R_t(quat_wxyz_to_matrix(np.asarray(q_wxyz, dtype=np.float64)), np.asarray(t, dtype=np.float64))


def img(view: str, overlay: str | None = None) -> QueryImage:
    return QueryImage(view, pixels=np.zeros((4, 4, 3), np.uint8), overlay=overlay)


def all_answers(truth: SimTruth, profile, seed: int) -> list:
    """Plan, then every view's points and a ray vote: each kind that draws."""
    plan = answer_query(truth, profile, seed, RolesPlanQuery(instruction="x", images=tuple(img(v) for v in truth.view_names)))
    targets = point_targets_from_plan(plan)
    out: list = [plan]
    for view in truth.view_names:
        out.append(answer_query(truth, profile, seed, ViewPointsQuery(instruction="x", images=(img(view),), targets=targets)))
        markers = tuple(Marker(index=i, yx_1000=[100.0 * i, 50.0 * i + 20.0]) for i in range(1, 9))
        vote = RayVoteQuery(instruction="x", images=(img(view, "markers"),), target=targets[0], markers=markers, top_m=3)
        out.append(answer_query(truth, profile, seed, vote))
    return out


def with_views(truth: SimTruth, views: tuple[LabelledView, ...]) -> SimTruth:
    return SimTruth(views, truth.objects, truth.task, source=truth.source, seed_key=truth.seed_key)


# ---------------------------------------------------------------------------- rounding


def test_q_and_minus_q_give_the_same_key():
    q = np.array([0.3, -0.5, 0.7, 0.2])
    q /= np.linalg.norm(q)
    T = pose(q, [0.1, 0.2, 0.8])
    assert rounded_pose(T) == rounded_pose(pose(-q, [0.1, 0.2, 0.8]))
    # w = 0 (a half turn): matrix_to_quat's sign is then arbitrary, the key's is not
    half_turn = pose([0.0, 0.0, 0.6, 0.8], [0.0, 0.0, 0.0])
    _, quat = rounded_pose(half_turn)
    assert quat[0] == 0 and quat[1] == 0 and quat[2] > 0


@given(
    q=st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda v: np.linalg.norm(v) > 0.1),
    t=st.lists(st.floats(-2, 2), min_size=3, max_size=3),
)
@settings(max_examples=200, deadline=None)
def test_rounding_is_sign_invariant_and_within_the_stated_precision(q, t):
    q = np.asarray(q) / np.linalg.norm(q)
    pos, quat = rounded_pose(pose(q, t))
    assert (pos, quat) == rounded_pose(pose(-q, t))
    assert np.max(np.abs(np.asarray(pos) * POSITION_PRECISION_M - t)) <= POSITION_PRECISION_M / 2 + 1e-12
    q_key = np.asarray(quat) * QUATERNION_PRECISION
    assert min(np.max(np.abs(q_key - q)), np.max(np.abs(q_key + q))) <= QUATERNION_PRECISION / 2 + 1e-9


def test_key_ignores_sub_precision_changes_and_changes_beyond_it():
    base = SeedKey("s", 3, {"mug": pose([1, 0, 0, 0], [0.1232, 0.0, 0.7504])})
    jitter = SeedKey("s", 3, {"mug": pose([1.0, 2e-4, 0, 0], [0.1234, 0.0001, 0.7503])})
    assert jitter.digest == base.digest
    moved = SeedKey("s", 3, {"mug": pose([1, 0, 0, 0], [0.1232 + 2 * POSITION_PRECISION_M, 0.0, 0.7504])})
    turned = SeedKey("s", 3, {"mug": pose([np.cos(0.005), 0, 0, np.sin(0.005)], [0.1232, 0.0, 0.7504])})
    other_seed = SeedKey("s", 4, base.T_world_obj)
    other_scenario = SeedKey("t", 3, base.T_world_obj)
    renamed = SeedKey("s", 3, {"cup": base.T_world_obj["mug"]})
    digests = {k.digest for k in (base, moved, turned, other_seed, other_scenario, renamed)}
    assert len(digests) == 6


def test_key_does_not_depend_on_object_order():
    a = {"a": pose([1, 0, 0, 0], [0, 0, 0]), "b": pose([1, 0, 0, 0], [1, 0, 0])}
    assert SeedKey("s", 0, a).digest == SeedKey("s", 0, dict(reversed(list(a.items())))).digest


def test_bad_poses_are_refused():
    with pytest.raises(SimVLMError, match="4x4"):
        SeedKey("s", 0, {"mug": np.eye(3)})
    with pytest.raises(SimVLMError, match="integer"):
        SeedKey("s", 0.5, {})  # type: ignore[arg-type]
    mirror = np.diag([1.0, 1.0, -1.0, 1.0])
    with pytest.raises(SimVLMError, match="reflection"):
        rounded_pose(mirror)


# ---------------------------------------------------------------------------- draws


def test_changed_label_maps_with_the_same_poses_keep_every_draw(toy_truth):
    """A new renderer (other anti-aliasing, a robot arm passing by) changes label maps, not poses:
    the answers' noise must stay, so only the aimed pixels may move."""
    perturbed = []
    for view in toy_truth.views:
        labels = view.labels.copy()
        labels[:12, :] = 0  # a strip of the image re-rendered as background
        labels[-6:, -40:] = 5  # and a sliver of the box drawn where the table was
        perturbed.append(LabelledView(view.camera, labels))
    other = with_views(toy_truth, tuple(perturbed))
    assert other.seed_key.digest == toy_truth.seed_key.digest
    for seed in range(5):
        assert all_answers(other, HARD, seed) == all_answers(toy_truth, HARD, seed)


def test_an_object_moved_beyond_the_precision_redraws_and_the_same_seed_repeats(toy_truth):
    from dataclasses import replace

    dx = 3 * POSITION_PRECISION_M
    moved_parts = tuple(replace(p, centre_world=(p.centre_world[0] + dx, *p.centre_world[1:])) if p.object_name == "tray_0" else p for p in TOY_PARTS)
    moved = build_truth(toy_cameras(), moved_parts, task=PICK_TASK)
    assert moved.seed_key.digest != toy_truth.seed_key.digest
    # the mug did not move and the tray only slightly: same aims for the mug, other noise
    q = ViewPointsQuery(instruction="x", images=(img("front"),), targets=point_targets_from_plan(all_answers(toy_truth, PERFECT, 0)[0]))
    differ = sum(answer_query(moved, DEFAULT, s, q) != answer_query(toy_truth, DEFAULT, s, q) for s in range(5))
    assert differ == 5
    for seed in range(3):
        assert all_answers(build_truth(toy_cameras(), task=PICK_TASK), DEFAULT, seed) == all_answers(toy_truth, DEFAULT, seed)
    assert all_answers(toy_truth, DEFAULT, 0) != all_answers(toy_truth, DEFAULT, 1)


def test_answers_do_not_depend_on_call_order(toy_truth):
    plan = all_answers(toy_truth, PERFECT, 0)[0]
    targets = point_targets_from_plan(plan)
    queries = [ViewPointsQuery(instruction="x", images=(img(v),), targets=targets) for v in toy_truth.view_names]
    forward = [answer_query(toy_truth, HARD, 7, q) for q in queries]
    rebuilt = build_truth(toy_cameras(), task=PICK_TASK)
    backward = [answer_query(rebuilt, HARD, 7, q) for q in reversed(queries)]
    assert forward == backward[::-1]
