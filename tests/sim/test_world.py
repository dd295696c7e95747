"""Scene composition: compiled model contents, segmentation labels, settling, the robot at home."""

import mujoco
import numpy as np
import pytest

from zerodex.sim.cameras import default_rig
from zerodex.sim.errors import SimError
from zerodex.sim.objects import build_object
from zerodex.sim.world import (
    MAX_PENETRATION_M,
    TABLE_TOP_Z_M,
    PlacedObject,
    build_world,
)

RIG = default_rig(n_cameras=2, width=160, height=120)


def _objects():
    rng = np.random.default_rng(5)
    mug = build_object("mug", "mug", rng=rng)
    box = build_object("box", "box", rng=rng)
    apple = build_object("apple", "apple", rng=rng)
    # dropped from 1 cm, slightly tilted: settling has real work to do
    tilt = (np.cos(0.05), np.sin(0.05), 0.0, 0.0)
    return [
        PlacedObject(mug, (0.05, -0.15, TABLE_TOP_Z_M + mug.rest_height_m + 0.01), tilt),
        PlacedObject(box, (0.15, 0.10, TABLE_TOP_Z_M + box.rest_height_m + 0.01)),
        PlacedObject(apple, (-0.05, 0.12, TABLE_TOP_Z_M + apple.rest_height_m + 0.01)),
    ]


@pytest.fixture(scope="module")
def world():
    w = build_world(_objects(), RIG, include_robot=False)
    yield w
    w.close()


def test_settling_brings_everything_to_rest_without_interpenetration(world):
    before = {n: world.T_world_obj(n)[2, 3] for n in world.objects}
    report = world.settle()
    assert report.at_rest
    assert report.max_penetration_m <= MAX_PENETRATION_M
    for name in world.objects:
        lin, ang = world.object_speeds(name)
        assert lin < 2e-3 and ang < 2e-2
        T = world.T_world_obj(name)
        assert T[2, 3] < before[name]  # it fell onto the table
        obj = world.objects[name]
        assert T[2, 3] == pytest.approx(TABLE_TOP_Z_M + obj.rest_height_m, abs=2e-3)
        assert T[2, 2] > np.cos(np.radians(3))  # and stands upright


def test_every_object_geom_is_labelled_with_its_object_and_part(world):
    m = world.model
    for g in range(m.ngeom):
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        obj, _, rest = name.partition("/")
        if obj in world.objects:
            assert world.labels[world.geom_label[g]] == (obj, rest.split("/")[0])
    assert world.labels[0] == ("background", "")
    assert ("table", "top") in world.labels
    mug = world.objects["mug"]
    for part in mug.part_names:
        ids = world.part_geom_ids("mug", part)
        assert len(ids) == len(mug.piece_indices(part)) > 0


def test_cameras_of_the_rig_are_in_the_model(world):
    for cam in RIG:
        assert mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_CAMERA, cam.name) >= 0
    assert world.model.vis.global_.offwidth >= 160


def test_set_object_pose_teleports_a_free_object(world):
    T = world.T_world_obj("box")
    T[:3, 3] += [0.0, 0.02, 0.0]
    world.set_object_pose("box", T)
    assert np.allclose(world.T_world_obj("box"), T, atol=1e-9)
    with pytest.raises(SimError, match="no object named 'ghost'"):
        world.T_world_obj("ghost")


def test_duplicate_object_names_are_refused():
    objs = _objects()
    with pytest.raises(SimError, match="unique"):
        build_world([objs[0], objs[0]], RIG, include_robot=False)


def test_robot_at_home_touches_nothing_and_stays_put_while_settling():
    w = build_world(_objects()[:1], RIG, include_robot=True)
    q_home = w.robot.arm_qpos()
    assert w.robot.robot_contacts(max_penetration_m=0.0) == []
    w.settle()
    assert np.allclose(w.robot.arm_qpos(), q_home, atol=2e-3)
    assert w.robot.robot_contacts(max_penetration_m=0.0) == []
    hand_labels = {w.labels[w.geom_label[g]] for g in w.robot.hand_geom_ids}
    assert hand_labels == {("robot", "hand")}
    w.close()
