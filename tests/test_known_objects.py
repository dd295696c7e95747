import json

import numpy as np
import pytest
import trimesh

from zerodex.known_objects import KnownObject, KnownObjectsError, connected_pieces, load_known_objects, save_known_objects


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


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda T: T.__setitem__((0, 0), -1.0), "reflection"),
        (lambda T: T.__setitem__((3, 3), 2.0), r"last row must be \[0, 0, 0, 1\]"),
    ],
)
def test_a_pose_that_is_not_rigid_is_rejected(edit, match):
    T = _pose(0.0)
    edit(T)
    with pytest.raises(KnownObjectsError, match=rf"object 'a'.*{match}"):
        KnownObject("a", "box", trimesh.creation.box((0.1, 0.1, 0.1)), T)


def test_objects_json_that_is_not_utf8_is_named(tmp_path):
    save_known_objects([KnownObject("a", "box", trimesh.creation.box((0.1, 0.1, 0.1)), _pose(0))], tmp_path)
    (tmp_path / "objects" / "objects.json").write_bytes(b"\xff\xfe{}")
    with pytest.raises(KnownObjectsError, match=r"objects.json: cannot read"):
        load_known_objects(tmp_path)


def test_duplicate_object_names_on_load_are_named(tmp_path):
    save_known_objects([KnownObject("a", "box", trimesh.creation.box((0.1, 0.1, 0.1)), _pose(0))], tmp_path)
    path = tmp_path / "objects" / "objects.json"
    doc = json.loads(path.read_text())
    doc["objects"].append(dict(doc["objects"][0]))
    path.write_text(json.dumps(doc))
    with pytest.raises(KnownObjectsError, match=r"objects\[1\]: duplicate object name 'a'"):
        load_known_objects(tmp_path)


def test_connected_pieces_splits_disjoint_parts_and_falls_back_to_the_whole_mesh():
    a, b = trimesh.creation.box(extents=(0.02, 0.02, 0.02)), trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    b.apply_translation((0.1, 0.0, 0.0))
    assert len(connected_pieces(trimesh.util.concatenate([a, b]))) == 2
    sliver = trimesh.Trimesh(vertices=[[0, 0, 0], [1, 0, 0], [0, 1, 0]], faces=[[0, 1, 2]], process=False)
    assert connected_pieces(sliver) == [sliver]  # no piece of 4 vertices: the mesh itself


def test_hull_half_spaces_of_a_mesh_whose_hull_trimesh_must_rewind():
    """trimesh's convex_hull repairs an inconsistently wound hull with networkx (fix_winding): without
    it, the arm prior's neighbour hulls crashed a cluttered episode (seed 12)."""
    from zerodex.known_objects import hull_halfspaces

    box = trimesh.creation.box((0.1, 0.2, 0.3))
    faces = np.array(box.faces)
    faces[::3] = faces[::3, ::-1]  # a third of the faces wound the wrong way
    broken = trimesh.Trimesh(box.vertices, faces, process=False)
    trimesh.repair.fix_winding(broken)
    assert broken.is_winding_consistent
    planes = hull_halfspaces(trimesh.Trimesh(box.vertices, faces, process=False))
    inside, outside = np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, 0.2])
    assert np.all(planes[:, :3] @ inside <= planes[:, 3] + 1e-9)
    assert np.any(planes[:, :3] @ outside > planes[:, 3])
