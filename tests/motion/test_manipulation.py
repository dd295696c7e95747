import numpy as np
import pytest

from zerodex.motion.errors import MotionError
from zerodex.motion.infeasible import Infeasible
from zerodex.motion.manipulation import plan_manipulation
from zerodex.motion.plan import SEGMENT_KINDS, GraspCandidate, MotionPlan
from zerodex.motion.timing import limit_violation
from zerodex.motion.transit import check_path_densely
from zerodex.robot import normalized_to_rad
from tests.motion.helpers import box_object, planning_model, table

PICK_AND_PLACE_KINDS = ("transit", "approach", "close", "carry", "release", "retreat", "return")
CUP = box_object("cup", (0.10, 0.10, 0.80), (0.06, 0.06, 0.10))


def top_grasp(label: str = "top", score: float = 1.0, height_m: float = 0.06) -> GraspCandidate:
    """Palm above the cup facing down, fingers along +x."""
    T = np.eye(4)
    T[:3, :3] = [[1, 0, 0], [0, -1, 0], [0, 0, -1]]
    T[2, 3] = height_m
    return GraspCandidate(T, score, normalized_to_rad(np.full(6, 0.4)), label=label)


def transfer(n: int = 30, lift_m: float = 0.15, shift_y_m: float = -0.25) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n)
    traj = np.repeat(CUP.T_world_obj[None], n, axis=0)
    traj[:, 2, 3] += lift_m * np.sin(np.pi * s)
    traj[:, 1, 3] += shift_y_m * s
    return traj


@pytest.fixture(scope="module")
def pm():
    return planning_model([table(), CUP])


def test_pick_and_place_plan_has_every_segment_within_limits_and_free(pm):
    plan = plan_manipulation(pm, "cup", top_grasp(), transfer(), 0.05)
    assert isinstance(plan, MotionPlan), plan
    assert tuple(s.kind for s in plan.segments) == PICK_AND_PLACE_KINDS
    t, q, qd, hand = plan.sampled()
    assert np.all(np.diff(t) > 0) and q.shape == (len(t), 7) and hand.shape == (len(t), 6)
    for seg in plan.segments:
        from zerodex.motion.timing import TimedTrajectory

        assert limit_violation(TimedTrajectory(seg.t_s - seg.t_s[0], seg.q_rad, seg.qd_rad_s, binding=seg.binding),
                               pm.limits) is None
    # Segments join: each starts where the previous one ended.
    for a, b in zip(plan.segments[:-1], plan.segments[1:]):
        assert np.allclose(a.q_rad[-1], b.q_rad[0], atol=1e-6) and a.t_s[-1] == pytest.approx(b.t_s[0])
    # The transit is collision-free with the cup where it stands (independent finer re-check).
    assert check_path_densely(pm, plan.segment("transit").q_rad, step_rad=0.0025) is None
    assert np.allclose(plan.segment("close").hand_end_rad, top_grasp().hand_closed_rad)
    assert plan.checks["carry_max_position_error_m"] <= 0.005
    doc = plan.to_json()
    assert doc["format"] == "zerodex-motion-plan" and len(doc["segments"]) == len(PICK_AND_PLACE_KINDS)


def test_the_carry_keeps_to_its_share_of_the_acceleration_limits_and_an_impossible_share_raises(pm):
    from dataclasses import replace

    from zerodex.motion.manipulation import ManipulationSettings
    from zerodex.motion.timing import TimedTrajectory

    plans = {share: plan_manipulation(pm, "cup", top_grasp(), transfer(), 0.05, settings=ManipulationSettings(carry_acceleration_share=share))
             for share in (1.0, 0.5)}
    assert all(isinstance(p, MotionPlan) for p in plans.values()), plans
    gentle = plans[0.5].segment("carry")
    half = replace(pm.limits, acceleration_rad_s2=pm.limits.acceleration_rad_s2 * 0.5)
    assert limit_violation(TimedTrajectory(gentle.t_s - gentle.t_s[0], gentle.q_rad, gentle.qd_rad_s), half) is None
    assert gentle.duration_s > 1.1 * plans[1.0].segment("carry").duration_s
    # the same path, only slower; the transit (nothing held) keeps its pace
    assert np.allclose(gentle.q_rad[-1], plans[1.0].segment("carry").q_rad[-1], atol=1e-6)
    assert plans[0.5].segment("transit").duration_s == pytest.approx(plans[1.0].segment("transit").duration_s)
    for bad in (0.0, 1.5):
        with pytest.raises(MotionError, match="carry_acceleration_share"):
            ManipulationSettings(carry_acceleration_share=bad)


def test_the_approach_and_the_retreat_follow_the_grasps_approach_direction(pm):
    """A grasp tilted 30 degrees towards the fingertips: the pregrasp palm stands 10 cm back along
    that direction (drawn back towards the wrist and up), and the retreat leaves the same way."""
    import dataclasses

    d_palm = np.array([np.sin(np.radians(30)), 0.0, np.cos(np.radians(30))])
    grasp = dataclasses.replace(top_grasp(), approach_palm=d_palm)
    plan = plan_manipulation(pm, "cup", grasp, transfer(), 0.05)
    assert isinstance(plan, MotionPlan), plan
    T_grasp = CUP.T_world_obj @ grasp.T_obj_palm
    T_pre = pm.T_world_palm(plan.segment("approach").q_rad[0])
    assert np.allclose(T_pre[:3, 3], T_grasp[:3, 3] - 0.10 * (T_grasp[:3, :3] @ d_palm), atol=0.005)
    T_release = transfer()[-1] @ grasp.T_obj_palm
    T_out = pm.T_world_palm(plan.segment("retreat").q_rad[-1])
    assert np.allclose(T_out[:3, 3], T_release[:3, 3] - 0.10 * (T_release[:3, :3] @ d_palm), atol=0.005)


def test_an_approach_direction_into_the_palm_raises():
    with pytest.raises(MotionError, match="approach_palm"):
        GraspCandidate(np.eye(4), 1.0, np.zeros(6), approach_palm=np.array([0.0, 0.0, -1.0]))


def test_grasp_inside_the_table_fails_in_the_carry_with_a_collision(pm):
    result = plan_manipulation(pm, "cup", top_grasp(height_m=-0.08), transfer(), 0.05)
    assert isinstance(result, Infeasible) and result.segment == "carry" and result.kind == "collision", result


def test_transfer_out_of_reach_fails_as_unreachable(pm):
    result = plan_manipulation(pm, "cup", top_grasp(), transfer(shift_y_m=-1.3), 0.05)
    assert isinstance(result, Infeasible) and result.segment == "carry" and result.reason == "unreachable"


def test_unknown_object_raises(pm):
    with pytest.raises(MotionError, match="not a movable"):
        plan_manipulation(pm, "table", top_grasp(), transfer(), 0.05)


def skill_trajectory(n_pre: int = 8, n_skill: int = 21, n_post: int = 8, amplitude_m: float = 0.05,
                     skill_s: float = 2.0) -> tuple[np.ndarray, float, tuple[int, int]]:
    """Lift (free), a side-to-side shake of `amplitude_m` lasting `skill_s` (binding), lower (free)."""
    dt = skill_s / (n_skill - 1)
    lift = np.repeat(CUP.T_world_obj[None], n_pre, axis=0)
    lift[:, 2, 3] += np.linspace(0.0, 0.12, n_pre)
    u = np.linspace(0.0, 1.0, n_skill)
    shake = np.repeat(lift[-1][None], n_skill, axis=0)
    shake[:, 1, 3] += amplitude_m * np.sin(2 * np.pi * u) * np.sin(np.pi * u)
    lower = np.repeat(shake[-1][None], n_post, axis=0)
    lower[:, 2, 3] -= np.linspace(0.0, 0.10, n_post)
    traj = np.concatenate([lift, shake[1:], lower[1:]])
    a = n_pre - 1
    return traj, dt, (a, a + n_skill)


def test_binding_range_gives_a_free_carry_a_binding_skill_and_a_free_put_down(pm):
    traj, dt, (a, b) = skill_trajectory()
    plan = plan_manipulation(pm, "cup", top_grasp(), traj, dt, binding_range=(a, b))
    assert isinstance(plan, MotionPlan), plan
    kinds = tuple(s.kind for s in plan.segments)
    assert kinds == ("transit", "approach", "close", "carry", "skill", "put_down", "release", "retreat", "return")
    assert set(kinds) <= set(SEGMENT_KINDS)
    skill = plan.segment("skill")
    assert skill.binding and not plan.segment("carry").binding and not plan.segment("put_down").binding
    assert skill.duration_s == pytest.approx((b - a - 1) * dt, abs=1e-6)  # the skill keeps its timing
    for seg in plan.segments:
        from zerodex.motion.timing import TimedTrajectory

        assert limit_violation(TimedTrajectory(seg.t_s - seg.t_s[0], seg.q_rad, seg.qd_rad_s, binding=seg.binding),
                               pm.limits) is None
    for x, y in zip(plan.segments[:-1], plan.segments[1:]):
        assert np.allclose(x.q_rad[-1], y.q_rad[0], atol=1e-6)
    # The palm follows the skill's poses at the skill's samples.
    T_palm = pm.T_world_palm(skill.q_rad[-1])
    assert np.linalg.norm(T_palm[:3, 3] - (traj[b - 1] @ top_grasp().T_obj_palm)[:3, 3]) <= 0.005
    spans = {s.kind: s for s in plan.robot_trajectory().spans}
    assert spans["carry"].holding == spans["skill"].holding == spans["put_down"].holding == "cup"
    assert spans["transit"].holding is None and spans["skill"].binding


def test_a_plan_that_does_not_release_ends_holding_at_the_last_pose(pm):
    from zerodex.motion.manipulation import ManipulationSettings

    traj, dt, (a, _) = skill_trajectory(n_post=1)  # the skill runs to the end: nothing is put down
    plan = plan_manipulation(pm, "cup", top_grasp(), traj, dt, binding_range=(a, len(traj)),
                             settings=ManipulationSettings(release_at_end=False))
    assert isinstance(plan, MotionPlan), plan
    assert tuple(s.kind for s in plan.segments) == ("transit", "approach", "close", "carry", "skill")
    last = plan.segments[-1]
    assert np.allclose(last.hand_end_rad, top_grasp().hand_closed_rad)  # still closed
    T_palm = pm.T_world_palm(last.q_rad[-1])
    assert np.linalg.norm(T_palm[:3, 3] - (traj[-1] @ top_grasp().T_obj_palm)[:3, 3]) <= 0.005
    assert plan.robot_trajectory().spans[-1].holding == "cup"


def test_a_skill_too_fast_for_the_arm_is_too_fast_in_the_skill_segment(pm):
    traj, dt, rng = skill_trajectory(amplitude_m=0.10, skill_s=0.25)
    result = plan_manipulation(pm, "cup", top_grasp(), traj, dt, binding_range=rng)
    assert isinstance(result, Infeasible) and result.reason == "too_fast" and result.segment == "skill", result
    assert rng[0] <= result.waypoint < rng[1]


def test_a_binding_range_outside_the_trajectory_raises(pm):
    with pytest.raises(MotionError, match="binding_range"):
        plan_manipulation(pm, "cup", top_grasp(), transfer(), 0.05, binding_range=(10, 40))


def test_contents_riding_in_the_carried_object_are_not_obstacles_to_it():
    # a crumb inside the cup (the model keeps it where it stood): the cup cannot lift without
    # sweeping through it, unless the crumb rides along
    crumb = box_object("crumb", (0.10, 0.10, 0.77), (0.02, 0.02, 0.02))
    pm_crumb = planning_model([table(), CUP, crumb])
    blocked = plan_manipulation(pm_crumb, "cup", top_grasp(), transfer(), 0.05)
    assert isinstance(blocked, Infeasible) and blocked.segment == "carry" and "crumb" in blocked.reason, blocked
    riding = plan_manipulation(pm_crumb, "cup", top_grasp(), transfer(), 0.05, riders=frozenset({"crumb"}))
    assert isinstance(riding, MotionPlan), riding
    with pytest.raises(MotionError, match="ride on itself"):
        plan_manipulation(pm_crumb, "cup", top_grasp(), transfer(), 0.05, riders=frozenset({"cup"}))


def test_the_close_and_the_release_last_long_enough_for_the_fingers_to_follow(pm):
    """The hand's command ramps no faster than hand_speed_rad_s (the simulated fingers move at most
    2.35 rad/s): a close of 1.4 rad lasts 1.4 / 1.5 + 0.2 s, a small one keeps the 0.5 s floor."""
    from zerodex.motion.manipulation import ManipulationSettings

    settings = ManipulationSettings()
    assert settings.hand_ramp_s(np.zeros(6), np.full(6, 0.3), 0.5) == pytest.approx(0.5)
    assert settings.hand_ramp_s(np.zeros(6), np.array([0.2, 0.2, 1.4, 0.2, 0.1, 0.0]), 0.5) == pytest.approx(1.4 / 1.5 + 0.2)
    wide = GraspCandidate(top_grasp().T_obj_palm, 1.0, np.array([1.2, 1.2, 1.4, 1.3, 0.5, 1.0]),
                          hand_open_rad=np.zeros(6), label="wide")
    plan = plan_manipulation(pm, "cup", wide, transfer(), 0.05)
    assert isinstance(plan, MotionPlan), plan
    for kind in ("close", "release"):
        seg = plan.segment(kind)
        duration = seg.t_s[-1] - seg.t_s[0]
        assert duration == pytest.approx(1.4 / 1.5 + 0.2, abs=0.011)
        assert np.max(np.abs(seg.hand_end_rad - seg.hand_start_rad)) / duration <= settings.hand_speed_rad_s
    with pytest.raises(MotionError, match="hand_speed_rad_s"):
        ManipulationSettings(hand_speed_rad_s=0.0)


def test_a_transit_leaves_a_margin_the_home_hand_starts_inside():
    from dataclasses import replace

    from tests.motion.test_robot_model import _slab_at_home_hand
    from zerodex.motion.robot_model import CollisionMode

    _, bin_top = _slab_at_home_hand("bin", 0.004)
    model = planning_model([table(), CUP, bin_top])
    assert "bin" in model.first_collision(model.home_q_arm_rad, CollisionMode(model.open_hand_rad)).reason
    traj = transfer(lift_m=0.08, shift_y_m=0.15)
    plan = plan_manipulation(model, "cup", top_grasp(), traj, 0.05)
    assert isinstance(plan, MotionPlan), plan
    first, last = plan.segments[0], plan.segments[-1]
    assert first.kind == "transit" and np.allclose(first.q_rad[0], model.home_q_arm_rad) and last.kind == "return"
    # the hand never touches the bin on the way out and back (no margin, no penetration); on the way
    # back the cup stands where it was put down
    relieved = CollisionMode(model.open_hand_rad, hand_near=frozenset({"bin"}))
    assert check_path_densely(model, first.q_rad, relieved, 0.01) is None
    assert check_path_densely(model, last.q_rad, replace(relieved, placed=(("cup", traj[-1]),)), 0.01) is None


def test_an_approach_that_ends_off_the_grasps_configuration_is_refused_not_planned(pm, monkeypatch):
    import zerodex.motion.manipulation as manipulation

    real = manipulation.track_from

    def elsewhere(model, poses, q_seed, mode, tol):  # another IK branch for the same poses
        result = real(model, poses, q_seed, mode, tol)
        result.q_rad[0, 4] += 2.0
        return result

    monkeypatch.setattr(manipulation, "track_from", elsewhere)
    result = plan_manipulation(pm, "cup", top_grasp(), transfer(), 0.05)
    assert isinstance(result, Infeasible) and result.reason == "singular" and result.segment == "close"
    assert "rad from where the approach ends" in result.detail


def test_a_transit_whose_timed_path_fails_the_dense_recheck_is_planned_again_with_another_seed(pm, monkeypatch):
    # the first path the "planner" gives runs through a configuration that collides with the cup
    # (as a spline through a path may cut a corner); the second, another seed's, is the real one
    import zerodex.motion.manipulation as manipulation
    from zerodex.motion.robot_model import CollisionMode
    from zerodex.motion.transit import JointPath

    real = manipulation.plan_transit
    seeds = []
    model = pm
    bad_q = None
    mode = CollisionMode(model.open_hand_rad)
    rng = np.random.default_rng(3)
    while bad_q is None:  # a configuration in collision (the cup or the table)
        q = rng.uniform(model.limits.lower_rad, model.limits.upper_rad)
        if model.first_collision(q, mode) is not None and model.limits.first_violation(q) is None:
            bad_q = q

    def planner(model_, q_a, q_b, mode_, settings, seed):
        seeds.append(seed)
        if len(seeds) == 1:
            return JointPath(np.stack([q_a, bad_q, q_b]), "rrtconnect", 1.0, 0)
        return real(model_, q_a, q_b, mode_, settings, seed)

    monkeypatch.setattr(manipulation, "plan_transit", planner)
    plan = plan_manipulation(pm, "cup", top_grasp(), transfer(), 0.05, seed=5)
    assert isinstance(plan, MotionPlan), plan
    assert seeds[0] == 5 and seeds[1] != 5  # planned again, with another seed
    assert check_path_densely(pm, plan.segment("transit").q_rad, step_rad=0.0025) is None

    # a planner that keeps giving a bad path: the grasp is rejected after TRANSIT_REPLANS more tries
    seeds.clear()
    monkeypatch.setattr(manipulation, "plan_transit",
                        lambda m_, a, b, md, st, seed: seeds.append(seed) or JointPath(np.stack([a, bad_q, b]), "rrtconnect", 1.0, 0))
    result = plan_manipulation(pm, "cup", top_grasp(), transfer(), 0.05)
    assert isinstance(result, Infeasible) and result.segment == "transit" and result.kind == "collision"
    assert len(seeds) == manipulation.TRANSIT_REPLANS + 1 and len(set(seeds)) == len(seeds)
    assert "3 transits planned" in result.detail
