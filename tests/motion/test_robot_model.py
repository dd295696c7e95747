import math

import numpy as np
import pytest

from zerodex.motion.errors import MotionError
from zerodex.motion.robot_model import (
    CARRIED_CLEARANCE_M,
    SUPPORT_CLEARANCE_M,
    XARM7_VELOCITY_LIMIT_RAD_S,
    ArmLimits,
    BoxObstacle,
    CollisionMode,
    table_box,
)
from tests.motion.helpers import box_object, planning_model, table


def scene_obstacles():
    """Table, a block in front of the home palm and a movable cup-sized box on the table."""
    block = box_object("block", (0.10, 0.0, 1.10), (0.04, 0.04, 0.10), fixed=True)
    cup = box_object("cup", (0.10, 0.25, 0.80), (0.06, 0.06, 0.10))
    return [table(), block, cup]


@pytest.fixture(scope="module")
def scene():
    return planning_model(scene_obstacles())


def test_home_pose_is_free_and_no_arm_pair_is_excluded(scene):
    assert scene.first_collision(scene.home_q_arm_rad) is None
    hand = scene.hand_body_ids
    assert all(a in hand and b in hand for a, b in scene.excluded_body_pairs)


def test_arm_limits_follow_the_data_sheet():
    pm = planning_model()
    lim = pm.limits
    deg = np.degrees
    assert deg(lim.lower_rad[1]) == pytest.approx(-118, abs=0.5) and deg(lim.upper_rad[1]) == pytest.approx(120, abs=0.5)
    assert deg(lim.lower_rad[3]) == pytest.approx(-11, abs=0.5) and deg(lim.upper_rad[3]) == pytest.approx(225, abs=0.5)
    assert deg(lim.lower_rad[5]) == pytest.approx(-97, abs=0.5) and deg(lim.upper_rad[5]) == pytest.approx(180, abs=0.5)
    assert np.allclose(lim.velocity_rad_s, XARM7_VELOCITY_LIMIT_RAD_S) and lim.velocity_rad_s[0] == pytest.approx(math.pi)
    assert lim.first_violation(pm.home_q_arm_rad) is None
    q = pm.home_q_arm_rad.copy()
    q[3] = 4.0
    assert lim.first_violation(q) == 3


def test_palm_in_the_table_names_the_pair(scene):
    q = scene.home_q_arm_rad.copy()
    q[1] = 1.2  # shoulder forward: the hand goes through the table top
    hit = scene.first_collision(q)
    assert hit is not None and hit.reason.startswith("collision:") and "table" in hit.reason
    assert hit.distance_m < 0
    assert not scene.is_free(q)


def test_clearance_margin_counts_a_near_miss_as_a_hit():
    near = box_object("near", (0.10, 0.0, 1.10), (0.04, 0.04, 0.10), fixed=True)
    loose = planning_model([table(), near], clearance_m=0.0)
    q = loose.home_q_arm_rad
    gap = loose.min_clearance_m(q)
    assert 0.0 < gap < 0.2
    assert loose.first_collision(q) is None
    strict = planning_model([table(), near], clearance_m=gap + 0.005)
    hit = strict.first_collision(q)
    assert hit is not None and "near" in hit.reason and hit.distance_m > 0


def test_a_support_keeps_its_own_smaller_clearance():
    # a table top 7 mm under the home hand is no hit; the same gap to an ordinary obstacle is
    probe = planning_model([table()], clearance_m=0.0)
    q = probe.home_q_arm_rad
    xy, lowest = _under_the_hand(probe, q)
    top = table_box(lowest - 0.007, (0.05, 0.05), 0.02, center_xy_m=xy)
    as_support = planning_model([table(), _renamed(top, "top")], supports=("top",))
    assert as_support.support_clearance_m == {"top": SUPPORT_CLEARANCE_M}
    assert as_support.first_collision(q) is None
    as_obstacle = planning_model([table(), _renamed(top, "top")])
    hit = as_obstacle.first_collision(q)
    assert hit is not None and "top" in hit.reason and hit.distance_m == pytest.approx(0.007, abs=5e-4)


def _renamed(box, name):
    return BoxObstacle(name, box.T_world_box, box.half_extents_m)


def _under_the_hand(pm, q):
    """(x, y) of the hand's lowest hull vertex at q, and its height (m)."""
    pm.set_configuration(q, CollisionMode(pm.open_hand_rad))
    m, d = pm.model, pm.data
    best = None
    for g in pm.robot_geom_ids:
        if int(m.geom_bodyid[g]) not in pm.hand_body_ids or m.geom_type[g] != 7:  # 7: mjGEOM_MESH
            continue
        k = m.geom_dataid[g]
        v = m.mesh_vert[m.mesh_vertadr[k]:m.mesh_vertadr[k] + m.mesh_vertnum[k]]
        w = v @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]
        i = int(np.argmin(w[:, 2]))
        if best is None or w[i, 2] < best[2]:
            best = w[i]
    return (float(best[0]), float(best[1])), float(best[2])


def test_carried_object_collides_with_the_table_but_not_with_the_hand(scene):
    q = scene.home_q_arm_rad
    T_palm_palm = np.eye(4)  # the box centred on the palm: overlaps the hand, which is allowed
    holding = CollisionMode(scene.open_hand_rad, attached="cup", T_palm_obj=T_palm_palm)
    assert scene.first_collision(q, holding) is None
    T_world_palm = scene.T_world_palm(q)
    T_world_deep = np.eye(4)
    T_world_deep[:3, 3] = T_world_palm[:3, 3]
    T_world_deep[2, 3] = 0.74  # inside the table top
    T_palm_deep = np.linalg.inv(T_world_palm) @ T_world_deep
    hit = scene.first_collision(q, CollisionMode(scene.open_hand_rad, attached="cup", T_palm_obj=T_palm_deep))
    assert hit is not None and hit.reason == "collision:cup/table"
    # a skill's target: the carried cup may touch the table, the arm still may not
    touching = CollisionMode(scene.open_hand_rad, attached="cup", T_palm_obj=T_palm_deep, carried_may_touch={"table"})
    assert scene.first_collision(q, touching) is None
    q_low = scene.home_q_arm_rad.copy()
    q_low[1] = 1.2
    arm_hit = scene.first_collision(q_low, touching)
    assert arm_hit is not None and "table" in arm_hit.reason and "cup" not in arm_hit.reason
    # Back to nothing carried: the cup is at its place on the table again, away from the arm.
    assert scene.first_collision(q) is None


def test_ignored_object_is_not_checked(scene):
    T_world_palm = scene.T_world_palm(scene.home_q_arm_rad)
    cup_at_palm = box_object("cup", tuple(T_world_palm[:3, 3]), (0.06, 0.06, 0.10))
    pm = planning_model([table(), cup_at_palm])
    q = pm.home_q_arm_rad
    hit = pm.first_collision(q)
    assert hit is not None and "cup" in hit.reason
    assert pm.first_collision(q, CollisionMode(pm.open_hand_rad, ignored=frozenset({"cup"}))) is None


def test_an_object_only_the_hand_may_touch_still_collides_with_the_forearm():
    probe = planning_model([table()])
    q = probe.home_q_arm_rad
    probe.set_configuration(q, CollisionMode(probe.open_hand_rad))
    link5 = next(b for b in range(probe.model.nbody) if probe.model.body(b).name.endswith("link5"))
    T_world_palm = probe.T_world_palm(q)
    around_hand = box_object("kettle", tuple(T_world_palm[:3, 3]), (0.06, 0.06, 0.06))
    around_forearm = box_object("kettle", tuple(probe.data.xpos[link5]), (0.06, 0.06, 0.06))
    grasped = CollisionMode(probe.open_hand_rad, hand_only=frozenset({"kettle"}))
    pm = planning_model([table(), around_hand])
    assert pm.first_collision(q) is not None
    assert pm.first_collision(q, grasped) is None  # the hand may be in what it closes on
    assert pm.min_clearance_m(q, grasped) > 0  # and the arm behind the hand is clear of it
    pm = planning_model([table(), around_forearm])
    hit = pm.first_collision(q, grasped)
    assert hit is not None and hit.reason in ("collision:kettle/link5", "collision:kettle/link6")  # the arm, not the hand
    assert pm.first_collision(q, CollisionMode(pm.open_hand_rad, ignored=frozenset({"kettle"}))) is None
    assert pm.min_clearance_m(q, grasped) < 0
    with pytest.raises(MotionError, match="hand_only"):
        CollisionMode(pm.open_hand_rad, attached="kettle", T_palm_obj=np.eye(4), hand_only=frozenset({"kettle"}))


def test_bad_inputs_raise_motion_errors(scene):
    with pytest.raises(MotionError, match="half extents"):
        BoxObstacle("b", np.eye(4), np.array([0.1, -0.1, 0.1]))
    with pytest.raises(MotionError, match="not a movable"):
        scene.first_collision(scene.home_q_arm_rad, CollisionMode(scene.open_hand_rad, attached="block", T_palm_obj=np.eye(4)))
    with pytest.raises(MotionError, match="needs T_palm_obj"):
        CollisionMode(scene.open_hand_rad, attached="cup")
    with pytest.raises(MotionError, match="duplicate"):
        planning_model([table(), table()])
    with pytest.raises(MotionError, match="lower"):
        ArmLimits(np.ones(7), np.zeros(7), np.ones(7), np.ones(7))


def test_table_box_top_face_is_at_the_given_height():
    box = table_box(0.75, (0.6, 0.45), 0.04)
    assert box.T_world_box[2, 3] + box.half_extents_m[2] == pytest.approx(0.75)


# UFactory's xArm7 kinematic parameters (its published DH table, metres): d1, d3, a3, a4, d5, a6, d7.
XARM7_DH_M = {"d1": 0.267, "d3": 0.293, "a3": 0.0525, "a4": 0.0775, "d5": 0.3425, "a6": 0.076, "d7": 0.097}


def test_link_origins_keep_the_published_offsets_at_random_configurations():
    import mujoco

    pm = planning_model()
    m, d = pm.model, pm.data
    rng = np.random.default_rng(0)
    dh = XARM7_DH_M

    def origin(name):
        return d.xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "robot/" + name)].copy()

    expected = {
        ("base", "link1"): dh["d1"],
        ("link2", "link3"): dh["d3"],
        ("link3", "link4"): dh["a3"],
        ("link4", "link5"): float(np.hypot(dh["a4"], dh["d5"])),
        ("link6", "link7"): float(np.hypot(dh["a6"], dh["d7"])),
    }
    for _ in range(20):
        q = rng.uniform(pm.limits.lower_rad, pm.limits.upper_rad)
        pm.T_world_palm(q)  # runs the kinematics
        for (a, b), length in expected.items():
            assert np.linalg.norm(origin(b) - origin(a)) == pytest.approx(length, abs=1e-6)
        # Joints 1 and 2 share their origin; so do 5 and 6 (spherical-ish shoulder and wrist offsets).
        assert np.linalg.norm(origin("link2") - origin("link1")) == pytest.approx(0.0, abs=1e-9)
        assert np.linalg.norm(origin("link6") - origin("link5")) == pytest.approx(0.0, abs=1e-9)


def test_a_carried_object_may_sink_into_what_it_rests_on_and_touch_nothing_else(scene):
    # the cup on the table where it stands: it touches the table (and nothing else) there
    cup_T = box_object("cup", (0.10, 0.25, 0.80), (0.06, 0.06, 0.10)).T_world_obj
    assert scene.touching_obstacles("cup", cup_T, 0.003) == frozenset({"table"})
    lifted = cup_T.copy()
    lifted[2, 3] += 0.05
    assert scene.touching_obstacles("cup", lifted, 0.003) == frozenset()
    # carried 2 mm into the block: a hit unless the block is where it rests
    q = scene.home_q_arm_rad
    T_world_palm = scene.T_world_palm(q)
    T_world_cup = np.eye(4)
    T_world_cup[:3, 3] = (0.10 - 0.02 - 0.03 + 0.002, 0.0, 1.10)  # the cup's +x face 2 mm into the block's -x face
    T_palm_cup = np.linalg.inv(T_world_palm) @ T_world_cup
    strict = CollisionMode(scene.open_hand_rad, attached="cup", T_palm_obj=T_palm_cup, carried_rests_on={"table"})
    hit = scene.first_collision(q, strict)
    assert hit is not None and hit.reason == "collision:block/cup" and hit.distance_m < 0
    resting = CollisionMode(scene.open_hand_rad, attached="cup", T_palm_obj=T_palm_cup, carried_rests_on={"block"})
    assert scene.first_collision(q, resting) is None
    assert scene.first_collision(q, CollisionMode(scene.open_hand_rad, attached="cup", T_palm_obj=T_palm_cup)) is None
    # 2 mm short of the block: inside the carried object's 5 mm clearance, unless the model has none
    T_world_cup[0, 3] -= 0.004
    T_palm_near = np.linalg.inv(T_world_palm) @ T_world_cup
    near = CollisionMode(scene.open_hand_rad, attached="cup", T_palm_obj=T_palm_near, carried_rests_on={"table"})
    hit = scene.first_collision(q, near)
    assert scene.carried_clearance_m == CARRIED_CLEARANCE_M and hit is not None and hit.distance_m == pytest.approx(0.002, abs=1e-4)
    loose = planning_model(scene_obstacles(), carried_clearance_m=0.0)
    assert loose.first_collision(q, near) is None



def _reach_along(model, mode, axis):
    """(farthest reach along `axis` (3,) of the distal phalanges, of every other hand link) at the
    home pose under `mode` (world metres)."""
    import mujoco as mj

    model.set_configuration(model.home_q_arm_rad, mode)
    m, d = model.model, model.data
    tips, rest = -np.inf, -np.inf
    for g in model.robot_geom_ids:
        b = int(m.geom_bodyid[g])
        if b not in model.hand_body_ids or m.geom_type[g] != mj.mjtGeom.mjGEOM_MESH:
            continue
        mid = int(m.geom_dataid[g])
        v = m.mesh_vert[m.mesh_vertadr[mid]:m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
        s = float(((v @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]) @ axis).max())
        if b in model.distal_body_ids:
            tips = max(tips, s)
        else:
            rest = max(rest, s)
    return tips, rest


def test_tip_contact_lets_a_fingertip_touch_the_support_but_not_the_palm():
    """A support in front of the palm (its top facing the palm, as a table under a hand reaching
    down): the curled fingertips 1 mm into it pass only with tip contact; deeper, or the support up
    at the palm's links, is a hit either way."""
    from zerodex.motion.robot_model import TIP_CONTACT_DEPTH_M, BoxObstacle, CollisionMode

    probe = planning_model([])
    T_palm = probe.T_world_palm(probe.home_q_arm_rad)
    x, y, z = T_palm[:3, 0], T_palm[:3, 1], T_palm[:3, 2]
    hand = probe.open_hand_rad + 0.6 * (probe.closed_hand_rad - probe.open_hand_rad)
    hand[4:] = probe.open_hand_rad[4:]  # the thumb open, out of the way
    tips, rest = _reach_along(probe, CollisionMode(hand), z)
    assert tips - rest > 0.008  # the curled fingertips reach past every other link

    def support_at(top):
        T = np.eye(4)
        T[:3, :3] = np.column_stack([x, -y, -z])  # the box's +z face looks back at the palm
        T[:3, 3] = T_palm[:3, 3] + z * (top - T_palm[:3, 3] @ z + 0.01)
        return planning_model([BoxObstacle("table", T, np.array([0.15, 0.15, 0.01]))])

    strict, lenient = CollisionMode(hand), CollisionMode(hand, tip_contact=frozenset({"table"}))
    touching = support_at(tips - 0.001)  # the fingertips 1 mm into it, the rest clear of it
    assert touching.first_collision(touching.home_q_arm_rad, strict) is not None
    assert touching.first_collision(touching.home_q_arm_rad, lenient) is None
    deep = support_at(tips - TIP_CONTACT_DEPTH_M - 0.002)
    assert deep.first_collision(deep.home_q_arm_rad, lenient) is not None
    # a closure whose other links (knuckles, palm, thumb) reach past the fingertips
    shapes = [probe.open_hand_rad + c * (probe.closed_hand_rad - probe.open_hand_rad) for c in (0.0, 0.8, 1.0)]
    reach = [_reach_along(probe, CollisionMode(h), z) for h in shapes]
    k = int(np.argmax([r - t for t, r in reach]))
    other, (tips_o, rest_o) = shapes[k], reach[k]
    assert rest_o - tips_o > 0.003
    palm = support_at(rest_o - 0.001)  # a non-distal link 1 mm into it: a hit even with tip contact
    hit = palm.first_collision(palm.home_q_arm_rad, CollisionMode(other, tip_contact=frozenset({"table"})))
    assert hit is not None and "table" in (hit.geom_a, hit.geom_b)
    assert not any(g.endswith("_distal") for g in (hit.geom_a, hit.geom_b))


def test_an_object_of_a_few_pieces_collides_piece_by_piece(monkeypatch):
    """Two walls with a gap under the hand: as pieces the gap is free, as one convex hull it is solid."""
    import trimesh

    import zerodex.motion.robot_model as rm
    from zerodex.known_objects import KnownObject

    probe = planning_model([table()], clearance_m=0.0)
    q = probe.home_q_arm_rad
    (x, y), lowest = _under_the_hand(probe, q)
    walls = [trimesh.creation.box(extents=(0.02, 0.30, 0.10)) for _ in range(2)]
    walls[0].apply_translation((-0.12, 0.0, 0.0))
    walls[1].apply_translation((0.12, 0.0, 0.0))
    T = np.eye(4)
    T[:3, 3] = (x, y, lowest)  # the walls' middle at the hand's lowest point, the hand between them
    pair = KnownObject("walls", "box", trimesh.util.concatenate(walls), T, fixed=True)
    assert len(rm.collision_pieces(pair.mesh_obj)) == 2
    assert planning_model([table(), pair], clearance_m=0.005).first_collision(q) is None
    monkeypatch.setattr(rm, "MAX_COLLISION_PIECES", 1)
    hit = planning_model([table(), pair], clearance_m=0.005).first_collision(q)
    assert hit is not None and "walls" in hit.reason


def _slab_at_home_hand(name, top_below_hand_m):
    """The home configuration and a small slab named `name` whose top lies `top_below_hand_m`
    under the home hand's lowest point (negative: above it, in the hand)."""
    probe = planning_model([table()], clearance_m=0.0)
    q = probe.home_q_arm_rad
    xy, lowest = _under_the_hand(probe, q)
    return q, _renamed(table_box(lowest - top_below_hand_m, (0.04, 0.04), 0.02, center_xy_m=xy), name)


def test_the_hand_may_come_as_close_as_touching_to_a_skill_target_but_not_into_it():
    q, near = _slab_at_home_hand("pan", 0.004)
    model = planning_model([table(), near])
    free_hand = CollisionMode(model.open_hand_rad)
    target = CollisionMode(model.open_hand_rad, carried_may_touch=frozenset({"pan"}))
    hit = model.first_collision(q, free_hand)
    assert hit is not None and "pan" in hit.reason  # 4 mm is inside the 1 cm margin
    assert model.first_collision(q, target) is None
    _, into = _slab_at_home_hand("pan", -0.004)
    hit = planning_model([table(), into]).first_collision(q, target)
    assert hit is not None and "pan" in hit.reason and hit.distance_m < 0


def test_a_hand_that_starts_inside_a_margin_may_leave_it_but_not_touch():
    q, bin_top = _slab_at_home_hand("bin", 0.004)
    model = planning_model([table(), bin_top])
    mode = CollisionMode(model.open_hand_rad)
    assert "bin" in model.first_collision(q, mode).reason  # 4 mm is inside the 1 cm margin
    near = model.hand_within_margin(q, mode)
    assert near == frozenset({"bin"})
    assert model.first_collision(q, CollisionMode(model.open_hand_rad, hand_near=near)) is None
    # touching is no start to leave from, and the relief does not let the hand into the object
    into = planning_model([table(), _slab_at_home_hand("bin", -0.004)[1]])
    assert into.hand_within_margin(q, mode) == frozenset()
    hit = into.first_collision(q, CollisionMode(into.open_hand_rad, hand_near=frozenset({"bin"})))
    assert hit is not None and hit.distance_m < 0
    # a support is never relieved (it has its own smaller clearance)
    probe = planning_model([table()], clearance_m=0.0)
    assert probe.hand_within_margin(q, CollisionMode(probe.open_hand_rad)) == frozenset()


def _ring_of_strips(radius_m: float, strips: int, height_m: float):
    """A pot-like wall: `strips` boxes round a circle, and a floor disc."""
    import trimesh

    parts = []
    for k in range(strips):
        a = 2 * np.pi * k / strips
        box = trimesh.creation.box(extents=(0.01, 2 * np.pi * radius_m / strips, height_m))
        box.apply_transform(trimesh.transformations.rotation_matrix(a, (0, 0, 1)))
        box.apply_translation((radius_m * np.cos(a), radius_m * np.sin(a), 0.0))
        parts.append(box)
    floor = trimesh.creation.cylinder(radius=radius_m, height=0.005, sections=32)
    floor.apply_translation((0.0, 0.0, -height_m / 2))
    return trimesh.util.concatenate(parts + [floor])


def test_an_object_of_many_pieces_collides_as_groups_that_leave_its_inside_open():
    import trimesh

    import zerodex.motion.robot_model as rm
    from zerodex.known_objects import KnownObject, connected_pieces

    mesh = _ring_of_strips(0.2, 40, 0.12)
    assert len(connected_pieces(mesh)) == 41
    groups = rm.collision_pieces(mesh)
    assert len(groups) == rm.MAX_COLLISION_PIECES
    assert [len(g.vertices) for g in groups] == [len(g.vertices) for g in rm.collision_pieces(mesh)]  # deterministic
    hulls = [g.convex_hull for g in groups]
    # conservative: every vertex of the mesh lies in (or on) some group's hull
    for v in mesh.vertices[::7]:
        assert any(h.contains([v])[0] or abs(trimesh.proximity.signed_distance(h, [v])[0]) < 1e-6 for h in hulls)
    # the inside above the floor is open, where one hull of the whole would be solid
    inside = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.03], [-0.05, 0.08, -0.03]])
    assert not any(h.contains(inside).any() for h in hulls)
    assert mesh.convex_hull.contains(inside).all()
    # and the hand hanging in it is free in the planning model
    probe = planning_model([table()], clearance_m=0.0)
    q = probe.home_q_arm_rad
    (x, y), lowest = _under_the_hand(probe, q)
    T = np.eye(4)
    T[:3, 3] = (x, y, lowest + 0.03)
    pot = KnownObject("pot", "pot", mesh, T, fixed=True)
    assert planning_model([table(), pot], clearance_m=0.005).first_collision(q) is None


def test_group_pieces_rejects_a_count_below_one():
    import trimesh

    import zerodex.motion.robot_model as rm

    with pytest.raises(MotionError, match="count"):
        rm.group_pieces([trimesh.creation.box()], 0)


def test_the_carried_objects_prefilter_skips_no_pair_that_is_in_reach(scene):
    """The bounding-sphere prefilter of the carried object's check answers as checking every
    (carried geom, other geom) pair by its exact distance would, on poses around the table and the block."""
    import mujoco

    rng = np.random.default_rng(3)
    q = scene.home_q_arm_rad
    T_world_palm = scene.T_world_palm(q)
    m, d = scene.model, scene.data
    hits = 0
    for _ in range(150):
        T_world_obj = np.eye(4)
        T_world_obj[:3, :3] = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        if np.linalg.det(T_world_obj[:3, :3]) < 0:
            T_world_obj[:3, 0] *= -1.0
        T_world_obj[:3, 3] = [rng.uniform(-0.05, 0.25), rng.uniform(-0.1, 0.1), rng.uniform(0.70, 1.25)]
        mode = CollisionMode(scene.open_hand_rad, attached="cup", T_palm_obj=np.linalg.inv(T_world_palm) @ T_world_obj)
        scene.set_configuration(q, mode)
        carried, others, _, limits = scene._carried_pairs(mode)
        brute = any(mujoco.mj_geomDistance(m, d, int(g), int(o), 0.01, None) < lim
                    for g in carried for o, lim in zip(others, limits))
        assert (scene._carried_hit(mode) is not None) == brute
        hits += brute
    assert 10 < hits < 140  # both answers were exercised
