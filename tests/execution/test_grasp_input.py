"""What the grasp stage takes from grounding and what motion takes from it: the arm prior on palm
poses, the ranking of candidates, and the region with its fallbacks."""

from types import SimpleNamespace

import numpy as np
import pytest
import trimesh

from zerodex.execution.grasp_input import ArmPrior, arm_prior, grasp_problem, ranked_candidates
from zerodex.grasp import Grasp
from zerodex.known_objects import KnownObject


def _palm(z_axis, x_axis, origin=(0.0, 0.0, 0.1)):
    z = np.asarray(z_axis, float) / np.linalg.norm(z_axis)
    x = np.asarray(x_axis, float) / np.linalg.norm(x_axis)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, origin
    return T


def _prior():
    T_world_obj = np.eye(4)
    T_world_obj[:3, 3] = [0.4, 0.0, 0.8]
    T_world_base = np.eye(4)
    T_world_base[2, 3] = 0.75  # on the table, as mounted
    return ArmPrior(T_world_obj, T_world_base, table_top_z_m=0.75)


def test_the_prior_refuses_palms_from_below_fingers_up_and_under_the_table():
    prior = _prior()
    assert prior.allows(_palm([0, 0, -1], [1, 0, 0]))          # from above
    assert prior.allows(_palm([1, 0, 0], [0, 0, -1]))          # from the side, fingers down
    assert not prior.allows(_palm([0, 0, 1], [1, 0, 0]))       # palm facing up: from below
    assert not prior.allows(_palm([1, 0, 0], [0, 0, 1]))       # fingers pointing up
    assert not prior.allows(_palm([0, 0, -1], [1, 0, 0], origin=(0, 0, -0.06)))  # palm under the table top


def test_the_prior_prefers_top_down_and_fingers_pointing_away_from_the_base():
    prior = _prior()
    top_away = prior.score(_palm([0, 0, -1], [1, 0, 0]))
    top_towards = prior.score(_palm([0, 0, -1], [-1, 0, 0]))
    side_from_robot = prior.score(_palm([1, 0, 0], [0, 0, -1]))   # palm facing away from the base
    side_from_far = prior.score(_palm([-1, 0, 0], [0, 0, -1]))    # reached round the object
    assert top_away == pytest.approx(1.5) and top_towards == pytest.approx(0.5)
    assert side_from_robot == pytest.approx(0.5) and side_from_far == pytest.approx(-0.5)
    assert top_away > top_towards >= side_from_robot > side_from_far


def _grasp(score, passed=None, z=(0, 0, -1), x=(1, 0, 0)):
    validation = None if passed is None else SimpleNamespace(passed=passed)
    g = Grasp("box", _palm(z, x), np.zeros(6), np.zeros(6), np.full(6, 0.5), (), "template", score)
    object.__setattr__(g, "validation", validation)
    return g


def test_power_grasps_are_held_more_firmly_and_pinches_at_their_squeeze():
    from dataclasses import replace

    wrap = replace(_grasp(2.0), q_grasp_rad=np.full(6, 0.3), q_squeeze_rad=np.full(6, 0.45))
    pinch = replace(wrap, method="pinch", score=1.0)
    pairs = ranked_candidates(SimpleNamespace(grasps=(wrap, pinch)), 5, power_hold_scale=4.0 / 3.0)
    closed = {g.method: c.hand_closed_rad for c, g in pairs}
    assert np.allclose(closed["template"][:4], 0.5) and np.allclose(closed["pinch"], 0.45)
    assert np.allclose(pairs[0][1].q_squeeze_rad, 0.45)  # the grasp, validated at its squeeze, is unchanged
    assert all(np.allclose(c.hand_closed_rad, 0.45) for c, _ in ranked_candidates(SimpleNamespace(grasps=(wrap, pinch)), 5))


def test_ranking_drops_failed_grasps_and_puts_validated_passes_first():
    gen = SimpleNamespace(grasps=(_grasp(5.0, passed=False), _grasp(1.0), _grasp(0.5, passed=True), _grasp(3.0)))
    pairs = ranked_candidates(gen, 10)
    scores = [g.score for _, g in pairs]
    assert scores == [0.5, 3.0, 1.0]
    assert [c.label for c, _ in pairs] == ["box/template/0", "box/template/1", "box/template/2"]
    assert ranked_candidates(gen, 1)[0][1].score == 0.5
    # with the prior, a top-down grasp outranks a sideways one of the same score
    side, top = _grasp(1.0, z=(1, 0, 0), x=(0, 0, -1)), _grasp(1.0)
    pairs = ranked_candidates(SimpleNamespace(grasps=(side, top)), 2, _prior())
    assert pairs[0][1] is top
    # a candidate that misses the touch rule (gate 0) would fail validation: it is not planned
    touching, off = _grasp(1.0), _grasp(9.0)
    object.__setattr__(touching, "energies", {"gate": 20.0})
    object.__setattr__(off, "energies", {"gate": 0.0})
    assert [g for _, g in ranked_candidates(SimpleNamespace(grasps=(off, touching)), 5)] == [touching]


def _box_object():
    T = np.eye(4)
    T[:3, 3] = [0.4, 0.0, 0.8]
    return KnownObject("box", "box", trimesh.creation.box((0.06, 0.06, 0.1)), T)


def test_the_region_falls_back_to_the_mesh_around_the_grasp_point_then_to_the_whole_object():
    obj = _box_object()
    grasp_kp = SimpleNamespace(point_world=np.array([0.43, 0.0, 0.8]))
    grounding = SimpleNamespace(affordance=None, keypoint=lambda label: grasp_kp if label == "GRASP" else None)
    problem = grasp_problem(grounding, obj)
    assert problem.region_source == "grasp_point_neighbourhood"
    assert np.all(np.linalg.norm(problem.region_points_obj - [0.03, 0.0, 0.0], axis=1) <= 0.04 + 1e-9)
    assert np.allclose(np.linalg.norm(problem.region_normals_obj, axis=1), 1.0)
    nothing = SimpleNamespace(affordance=None, keypoint=lambda label: None)
    assert grasp_problem(nothing, obj).region_source == "whole_object"


def test_the_region_comes_from_the_affordance_vote_in_the_object_frame():
    obj = _box_object()
    yz = np.stack(np.meshgrid(np.linspace(-0.01, 0.01, 4), np.linspace(0.79, 0.81, 3)), axis=-1).reshape(-1, 2)
    pts_world = np.column_stack([np.full(len(yz), 0.43), yz])  # 12 points on the +x face
    region = SimpleNamespace(points_world=pts_world)
    grounding = SimpleNamespace(affordance=SimpleNamespace(region=region, object_name="box"), keypoint=lambda label: None)
    problem = grasp_problem(grounding, obj)
    assert problem.region_source == "affordance_region"
    assert np.allclose(problem.region_points_obj[:, 0], 0.03, atol=1e-6)
    assert np.allclose(problem.region_normals_obj, [1.0, 0.0, 0.0], atol=1e-6)
    assert len(problem.object.pieces_obj) == 1


def test_a_region_too_small_for_the_generators_falls_back_to_the_grasp_point():
    from zerodex.execution.grasp_input import MIN_REGION_POINTS

    obj = _box_object()
    few = SimpleNamespace(points_world=np.array([[0.43, 0.0, 0.8]] * (MIN_REGION_POINTS - 5)))  # five vertices of a corner
    grasp_kp = SimpleNamespace(point_world=np.array([0.43, 0.0, 0.8]))
    grounding = SimpleNamespace(affordance=SimpleNamespace(region=few, object_name="box"),
                                keypoint=lambda label: grasp_kp if label == "GRASP" else None)
    problem = grasp_problem(grounding, obj)
    assert problem.region_source == "grasp_point_neighbourhood" and len(problem.region_points_obj) >= MIN_REGION_POINTS


def _box_at(name, centre, size=(0.04, 0.04, 0.04)):
    T = np.eye(4)
    T[:3, 3] = centre
    return KnownObject(name, "box", trimesh.creation.box(size), T)


def test_a_grasp_whose_hand_or_wrist_runs_into_a_neighbour_is_not_planned():
    from dataclasses import replace

    from zerodex.execution.grasp_input import hand_points_world
    from zerodex.known_objects import hull_halfspaces

    prior = _prior()  # the palm of `_grasp` at (0.4, 0, 0.9), facing down, fingers along +x
    fingers = hand_points_world(prior.palm_world(_grasp(1.0).T_obj_palm), np.zeros(6))
    assert fingers[:, 0].max() > 0.5  # the open hand reaches 10 cm ahead of the palm
    at_fingers = _box_at("bottle", (0.50, 0.04, 0.92))
    behind_wrist = _box_at("cup", (0.28, 0.0, 0.92))
    far = _box_at("bowl", (0.4, 0.4, 0.92))
    for neighbour, hit in ((at_fingers, "bottle"), (behind_wrist, "cup"), (far, None)):
        near = replace(prior, neighbours=((neighbour.name, hull_halfspaces(neighbour.mesh_world())),))
        assert near.neighbour_hit(_grasp(1.0).T_obj_palm, (np.zeros(6),)) == hit
        kept = [g for _, g in ranked_candidates(SimpleNamespace(grasps=(_grasp(1.0),)), 5, near)]
        assert len(kept) == (0 if hit else 1)


def test_the_prior_takes_the_other_objects_but_not_the_table_as_neighbours():
    obj = _box_object()
    T = np.eye(4)
    T[:3, 3] = [0, 0, 0.73]
    table = KnownObject("table", "table", trimesh.creation.box((1.0, 1.0, 0.04)), T, fixed=True)
    other = _box_at("other", (0.3, 0.0, 0.77))
    prior = arm_prior(obj, [obj, table, other], np.eye(4))
    assert [name for name, _ in prior.neighbours] == ["other"]


def test_the_prior_takes_the_table_top_from_the_known_table():
    obj = _box_object()
    T = np.eye(4)
    T[:3, 3] = [0, 0, 0.73]
    table = KnownObject("table", "table", trimesh.creation.box((1.0, 1.0, 0.04)), T, fixed=True)
    assert arm_prior(obj, [obj, table], np.eye(4)).table_top_z_m == pytest.approx(0.75)
    assert arm_prior(obj, [obj], np.eye(4)).table_top_z_m == pytest.approx(0.75)


def test_the_dense_votes_samples_and_normals_are_taken_as_they_are():
    obj = _box_object()
    samples = np.array([[0.43, 0.0, 0.8], [0.43, 0.01, 0.81], [0.43, -0.01, 0.79], [0.42, 0.0, 0.85]] * 3)
    normals = np.array([[1.0, 0, 0], [1.0, 0, 0], [1.0, 0, 0], [0, 0, 1.0]] * 3)
    region = SimpleNamespace(points_world=np.zeros((0, 3)), samples_world=samples, sample_normals_world=normals)
    grounding = SimpleNamespace(affordance=SimpleNamespace(region=region, object_name="box"), keypoint=lambda label: None)
    problem = grasp_problem(grounding, obj)
    assert problem.region_source == "affordance_region" and len(problem.region_points_obj) == 12
    assert np.allclose(problem.region_points_obj[3], [0.02, 0.0, 0.05]) and np.allclose(problem.region_normals_obj[3], [0, 0, 1])


def test_the_prior_refuses_a_low_side_grasp_whose_wrist_is_in_the_table():
    prior = _prior()  # table top 0.75, object at 0.80
    side_low = _palm([1, 0, 0], [0, 1, 0], origin=(0.0, 0.0, -0.03))   # palm 2 cm above the table, wrist level
    side_high = _palm([1, 0, 0], [0, 1, 0], origin=(0.0, 0.0, 0.03))   # 8 cm above: the wrist clears
    assert not prior.allows(side_low) and prior.allows(side_high)
    assert prior.wrist_lowest_z_m(side_high) == pytest.approx(0.83 + 0.003 - 0.052)  # the anchor's 3 mm along palm +y (up)
    # straight down from above, fingers level: the wrist lies 2 cm above the palm (behind its face)
    assert prior.wrist_lowest_z_m(_palm([0, 0, -1], [1, 0, 0])) == pytest.approx(0.90 + 0.02 - 0.052)


def test_the_wrist_capsule_covers_link7_and_link6s_bearing_on_the_planning_model():
    import mujoco

    from zerodex.execution.grasp_input import WRIST_ANCHOR_PALM_M, WRIST_LENGTH_M, WRIST_RADIUS_M
    from zerodex.motion.robot_model import CollisionMode, build_planning_model

    pm = build_planning_model([], np.eye(4))
    m, d = pm.model, pm.data
    pm.set_configuration(pm.home_q_arm_rad, CollisionMode(pm.open_hand_rad))
    T_palm_world = np.linalg.inv(pm.T_world_palm(pm.home_q_arm_rad))
    j7 = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "robot/joint7")
    anchor = T_palm_world[:3, :3] @ d.xanchor[j7] + T_palm_world[:3, 3]
    axis = T_palm_world[:3, :3] @ d.xaxis[j7]
    assert np.allclose(anchor, WRIST_ANCHOR_PALM_M, atol=1e-3) and abs(axis[0]) > 1 - 1e-9

    def axial_radial(body):
        b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "robot/" + body)
        g = int(np.flatnonzero((m.geom_bodyid == b) & (m.geom_type == mujoco.mjtGeom.mjGEOM_MESH))[0])
        k = m.geom_dataid[g]
        v = m.mesh_vert[m.mesh_vertadr[k]:m.mesh_vertadr[k] + m.mesh_vertnum[k]]
        w = v @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]
        rel = w - d.xanchor[j7]
        s = rel @ d.xaxis[j7]
        return -s * np.sign(axis[0]), np.linalg.norm(rel - np.outer(s, d.xaxis[j7]), axis=1)

    back7, r7 = axial_radial("link7")
    assert back7.max() <= WRIST_LENGTH_M and r7.max() == pytest.approx(WRIST_RADIUS_M, abs=1e-3)
    back6, r6 = axial_radial("link6")
    bearing = back6 < 0.045  # link 6 next to joint 7, before its elbow turns off the axis
    assert bearing.any() and r6[bearing].max() <= WRIST_RADIUS_M


def _joint_anchors(pm, q):
    import mujoco

    pm.T_world_palm(q)
    ids = [mujoco.mj_name2id(pm.model, mujoco.mjtObj.mjOBJ_JOINT, f"robot/joint{i}") for i in range(1, 8)]
    return pm.data.xanchor[ids].copy(), pm.data.xaxis[ids].copy()


def test_the_reach_constants_are_those_of_the_planning_model():
    from zerodex.execution.grasp_input import (SHOULDER_BASE_M, SHOULDER_WRIST_RANGE_M, WRIST_CENTRE_PALM_M,
                                               WRIST_CIRCLE_RADIUS_M)
    from zerodex.motion.robot_model import build_planning_model

    pm = build_planning_model([], np.eye(4))
    rng = np.random.default_rng(3)
    lo, hi = np.maximum(pm.limits.lower_rad, -np.pi), np.minimum(pm.limits.upper_rad, np.pi)
    for _ in range(20):
        q = rng.uniform(lo, hi)
        anchors, axes = _joint_anchors(pm, q)
        assert np.allclose(anchors[0], SHOULDER_BASE_M, atol=1e-4) and np.allclose(anchors[1], SHOULDER_BASE_M, atol=1e-4)
        off = anchors[2] - np.asarray(SHOULDER_BASE_M)  # joint 3's axis runs through the shoulder
        assert np.linalg.norm(np.cross(off, axes[2])) < 1e-6
        assert np.allclose(anchors[4], anchors[5], atol=1e-6)  # joints 5 and 6 meet
        T_palm_world = np.linalg.inv(pm.T_world_palm(q))
        j6 = T_palm_world[:3, :3] @ anchors[5] + T_palm_world[:3, 3]
        c = np.asarray(WRIST_CENTRE_PALM_M)
        assert j6[0] == pytest.approx(c[0], abs=1e-4)
        assert np.hypot(j6[1] - c[1], j6[2] - c[2]) == pytest.approx(WRIST_CIRCLE_RADIUS_M, abs=1e-4)
    # the shoulder-to-wrist distance over the elbow's range
    q = pm.home_q_arm_rad.copy()
    dist = []
    for q4 in np.linspace(pm.limits.lower_rad[3], pm.limits.upper_rad[3], 801):
        q[3] = q4
        dist.append(np.linalg.norm(_joint_anchors(pm, q)[0][5] - np.asarray(SHOULDER_BASE_M)))
    assert min(dist) == pytest.approx(SHOULDER_WRIST_RANGE_M[0], abs=5e-4)
    assert max(dist) == pytest.approx(SHOULDER_WRIST_RANGE_M[1], abs=5e-4)


def test_the_reach_test_passes_every_pose_the_arm_takes_and_ik_misses_the_poses_it_refuses():
    from zerodex.execution.grasp_input import REACH_MARGIN_M, reach_excess_m
    from zerodex.motion import build_planning_model
    from zerodex.motion.tracking_ik import TrackingTolerances, _solver_for

    T_world_base = np.eye(4)
    T_world_base[:3, 3] = [-0.4, 0.0, 0.75]
    pm = build_planning_model([], T_world_base)
    rng = np.random.default_rng(5)
    lo, hi = np.maximum(pm.limits.lower_rad, -np.pi), np.minimum(pm.limits.upper_rad, np.pi)
    reached = np.stack([pm.T_world_palm(rng.uniform(lo, hi)) for _ in range(300)])
    assert reach_excess_m(reached, T_world_base).max() <= 1e-6  # no pose the arm takes is refused
    # the stretched arm is on the bound: the bound is tight
    q = pm.home_q_arm_rad.copy()
    q[3] = 2.7407
    assert reach_excess_m(pm.T_world_palm(q)[None], T_world_base)[0] == pytest.approx(0.0, abs=2e-3)
    # palms moved 3 cm beyond the reach (away from the shoulder): IK from restarts misses them all
    solver, tol = _solver_for(pm), TrackingTolerances()
    shoulder = T_world_base[:3, 3] + [0.0, 0.0, 0.267]
    missed = 0
    for T in reached[:40]:
        excess = reach_excess_m(T[None], T_world_base)[0]
        away = T[:3, 3] - shoulder
        T_far = T.copy()
        T_far[:3, 3] += away / np.linalg.norm(away) * (0.03 - excess)
        e = reach_excess_m(T_far[None], T_world_base)[0]
        if e <= REACH_MARGIN_M:
            continue  # a pose whose push turns its wrist circle towards the shoulder: not beyond
        _, pos_err, _ = solver.cold_solve(T_far, pm.home_q_arm_rad, tol)
        assert pos_err > tol.position_m
        missed += 1
    assert missed >= 10


def test_the_prior_refuses_a_grasp_out_of_reach_at_the_grasp_or_along_the_carry():
    T_world_obj = np.eye(4)
    T_world_obj[:3, 3] = [0.3, 0.0, 0.8]  # base at the origin: 0.3 m in front of it
    down = _palm([0, 0, -1], [1, 0, 0], origin=(0.0, 0.0, 0.08))
    near = ArmPrior(T_world_obj, np.eye(4), table_top_z_m=0.75)
    assert near.allows(down) and near.reach_excess_m(down) < 0
    far_obj = T_world_obj.copy()
    far_obj[:3, 3] = [0.9, 0.0, 0.8]
    assert not ArmPrior(far_obj, np.eye(4), table_top_z_m=0.75).allows(down)
    # within reach where it is grasped, carried out of reach: refused with the trajectory, not without
    traj = np.repeat(T_world_obj[None], 11, axis=0)
    traj[:, 0, 3] = np.linspace(0.3, 0.9, 11)
    carried = ArmPrior(T_world_obj, np.eye(4), table_top_z_m=0.75, T_world_obj_traj=traj)
    assert not carried.allows(down) and carried.reach_excess_m(down) > 0.1
    assert ArmPrior(T_world_obj, np.eye(4), table_top_z_m=0.75, T_world_obj_traj=traj, check_reach=False).allows(down)


def _two_handled_pot():
    """A body with a handle on each side (+x and -x), the handles separate pieces of one mesh."""
    body = trimesh.creation.box((0.16, 0.16, 0.1))
    handles = []
    for side in (1.0, -1.0):
        h = trimesh.creation.cylinder(radius=0.01, height=0.08)
        h.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
        h.apply_translation([side * 0.11, 0.0, 0.03])
        handles.append(h)
    T = np.eye(4)
    T[:3, 3] = [0.3, 0.0, 0.8]
    return KnownObject("pot", "pot", trimesh.util.concatenate([body] + handles), T)


def test_the_wider_regions_are_the_parts_shaped_like_the_grounded_one_the_top_then_the_whole_object():
    from zerodex.execution.grasp_input import wider_problems

    pot = _two_handled_pot()
    on_handle = pot.mesh_obj.vertices[pot.mesh_obj.vertices[:, 0] > 0.1]  # the vote took the +x handle
    region = SimpleNamespace(points_world=on_handle + pot.T_world_obj[:3, 3])
    grounding = SimpleNamespace(affordance=SimpleNamespace(region=region, object_name="pot"), keypoint=lambda label: None)
    problem = grasp_problem(grounding, pot, dense=False)
    assert problem.region_source == "affordance_region"
    wider = wider_problems(problem, pot)
    assert [w.region_source for w in wider] == ["similar_parts", "top", "whole_object"]
    other = wider[0].region_points_obj
    assert np.all(other[:, 0] < -0.09) and np.all(np.abs(other[:, 1]) <= 0.041)  # the -x handle, only it
    assert np.allclose(np.linalg.norm(wider[0].region_normals_obj, axis=1), 1.0)
    assert np.allclose(wider[1].region_points_obj[:, 2], 0.05) and np.allclose(wider[1].region_normals_obj, [0, 0, 1])
    everything = wider[2].region_points_obj
    assert everything[:, 0].min() < -0.1 and everything[:, 0].max() > 0.1 and everything[:, 2].max() > 0.049
    # nothing wider than the whole object; a one-piece object has no parts like the region's
    assert wider_problems(wider[2], pot) == []
    box = _box_object()
    boxed = grasp_problem(SimpleNamespace(affordance=None, keypoint=lambda label: SimpleNamespace(
        point_world=np.array([0.43, 0.0, 0.8]))), box)
    assert [w.region_source for w in wider_problems(boxed, box)] == ["top", "whole_object"]


def _cup(T_world_obj):
    """An open cylinder 8 cm across, 10 cm tall, walls 4 mm thick, with a bottom (object frame: z up)."""
    wall = trimesh.creation.annulus(r_min=0.036, r_max=0.04, height=0.094, sections=32)
    wall.apply_translation([0.0, 0.0, 0.003])
    bottom = trimesh.creation.cylinder(radius=0.04, height=0.006, sections=32)
    bottom.apply_translation([0.0, 0.0, -0.047])
    return KnownObject("cup", "cup", trimesh.util.concatenate([wall, bottom]), T_world_obj)


def test_the_top_region_is_the_rim_of_a_cup_and_follows_the_estimated_tilt():
    from zerodex.execution.grasp_input import TOP_BAND_M, top_region

    T = np.eye(4)
    T[:3, 3] = [0.4, 0.0, 0.8]
    points, normals = top_region(_cup(T))
    assert len(points) >= 50
    radial = np.linalg.norm(points[:, :2], axis=1)
    assert np.all(radial >= 0.036 * np.cos(np.pi / 32) - 1e-6) and np.all(radial <= 0.04 + 1e-6)  # the wall top only
    assert np.allclose(points[:, 2], 0.05) and np.allclose(normals, [0.0, 0.0, 1.0])
    # an estimate tilted 60 degrees about x: up is no longer the object's z, the cup's side is on top
    tilted = T.copy()
    tilted[:3, :3] = trimesh.transformations.rotation_matrix(np.radians(60.0), [1, 0, 0])[:3, :3]
    up_obj = tilted[:3, :3].T @ [0.0, 0.0, 1.0]
    points, normals = top_region(_cup(tilted))
    heights = points @ up_obj
    assert np.all(heights >= heights.max() - TOP_BAND_M - 1e-9) and np.all(normals @ up_obj >= 0.8)


def test_an_object_without_a_flat_top_has_no_top_region():
    from zerodex.execution.grasp_input import top_region

    cone = trimesh.creation.cone(radius=0.04, height=0.1)  # its sides face up by 0.37 at most
    assert top_region(KnownObject("cone", "cone", cone, np.eye(4))) is None



def test_an_approach_that_runs_into_a_neighbour_is_found_and_ranked_last():
    from dataclasses import replace

    from zerodex.known_objects import hull_halfspaces

    # the palm of `_grasp` at (0.4, 0, 0.9) facing down, fingers along +x; a box hangs 10-14 cm above
    # the fingers: clear of the hand at the grasp, in the way of the straight (downward) approach
    above = _box_at("lamp", (0.45, 0.0, 1.02), size=(0.04, 0.04, 0.04))
    prior = replace(_prior(), neighbours=((above.name, hull_halfspaces(above.mesh_world())),))
    straight = _grasp(3.0)
    assert prior.neighbour_hit(straight.T_obj_palm, (np.zeros(6),)) is None
    assert prior.approach_hit(straight.T_obj_palm, np.zeros(6), np.array([0.0, 0.0, 1.0])) == "lamp"
    sideways = np.array([0.0, np.sin(np.radians(60.0)), np.cos(np.radians(60.0))])  # comes in from world +y
    assert prior.approach_hit(straight.T_obj_palm, np.zeros(6), sideways) is None
    assert prior.approach_free(straight.T_obj_palm, np.zeros(6), sideways)
    assert _prior().approach_hit(straight.T_obj_palm, np.zeros(6), np.array([0.0, 0.0, 1.0])) is None  # no neighbours
    # with the hulls' bounds known (as `arm_prior` gives them) the answers are the same
    boxed = replace(prior, neighbour_bounds=(np.asarray(above.mesh_world().bounds),))
    assert boxed.approach_hit(straight.T_obj_palm, np.zeros(6), np.array([0.0, 0.0, 1.0])) == "lamp"
    assert boxed.approach_hit(straight.T_obj_palm, np.zeros(6), sideways) is None
    # ranking: the blocked approach goes after a clear one of lower score, and is still kept
    clear = _grasp(1.0).with_approach(sideways)
    ranked = [g for _, g in ranked_candidates(SimpleNamespace(grasps=(straight, clear)), 5, prior)]
    assert ranked == [clear, straight]
    assert [g for _, g in ranked_candidates(SimpleNamespace(grasps=(straight, clear)), 5, _prior())] == [straight, clear]
