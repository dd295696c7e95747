"""The known objects handed to the pipeline: every object's mesh at its pose, and the table as the simulator has it."""

from types import SimpleNamespace

import mujoco
import numpy as np
import pytest

from zerodex.geometry.se3 import transform_points
from zerodex.sim.cameras import default_rig
from zerodex.sim.known import known_objects_from_scene
from zerodex.sim.objects import build_object
from zerodex.sim.world import TABLE_TOP_Z_M, PlacedObject, build_world

RIG = default_rig(n_cameras=2, width=160, height=120)


@pytest.fixture(scope="module")
def world():
    mug = build_object("mug", "mug", rng=np.random.default_rng(3))
    w = build_world([PlacedObject(mug, (0.05, -0.1, TABLE_TOP_Z_M + mug.rest_height_m))], RIG, include_robot=False)
    yield w
    w.close()


def test_known_table_is_the_simulated_table_top(world):
    known = {k.name: k for k in known_objects_from_scene(SimpleNamespace(world=world))}
    table = known["table"]
    assert table.fixed
    corners_world = transform_points(table.T_world_obj, np.asarray(table.mesh_obj.vertices))
    gid = mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_GEOM, "table/top")
    assert gid >= 0
    centre, half = world.model.geom_pos[gid], world.model.geom_size[gid]
    lo_sim, hi_sim = centre - half, centre + half
    assert corners_world[:, 2].max() == pytest.approx(hi_sim[2], abs=1e-9)
    assert hi_sim[2] == pytest.approx(TABLE_TOP_Z_M, abs=1e-9)
    np.testing.assert_allclose(corners_world.min(axis=0), lo_sim, atol=1e-9)  # the same slab, not only its top
    np.testing.assert_allclose(corners_world.max(axis=0), hi_sim, atol=1e-9)


def test_every_object_is_known_at_its_current_pose(world):
    known = {k.name: k for k in known_objects_from_scene(SimpleNamespace(world=world))}
    assert set(known) == {"mug", "table"}
    np.testing.assert_allclose(known["mug"].T_world_obj, world.T_world_obj("mug"))
    assert known["mug"].category == "mug" and len(known["mug"].mesh_obj.faces) > 0
