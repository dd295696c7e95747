import numpy as np
import pytest
import trimesh

from tests.grasp.helpers import CAN_RADIUS_M, can_object, wrap_pose
from zerodex.grasp.errors import GraspError
from zerodex.grasp.hand_model import HandModel, command_from_normalized
from zerodex.grasp.scene import GraspObject, GraspScene, PhysicsSettings, coarse_hull


@pytest.fixture(scope="module")
def scene():
    return GraspScene(can_object(), HandModel.load())


def test_object_mass_is_hull_volume_times_density(scene):
    obj = scene.object
    expected = np.pi * CAN_RADIUS_M ** 2 * 0.12 * obj.density_kg_m3
    assert obj.mass_kg == pytest.approx(expected, rel=0.01)  # 32-sided prism vs cylinder
    assert scene.mass_kg == pytest.approx(obj.mass_kg, rel=1e-6)
    assert obj.size_m == pytest.approx(0.06)


def test_an_object_pickles_without_what_its_meshes_cached_and_keeps_its_geometry():
    """Validation workers receive the object pickled: a nearest-point query leaves an r-tree in the
    trimesh cache, whose C handle must not travel (its destructor fails in the worker)."""
    import multiprocessing
    import pickle

    obj = GraspObject("box", (trimesh.creation.box(extents=(0.04, 0.05, 0.06)),), 400.0)
    trimesh.proximity.closest_point(obj.hulls_obj[0], np.zeros((1, 3)))  # builds the hull's triangles_tree
    assert "triangles_tree" in obj.hulls_obj[0]._cache.cache
    back = pickle.loads(pickle.dumps(obj))
    assert back.name == "box" and back.density_kg_m3 == 400.0
    assert back.mass_kg == pytest.approx(obj.mass_kg) and back.size_m == pytest.approx(obj.size_m)
    assert np.array_equal(back.pieces_obj[0].faces, obj.pieces_obj[0].faces)
    assert all("triangles_tree" not in m._cache.cache for m in back.pieces_obj + back.hulls_obj)
    with multiprocessing.get_context("spawn").Pool(1) as pool:  # and it arrives whole in another process
        assert pool.apply(_mass_of, (obj,)) == pytest.approx(obj.mass_kg)


def _mass_of(obj: GraspObject) -> float:
    return obj.mass_kg


def test_object_rejects_empty_flat_or_massless_input():
    with pytest.raises(GraspError, match="no pieces"):
        GraspObject("x", ())
    with pytest.raises(GraspError, match="flat"):
        GraspObject.from_mesh("x", trimesh.creation.box(extents=[0.1, 0.1, 0.0]))
    with pytest.raises(GraspError, match="density"):
        GraspObject.from_mesh("x", trimesh.creation.box(), density_kg_m3=0.0)
    with pytest.raises(GraspError, match="condim"):
        PhysicsSettings(condim=2)


def test_scene_uses_the_protocol_physics_and_no_hand_self_collision(scene):
    m = scene.model
    assert m.opt.gravity.tolist() == [0.0, 0.0, 0.0]
    assert m.opt.cone == 1 and m.opt.impratio == 10.0  # elliptic cones
    hand_geoms = np.concatenate(list(scene.finger_geoms.values()))
    for g in hand_geoms:
        assert m.geom_friction[g].tolist() == pytest.approx([0.6, 0.02, 0.0001])
        for h in hand_geoms:
            assert not (m.geom_contype[g] & m.geom_conaffinity[h])
        assert m.geom_contype[g] & m.geom_conaffinity[scene.object_geoms[0]]


def test_distances_see_touch_separation_and_penetration(scene):
    q = command_from_normalized(np.array([0, 0, 0, 0, 0, 0.3]))
    scene.set_grasp(wrap_pose(offset_m=0.0), q)
    assert abs(scene.finger_distance("palm")) < 0.004  # flat palm on the side of the can (coarse palm hull)
    scene.set_grasp(wrap_pose(offset_m=0.05), q)
    assert scene.finger_distance("palm") == pytest.approx(0.05, abs=0.004)
    scene.set_grasp(wrap_pose(offset_m=-0.02), q)
    assert scene.finger_distance("palm") == pytest.approx(-0.02, abs=0.004)


def test_coarse_hull_lies_inside_the_finger_links_within_1_5_mm():
    hand = HandModel.load()
    for body, mesh in hand.link_meshes.items():
        if hand.body_finger[body] == "palm":
            continue
        full = mesh.convex_hull
        d = trimesh.proximity.signed_distance(coarse_hull(mesh, 96), full.vertices)  # > 0 inside
        assert -d.min() < 0.0015


def test_the_scene_drives_the_hand_with_the_robot_descriptions_servos(scene):
    import mujoco

    from zerodex.robot import HAND_DOF_NAMES
    from zerodex.robot.hand_drive import HAND_GAINS, HAND_JOINT_DAMPING

    m = scene.model
    for dof in HAND_DOF_NAMES:
        a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, dof)
        assert m.actuator_gainprm[a, 0] == pytest.approx(HAND_GAINS[dof].kp)
        assert m.actuator_forcerange[a].tolist() == pytest.approx([-HAND_GAINS[dof].force_limit_nm, HAND_GAINS[dof].force_limit_nm])
        j = m.actuator_trnid[a, 0]
        assert m.dof_damping[m.jnt_dofadr[j]] == pytest.approx(HAND_JOINT_DAMPING)


def test_the_broad_phase_gives_the_same_distances_as_every_pair(scene):
    import mujoco

    T = wrap_pose(60.0, 0.01)
    scene.set_grasp(T, command_from_normalized(np.array([0.3, 0.3, 0.3, 0.3, 0.5, 0.3])))
    fromto = np.zeros(6)
    for finger, geoms in scene.finger_geoms.items():
        full = min(min(mujoco.mj_geomDistance(scene.model, scene.data, int(g), int(o), 0.05, fromto)
                       for o in scene.object_geoms) for g in geoms)
        assert scene.finger_distance(finger, 0.05) == pytest.approx(min(full, 0.05), abs=1e-9)


def test_approach_penetration_is_zero_from_outside_and_deep_through_the_object(scene):
    """The pregrasp hand backed off along the palm's z: from the can's near side it stays clear;
    a palm on the far side, facing away, backs off straight through the can."""
    q_open = command_from_normalized(np.zeros(6))
    backs = (0.02, 0.04, 0.06, 0.08, 0.10)
    T_near = wrap_pose(offset_m=0.02)
    assert scene.approach_penetration_m(T_near, q_open, backs) == 0.0
    T_far = T_near.copy()
    T_far[:3, 3] = -T_near[:3, 3]  # behind the can, still facing -x: backing off goes through it
    assert scene.approach_penetration_m(T_far, q_open, backs) > 0.01


def test_approach_penetration_counts_the_support_and_follows_the_given_direction(scene):
    """With a support plane the hand's shortfall under its clearance counts as penetration; the
    back-off follows `approach_palm` (palm frame): with the palm's x along the can's axis, a
    direction tilted 60 degrees against the way up backs the hand off upwards, clear of the plane."""
    from zerodex.grasp.support import SupportPlane

    q_open = command_from_normalized(np.zeros(6))
    T = wrap_pose(angle_deg=90.0, offset_m=0.02)  # palm x along the can's axis (object z)
    backs = (0.02, 0.05)
    scene.set_grasp(T, q_open)
    low = scene.lowest_hand_height_m(SupportPlane(np.array([0.0, 0.0, 1.0]), 0.0, clearance_m=0.0))
    support = SupportPlane(np.array([0.0, 0.0, 1.0]), low + 0.001, clearance_m=0.006)  # 7 mm short at the grasp
    assert scene.approach_penetration_m(T, q_open, backs) == 0.0
    assert scene.approach_penetration_m(T, q_open, backs, support=support) == pytest.approx(0.007, abs=1e-6)
    s = np.sin(np.radians(60.0))
    up = np.array([-s, 0.0, 0.5]) if T[2, 0] > 0 else np.array([s, 0.0, 0.5])  # backed off against it: rises
    assert scene.approach_penetration_m(T, q_open, backs, up, support) == 0.0


def test_approach_clear_keeps_order_and_drops_the_grasps_that_sweep_through():
    from zerodex.grasp.generate import approach_clear
    from zerodex.grasp.grasp import Grasp

    scene = GraspScene(can_object(), HandModel.load())
    q_open = command_from_normalized(np.zeros(6))
    near = wrap_pose(offset_m=0.02)
    far = near.copy()
    far[:3, 3] = -near[:3, 3]

    def grasp(T, label):
        return Grasp("can", T, q_open, q_open, q_open, (), "template", 1.0, label=label)

    kept, dropped = approach_clear(scene, (grasp(near, "a"), grasp(far, "b"), grasp(near, "c")))
    assert [g.label for g in kept] == ["a", "c"] and dropped == 1
