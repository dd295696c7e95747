"""The built-ins as shipped: consistent anchors, and timings an xArm7 can follow (tool speed well
under its 1 m/s TCP limit, except the hammer's strike, turning under its 3.14 rad/s joint limit)."""

import numpy as np
import pytest

from zerodex.actions import BUILTIN_CATEGORIES, ActionStore, hammer_demo, pour_demo, sweep_demo, wok_toss_demo
from zerodex.actions.demonstrations import HAMMER_PITCH_DEG, HAMMER_STRIKES, SWEEP_SKIM_M, TOSS_START_HEIGHT_M
from zerodex.actions.keyframes import pose

from .conftest import yaw


def _peaks(action):
    p = action.poses[:, :3, 3]
    v = np.linalg.norm(np.diff(p, axis=0), axis=1) * action.rate_hz
    rel = np.einsum("nji,njk->nik", action.poses[:-1, :3, :3], action.poses[1:, :3, :3])
    w = np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1)) * action.rate_hz
    return v.max(), w.max()


@pytest.mark.parametrize("category", BUILTIN_CATEGORIES)
def test_builtins_load_and_are_physically_plausible(category):
    action = ActionStore.builtin().retrieve(category)
    v, w = _peaks(action)
    assert w < 2.5
    assert v < 1.0
    assert action.single_anchor in ("start", "end") and action.source.startswith("scripted:")
    assert action.anchor_length_m > 0.05


def test_the_wok_toss_flick_lasts_a_few_hundred_ms():
    action = ActionStore.builtin().get("wok_toss")
    v = np.linalg.norm(np.diff(action.poses[:, :3, 3], axis=0), axis=1) * action.rate_hz
    fast = np.flatnonzero(v > 0.3)
    assert 0.05 < (fast[-1] - fast[0] + 1) / action.rate_hz < 0.5


def test_scripts_put_the_anchors_where_they_say():
    T = pose(np.eye(3), [0.0, -0.2, 0.0])
    tip = np.array([0.12, 0.0, 0.12])
    opening = np.array([0.1, 0.1, 0.1])
    pour = pour_demo(T, tip, opening, "test")
    T0 = pour.poses[-1]
    # Xe is the opening; the spout ends 5 cm above it
    assert np.allclose((T0[:3, :3] @ tip + T0[:3, 3]) - pour.Xe, [0, 0, 0.05], atol=1e-9)
    sweep = sweep_demo(T, np.array([0, 0, 0.02]), np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.3, 0.0]), 0.0, "test")
    assert sweep.Xe[1] - sweep.Xs[1] == pytest.approx(0.3)
    # a broom lying at 40 degrees to a diagonal stroke is turned broadside: the stroke runs along its
    # y, across the head, and the bristles skim the table
    lying = pose(yaw(np.radians(40.0)), [0.0, -0.2, 0.0])
    diagonal = sweep_demo(lying, np.array([0, 0, 0.02]), np.array([0.1, 0.0, 0.0]), np.array([0.3, 0.2, 0.0]), 0.0, "test")
    stroke = diagonal.Xe - diagonal.Xs
    assert abs(stroke[0]) < 1e-9 and stroke[1] == pytest.approx(np.hypot(0.2, 0.2))
    bristles_z = diagonal.poses[:, 2, 3] - diagonal.Xs[2]  # the contact point's height above the table
    assert bristles_z.min() == pytest.approx(SWEEP_SKIM_M, abs=1e-9)
    hammer = hammer_demo(T, np.array([0, 0.05, 0.015]), np.array([0.1, 0.0, 0.1]), "test")
    # Xs lies 10 cm above the peg top (Xe); the face (+y) points down from the start, pitched with
    # the grip end (+x) raised (the turn is the carry's), and the hammer does not turn in the skill
    assert np.allclose(hammer.Xs - hammer.Xe, 0.1 * hammer.up_tool, atol=1e-9)
    pitch = np.radians(HAMMER_PITCH_DEG)
    assert np.allclose(hammer.up_tool, [np.sin(pitch), -np.cos(pitch), 0], atol=1e-9)
    assert np.allclose(hammer.poses[:, :3, :3], np.eye(3), atol=1e-9)
    # the strike's follow-through stops 2.5 cm past the peg top: never further down; one dip a strike
    face = hammer.poses[:, :3, :3] @ np.array([0, 0.05, 0.015]) + hammer.poses[:, :3, 3]
    height = face @ hammer.up_tool
    assert height.min() >= (hammer.Xe @ hammer.up_tool) - 0.025 - 1e-9
    below_top = height < hammer.Xe @ hammer.up_tool
    assert int(np.sum(below_top[1:] & ~below_top[:-1])) == HAMMER_STRIKES
    wok = wok_toss_demo(T, np.array([0, 0, 0.005]), "test")
    # the toss starts in the air: Xs (the centre where the wok stands) lies the start height below it
    assert np.allclose(wok.Xs, [0, 0, 0.005 - TOSS_START_HEIGHT_M]) and np.allclose(wok.poses[-1], np.eye(4), atol=1e-9)
    assert wok.poses[:, 2, 3].min() >= -1e-9  # never below where it starts: clear of the burner


# ---------------------------------------------------------------- the physics check (bench.demo_check)
# The built-in aligned to the scene's true apply point and driven without the robot (a check of the
# demonstration, not of its execution): the wok by an ideal grip, the hammer by the compliant drive,
# whose spring alone cannot push the peg, so the strike's momentum must.


@pytest.mark.slow
def test_the_builtin_wok_toss_tosses_the_food_and_catches_it():
    from zerodex.bench.demo_check import check_action

    result = check_action("wok_toss", 0, ActionStore.builtin().get("wok_toss"))
    assert result.drive == "ideal"
    tossed = next(c for c in result.evaluation["conditions"] if "per_object" in c)
    assert all(v["max_rise_m"] > 0.005 and v["back"] for v in tossed["per_object"].values())
    assert result.success


@pytest.mark.slow
def test_the_builtin_hammer_strike_drives_the_peg_by_the_depth():
    from zerodex.bench.demo_check import check_action

    result = check_action("hammer", 0, ActionStore.builtin().get("hammer"))
    assert result.drive == "compliant"
    assert result.moved_down_m("peg") >= 0.01
    assert result.success
