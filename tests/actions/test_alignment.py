import numpy as np
import pytest

from zerodex.actions import ActionError, Reach, align_action, levelling_rotation

from .conftest import straight_action, yaw


def _pose(R, t):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


def test_alignment_recovers_a_known_yaw_and_translation():
    action = straight_action(Xs=np.array([0.01, 0.02, 0.03]), Xe=np.array([0.21, -0.05, 0.0]))
    R, t = yaw(0.7), np.array([0.3, -0.1, 0.05])
    X_app, X_term = R @ action.Xs + t, R @ action.Xe + t
    aligned = align_action(action, X_app, X_term, np.eye(4))
    assert np.allclose(aligned.T_world_levelled, _pose(R, t), atol=1e-12)
    assert np.allclose(aligned.T_world_obj, _pose(R, t)[None] @ action.poses, atol=1e-12)
    assert np.allclose(aligned.anchors_world, [X_app, X_term], atol=1e-12)
    assert abs(aligned.length_mismatch_m) < 1e-12 and aligned.end_error_m < 1e-12
    assert aligned.mode == "two_anchor"


def test_alignment_reports_the_length_mismatch_and_never_scales():
    action = straight_action(length_m=0.2)
    X_app, X_term = np.array([0.0, 0.0, 0.1]), np.array([0.0, 0.25, 0.1])
    aligned = align_action(action, X_app, X_term, np.eye(4))
    assert aligned.length_mismatch_m == pytest.approx(0.05)
    assert aligned.alignment.length_ratio == pytest.approx(1.25)
    assert aligned.end_error_m == pytest.approx(0.05)
    steps = np.linalg.norm(np.diff(aligned.T_world_obj[:, :3, 3], axis=0), axis=1)
    assert steps.sum() == pytest.approx(0.2)  # the stored length, not the scene's
    assert np.allclose(aligned.T_world_obj[-1, :3, 3], [0.0, 0.2, 0.1])  # turned onto +y


def test_a_stretched_action_ends_on_the_terminal_point_and_keeps_its_run_up():
    # a run-up of 5 cm behind Xs, then 20 cm beyond it; the scene asks for 30 cm beyond
    poses = np.repeat(np.eye(4)[None], 26, axis=0)
    poses[:, 0, 3] = np.linspace(0.0, 0.25, 26)
    poses[:, 2, 3] = 0.01 * np.sin(np.linspace(0.0, np.pi, 26))  # a small rise across the direction
    action = straight_action(poses=poses, Xs=np.array([0.05, 0.0, 0.0]), Xe=np.array([0.25, 0.0, 0.0]), stretch=True)
    X_app, X_term = np.array([0.1, 0.2, 0.0]), np.array([0.1, 0.5, 0.0])
    aligned = align_action(action, X_app, X_term, np.eye(4))
    assert aligned.stretch_ratio == pytest.approx(1.5)
    assert aligned.end_error_m == pytest.approx(0.0, abs=1e-12)
    assert aligned.length_mismatch_m == pytest.approx(0.1)  # the demonstration's mismatch, still reported
    assert np.allclose(aligned.anchors_world[1], X_term) and np.allclose(aligned.T_world_obj[-1, :3, 3], X_term, atol=1e-12)
    p = aligned.T_world_obj[:, :3, 3]
    assert np.allclose(p[:6, 1], np.linspace(0.15, 0.2, 6))  # the run-up behind X_app unchanged
    assert np.allclose(p[:, 0], 0.1) and np.allclose(p[:, 2], poses[:, 2, 3])  # across and up: unchanged
    assert len(p) == action.n_samples and np.all(np.diff(p[:, 1]) > 0)  # same timing, still monotone
    rigid = align_action(straight_action(poses=poses, Xs=action.Xs, Xe=action.Xe), X_app, X_term, np.eye(4))
    assert rigid.stretch_ratio == 1.0 and rigid.end_error_m == pytest.approx(0.1)


def test_a_stretch_is_bounded_and_the_rest_is_reported_as_end_error():
    action = straight_action(length_m=0.2, stretch=True)
    aligned = align_action(action, np.zeros(3), np.array([0.0, 0.6, 0.0]), np.eye(4))
    assert aligned.stretch_ratio == pytest.approx(2.0)
    assert aligned.end_error_m == pytest.approx(0.2)
    assert any("stretched by 2.00" in note for note in aligned.notes)
    short = align_action(action, np.zeros(3), np.array([0.05, 0.0, 0.0]), np.eye(4))
    assert short.stretch_ratio == pytest.approx(0.5) and short.end_error_m == pytest.approx(0.05)


def test_alignment_keeps_the_up_axis_for_a_sloped_scene_segment():
    action = straight_action()
    aligned = align_action(action, np.zeros(3), np.array([0.1, 0.1, 0.15]), np.eye(4))
    assert np.allclose(aligned.T_world_obj[:, :3, 2], [0.0, 0.0, 1.0])


def test_tilted_tool_is_levelled_to_the_demonstrations_up():
    action = straight_action()
    tilt = np.array([[1, 0, 0], [0, np.cos(0.4), -np.sin(0.4)], [0, np.sin(0.4), np.cos(0.4)]])
    T_now = _pose(yaw(0.3) @ tilt, [0.5, 0.0, 0.0])
    aligned = align_action(action, np.zeros(3), np.array([0.2, 0.0, 0.0]), T_now)
    assert np.allclose(aligned.T_world_obj[0][:3, :3] @ action.up_tool, [0, 0, 1], atol=1e-12)
    R = levelling_rotation(T_now[:3, :3], np.array([0, 0, 1.0]))
    assert np.allclose(R, yaw(0.3), atol=1e-12)  # the least turn: the tilt is undone, the yaw kept


def test_single_anchor_keeps_the_tools_present_heading():
    action = straight_action(single_anchor="end")
    T_now = _pose(yaw(1.0), [0.4, 0.4, 0.0])
    X = np.array([0.1, -0.2, 0.05])
    aligned = align_action(action, X, None, T_now)
    assert aligned.mode == "single_anchor_end" and aligned.length_mismatch_m is None
    assert np.allclose(aligned.anchors_world[1], X)
    assert np.allclose(aligned.T_world_obj[0][:3, :3], yaw(1.0))


def test_a_free_heading_turns_the_held_point_towards_the_arm():
    # a tool held 0.15 m behind its origin (along its -x), pushed along its x; one scene point
    action = straight_action(single_anchor="start", length_m=0.1)
    T_now = np.eye(4)  # heading +x: the handle on the arm's side at -x
    X = np.array([0.4, 0.0, 0.05])
    held_now = np.array([-0.15, 0.0, 0.0])
    base = np.array([-0.4, 0.0, 0.0])
    kept = align_action(action, X, None, T_now, Reach(held_now, base))
    assert np.allclose(kept.T_world_obj[0][:3, :3], np.eye(3)) and "kept" in kept.notes[0]
    # the arm on the other side: the tool is turned round (180 deg) so the handle faces it
    far = align_action(action, X, None, T_now, Reach(held_now, np.array([1.2, 0.0, 0.0])))
    assert np.allclose(far.T_world_obj[0][:3, :3], yaw(np.pi), atol=1e-9) and "turned by 180" in far.notes[0]
    assert np.allclose(far.anchors_world[0], X)  # the anchor still lands on the scene point
    held_world = far.T_world_obj[:, :3, :3] @ held_now + far.T_world_obj[:, :3, 3]
    assert np.all(held_world[:, 0] > X[0])  # the handle on the arm's (+x) side all along
    # an arm at +y: a quarter turn
    side = align_action(action, X, None, T_now, Reach(held_now, np.array([0.4, 1.0, 0.0])))
    assert np.allclose(side.T_world_obj[0][:3, :3], yaw(-np.pi / 2), atol=1e-9)


def test_single_point_is_refused_when_the_action_needs_two():
    with pytest.raises(ActionError, match="needs an apply and a terminal point"):
        align_action(straight_action(), np.zeros(3), None, np.eye(4))


def test_vertical_anchors_are_flagged_degenerate_and_keep_the_heading():
    action = straight_action(Xs=np.array([0, 0, 0.1]), Xe=np.zeros(3))
    aligned = align_action(action, np.array([0.2, 0, 0.1]), np.array([0.2, 0, 0.0]), _pose(yaw(0.5), [0, 0, 0]))
    assert aligned.alignment.degenerate and any("vertical" in n for n in aligned.notes)
    assert np.allclose(aligned.T_world_obj[0][:3, :3], yaw(0.5))


def test_alignment_rejects_coincident_scene_points():
    with pytest.raises(ActionError, match="coincide"):
        align_action(straight_action(), np.zeros(3), np.zeros(3), np.eye(4))


def test_a_free_heading_keeps_the_tool_clear_of_the_robots_base_and_turns_only_as_far_as_reach_needs():
    from zerodex.actions.alignment import BASE_KEEPOUT_M, REACH_COMFORT_M

    # a broom-like bar from its origin back 0.05 m and forward 0.25 m along its x, held 0.15 m forward,
    # pushed 0.1 m along its x; one scene point 0.28 m in front of the base
    action = straight_action(single_anchor="start", length_m=0.1)
    bar = np.array([[x, y, z] for x in (-0.05, 0.25) for y in (-0.02, 0.02) for z in (0.0, 0.04)])
    X = np.array([-0.12, 0.0, 0.05])
    held_now = np.array([0.15, 0.0, 0.0])
    base = np.array([-0.4, 0.0, 0.0])

    def clearances(aligned):
        held = aligned.T_world_obj[:, :3, :3] @ held_now + aligned.T_world_obj[:, :3, 3]
        tool = np.einsum("nij,vj->nvi", aligned.T_world_obj[:, :3, :3], bar) + aligned.T_world_obj[:, None, :3, 3]
        return (np.linalg.norm(held[:, :2] - base[:2], axis=1).max(),
                np.linalg.norm(tool[..., :2] - base[:2], axis=2).min())

    # the present heading keeps the held point in reach and the bar clear of the base: kept (bringing
    # the held point nearest, the tool would be turned round and pushed through the base)
    kept = align_action(action, X, None, np.eye(4), Reach(held_now, base, bar))
    assert np.allclose(kept.T_world_obj[0][:3, :3], np.eye(3)) and "kept" in kept.notes[0]
    far, near = clearances(kept)
    assert far <= REACH_COMFORT_M and near >= BASE_KEEPOUT_M
    # the arm on the far side: turned, by the least turn that brings the held point within reach
    other = np.array([0.2, -0.6, 0.0])
    turned = align_action(action, X, None, np.eye(4), Reach(held_now, other, bar))
    assert "turned" in turned.notes[0]
    held = turned.T_world_obj[:, :3, :3] @ held_now + turned.T_world_obj[:, :3, 3]
    assert np.linalg.norm(held[:, :2] - other[:2], axis=1).max() <= REACH_COMFORT_M + 1e-9
    yaw_taken = np.arctan2(turned.T_world_obj[0][1, 0], turned.T_world_obj[0][0, 0])
    for smaller in np.radians(np.arange(0, abs(np.degrees(yaw_taken)) - 4.9, 5.0)):  # no lesser turn would do
        for sign in (1.0, -1.0):
            R = np.eye(4)
            R[:3, :3] = yaw(sign * smaller)
            R[:3, 3] = X - R[:3, :3] @ X
            T = R @ kept.T_world_obj
            h = T[:, :3, :3] @ held_now + T[:, :3, 3]
            assert np.linalg.norm(h[:, :2] - other[:2], axis=1).max() > REACH_COMFORT_M


def test_a_free_heading_turns_the_tool_away_from_an_obstacle_in_its_way():
    action = straight_action(single_anchor="start", length_m=0.1)
    bar = np.array([[x, y, z] for x in (-0.05, 0.25) for y in (-0.02, 0.02) for z in (0.0, 0.04)])
    X = np.array([-0.12, 0.0, 0.05])
    held_now, base = np.array([0.15, 0.0, 0.0]), np.array([-0.4, 0.0, 0.0])
    bottle = (np.array([0.1, -0.03, 0.0]), np.array([0.16, 0.03, 0.3]))  # where the bar's far end goes
    clear = align_action(action, X, None, np.eye(4), Reach(held_now, base, bar))
    assert "kept" in clear.notes[0]
    moved = align_action(action, X, None, np.eye(4), Reach(held_now, base, bar, (bottle,)))
    assert "turned" in moved.notes[0]
    tool = np.einsum("nij,vj->nvi", moved.T_world_obj[:, :3, :3], bar) + moved.T_world_obj[:, None, :3, 3]
    lo, hi = bottle
    assert not np.any(np.all((tool >= lo) & (tool <= hi), axis=2))
    assert np.allclose(moved.anchors_world[0], X)
