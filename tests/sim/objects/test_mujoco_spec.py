"""Tests of putting objects into MuJoCo: compile, settle, mass, inertia, names, containers hold items."""

import mujoco
import numpy as np
import pytest

from zerodex.sim.objects import (
    ObjectLibraryError,
    add_object_to_spec,
    build_object,
    geom_name,
    inertia_of,
    list_categories,
    parse_geom_name,
    single_object_spec,
)
from zerodex.sim.objects.mujoco_spec import _object_spec
from zerodex.sim.objects.pieces import quat_wxyz_to_matrix

CONTAINERS = ("trash_bin", "bowl", "basket", "mug", "cup", "pot", "pan", "wok", "peg_board")


@pytest.mark.slow
@pytest.mark.parametrize("category", list_categories())
def test_object_alone_settles_upright_at_its_rest_height(category, settle, tilt_deg):
    for seed in (0, 1):
        obj = build_object(category, f"{category}_0", rng=np.random.default_rng(seed))
        model, data = settle(obj, seconds=1.0)
        assert model.body_mass[1] == pytest.approx(obj.mass_kg, rel=1e-9)
        assert np.abs(data.qvel).max() < 5e-3, f"{category} seed {seed} still moving: {data.qvel}"
        assert abs(data.qpos[2] - obj.rest_height_m) < 0.002, (
            f"{category} seed {seed}: z {data.qpos[2]:.4f} vs rest height {obj.rest_height_m:.4f}")
        assert tilt_deg(data.qpos[3:7]) < 3.0
        assert np.linalg.norm(data.qpos[:2]) < 0.003


def test_body_inertia_matches_mujocos_own_from_the_geom_densities():
    for category in ("mug", "hammer", "kettle", "crumpled_paper", "broom"):
        obj = build_object(category, "o", rng=np.random.default_rng(2))
        child = _object_spec(obj, free=True)
        child.body("root").explicitinertial = False
        m = child.compile()
        com, inertia, _ = inertia_of(obj)
        assert m.body_mass[1] == pytest.approx(obj.mass_kg, rel=0.03)
        R = quat_wxyz_to_matrix(m.body_iquat[1])
        assert np.allclose(m.body_ipos[1], com, atol=0.002)
        ours = np.sort(np.linalg.eigvalsh(inertia))
        assert np.allclose(np.sort(m.body_inertia[1]), ours, rtol=0.06), category
        assert np.allclose(R @ np.diag(m.body_inertia[1]) @ R.T, inertia, rtol=0.1, atol=0.06 * ours.max())


@pytest.mark.parametrize("category", CONTAINERS)
def test_containers_hold_a_small_sphere_dropped_into_their_opening(category, tilt_deg):
    obj = build_object(category, f"{category}_0", rng=np.random.default_rng(4))
    region = obj.region("opening")
    spec = single_object_spec(obj)
    half = 0.5 * min(np.subtract(region.box_max_obj, region.box_min_obj)[:2])
    r = min(0.012, 0.6 * half)
    top = obj.bounds_obj()[1, 2]
    ball = spec.worldbody.add_body(name="ball", pos=[region.center_obj[0], region.center_obj[1], obj.rest_height_m + top + 0.03])
    ball.add_freejoint()
    ball.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[r, 0, 0], mass=0.02)
    model = spec.compile()
    data = mujoco.MjData(model)
    for _ in range(750):
        mujoco.mj_step(model, data)
    obj_pos, obj_quat = data.qpos[0:3], data.qpos[3:7]
    ball_pos = data.qpos[7:10]
    R = quat_wxyz_to_matrix(obj_quat)
    ball_obj = R.T @ (ball_pos - obj_pos)
    assert region.contains_obj(ball_obj)[0], f"{category}: ball at {ball_obj} left the opening"
    assert ball_obj[2] < top, f"{category}: ball at {ball_obj} rests above the rim"
    assert np.abs(data.qvel[6:9]).max() < 0.02 and np.abs(data.qvel[:6]).max() < 0.02
    assert tilt_deg(obj_quat) < 3.0


def test_geoms_are_named_object_part_piece_index():
    obj = build_object("mug", "mug_3")
    spec = mujoco.MjSpec()
    body = add_object_to_spec(spec.worldbody, obj, (0.1, 0.2, 0.0), name_prefix="s1_")
    assert body.name == "s1_mug_3"
    assert spec.find_default("s1_mug_3/main").geom.condim == obj.condim
    model = spec.compile()
    names = [model.geom(i).name for i in range(model.ngeom)]
    assert names == [geom_name(obj, i, "s1_") for i in range(len(obj.pieces))]
    assert parse_geom_name(names[-1]) == ("s1_mug_3", "grasp", len(obj.pieces) - 1)
    assert parse_geom_name("table") is None
    assert model.joint(0).name == "s1_mug_3/free"
    assert np.allclose(model.body_pos[1], [0.1, 0.2, 0.0])
    assert set(model.geom_condim) == {obj.condim}
    assert np.allclose(model.geom_friction, obj.friction)


def test_mesh_pieces_land_where_their_object_frame_vertices_say():
    obj = build_object("kettle", "k")
    spec = mujoco.MjSpec()
    add_object_to_spec(spec.worldbody, obj, (0.3, -0.2, 0.1), free=False)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    i = next(i for i, p in enumerate(obj.pieces) if p.kind == "mesh")
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, geom_name(obj, i))
    mesh_id = model.geom_dataid[gid]
    a, n = model.mesh_vertadr[mesh_id], model.mesh_vertnum[mesh_id]
    verts_world = data.geom_xpos[gid] + model.mesh_vert[a:a + n] @ data.geom_xmat[gid].reshape(3, 3).T
    expected = np.asarray(obj.pieces[i].vertices_obj) + [0.3, -0.2, 0.1]
    assert np.allclose(np.sort(verts_world, axis=0)[[0, -1]], np.sort(expected, axis=0)[[0, -1]], atol=1e-6)


def test_fixed_object_has_no_joint_and_free_needs_the_world_body():
    obj = build_object("stove", "stove_0")
    spec = mujoco.MjSpec()
    table = spec.worldbody.add_body(name="table", pos=[0, 0, 0.7])
    add_object_to_spec(table, obj, (0.0, 0.0, 0.02), free=False)
    model = spec.compile()
    assert model.njnt == 0 and model.body_parentid[2] == 1
    with pytest.raises(ObjectLibraryError, match="must be a child of the world body, not of 'table'"):
        add_object_to_spec(table, build_object("mug", "m"), (0, 0, 0))


def test_a_held_object_slides_along_its_z_axis_against_its_friction():
    from zerodex.sim.objects import SlideHold

    peg = build_object("peg", "peg", rng=np.random.default_rng(1)).with_hold(SlideHold(15.0, 0.014, 0.01))
    assert peg.hold.armature_kg == 0.05 and build_object("peg", "peg").hold is None
    spec = mujoco.MjSpec()
    add_object_to_spec(spec.worldbody, peg, (0.1, 0.2, 0.3), free=True)
    model = spec.compile()
    data = mujoco.MjData(model)
    assert model.njnt == 1 and model.jnt_type[0] == mujoco.mjtJoint.mjJNT_SLIDE
    assert mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, 0) == "peg/slide"
    assert model.dof_frictionloss[0] == 15.0 and np.allclose(model.jnt_range[0], [-0.014, 0.01])
    mujoco.mj_step(model, data, nstep=500)  # its own weight (0.1 to 0.3 N) does not move it
    assert abs(data.qpos[0]) < 1e-5
    data.xfrc_applied[1] = [3.0, -2.0, -30.0, 0.0, 0.0, 0.0]  # a push over the friction moves it down only
    mujoco.mj_step(model, data, nstep=100)
    assert data.qpos[0] == pytest.approx(-0.014, abs=1e-3)  # to the end of its travel
    assert np.allclose(data.xpos[1][:2], [0.1, 0.2])
    with pytest.raises(ObjectLibraryError, match="travel_down_m must be > 0"):
        SlideHold(15.0, 0.0)


@pytest.mark.parametrize(
    "pos,quat,match",
    [((0, 0), (1, 0, 0, 0), "pos_world must be 3 finite"), ((0, 0, 0), (1, 1, 0, 0), "quat_world_wxyz must be a unit")],
)
def test_bad_poses_are_rejected(pos, quat, match):
    with pytest.raises(ObjectLibraryError, match=match):
        add_object_to_spec(mujoco.MjSpec().worldbody, build_object("mug", "m"), pos, quat)


def test_simulation_of_an_object_is_deterministic(settle):
    obj = build_object("crumpled_paper", "p", rng=np.random.default_rng(9))
    _, d1 = settle(obj, seconds=0.3, drop_height_m=0.05)
    _, d2 = settle(build_object("crumpled_paper", "p", rng=np.random.default_rng(9)), seconds=0.3, drop_height_m=0.05)
    assert np.array_equal(d1.qpos, d2.qpos)


def test_many_objects_compile_together_in_one_scene():
    spec = mujoco.MjSpec()
    rng = np.random.default_rng(0)
    for k, c in enumerate(list_categories()):
        add_object_to_spec(spec.worldbody, build_object(c, f"{c}_{k}", rng=rng), (0.5 * k, 0.0, 0.1))
    model = spec.compile()
    assert model.nbody == len(list_categories()) + 1
    assert model.njnt == len(list_categories())


def test_tiny_debris_gets_an_inertia_floor_and_larger_objects_keep_theirs():
    from zerodex.sim.objects.mujoco_spec import MIN_GYRATION_RADIUS_M

    crumb = build_object("debris", "d", rng=np.random.default_rng(0))
    m = single_object_spec(crumb).compile()
    assert m.body_inertia[1].min() >= crumb.mass_kg * MIN_GYRATION_RADIUS_M**2 * (1 - 1e-9)
    mug = build_object("mug", "m")
    m = single_object_spec(mug).compile()
    assert np.allclose(np.sort(m.body_inertia[1]), np.sort(np.linalg.eigvalsh(inertia_of(mug)[1])), rtol=1e-6)
