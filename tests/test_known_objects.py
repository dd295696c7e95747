import json

import numpy as np
import pytest
import trimesh

from zerodex.known_objects import KnownObject, KnownObjectsError, load_known_objects, save_known_objects


def _pose(x):
    T = np.eye(4)
    T[:3, 3] = [x, 0.1, 0.75]
    return T


def test_known_objects_round_trip_mesh_and_pose(tmp_path):
    objs = [KnownObject("mug_0", "mug", trimesh.creation.cylinder(0.04, 0.1), _pose(0.2)), KnownObject("table", "table", trimesh.creation.box((1, 1, 0.05)), _pose(0), fixed=True)]
    save_known_objects(objs, tmp_path)
    back = load_known_objects(tmp_path)
    assert [o.name for o in back] == ["mug_0", "table"] and back[1].fixed
    assert np.allclose(back[0].mesh_obj.vertices, objs[0].mesh_obj.vertices, atol=1e-6)
    assert np.allclose(back[0].mesh_world().bounds, objs[0].mesh_world().bounds, atol=1e-6)


def test_capture_without_objects_has_none(tmp_path):
    assert load_known_objects(tmp_path) == ()


def test_bad_pose_is_named(tmp_path):
    save_known_objects([KnownObject("a", "box", trimesh.creation.box((0.1, 0.1, 0.1)), _pose(0))], tmp_path)
    path = tmp_path / "objects" / "objects.json"
    doc = json.loads(path.read_text())
    doc["objects"][0]["T_world_obj"][0][0] = 2.0
    path.write_text(json.dumps(doc))
    with pytest.raises(KnownObjectsError, match=r"objects\[0\].*object 'a'.*not orthonormal"):
        load_known_objects(tmp_path)


def test_missing_mesh_file_is_named(tmp_path):
    save_known_objects([KnownObject("a", "box", trimesh.creation.box((0.1, 0.1, 0.1)), _pose(0))], tmp_path)
    (tmp_path / "objects" / "a.ply").unlink()
    with pytest.raises(KnownObjectsError, match="cannot read mesh"):
        load_known_objects(tmp_path)
