"""Tests of ObjectModel: labelled meshes, part meshes, part centres and regions, for every category."""

import numpy as np
import pytest
import trimesh

from zerodex.sim.objects import (
    ObjectLibraryError,
    ObjectModel,
    PartRegion,
    build_object,
    list_categories,
)
from zerodex.sim.objects.model import REGION_PARTS
from zerodex.sim.objects.pieces import GeomPiece

RGBA = (0.5, 0.5, 0.5, 1.0)


def _objects(seed=3):
    return [build_object(c, f"{c}_0", rng=np.random.default_rng(seed)) for c in list_categories()]


OBJECTS = _objects()


@pytest.mark.parametrize("obj", OBJECTS, ids=lambda o: o.category)
def test_mesh_faces_carry_their_piece_and_part(obj):
    mesh = obj.mesh_obj()
    assert mesh.metadata["part_names"] == obj.part_names
    labels = obj.face_part_labels()
    assert len(labels) == len(mesh.faces)
    pieces = mesh.face_attributes["piece_index"]
    assert set(pieces) == set(range(len(obj.pieces)))
    for i, piece in enumerate(obj.pieces):
        assert set(labels[pieces == i]) == {piece.part}
    assert all(obj.pieces[i].mesh_obj().is_watertight for i in range(len(obj.pieces)))


@pytest.mark.parametrize("obj", OBJECTS, ids=lambda o: o.category)
def test_every_declared_part_has_a_mesh(obj):
    total = 0
    for part in obj.part_names:
        m = obj.part_mesh_obj(part)
        assert len(m.faces) > 0 and m.area > 0
        total += len(m.faces)
    assert total >= len(obj.mesh_obj().faces)


@pytest.mark.parametrize("obj", OBJECTS, ids=lambda o: o.category)
def test_part_centres_lie_on_or_in_their_parts(obj):
    for part in obj.part_names:
        c = obj.part_center_obj(part)
        if part in [r.part for r in obj.regions]:
            region = obj.region(part)
            assert region.contains_obj(c)[0], f"{obj.category}.{part}: centre {c} outside its region"
            continue
        if part == "body":  # the body of a hollow object is centred in its cavity: inside its hull
            assert trimesh.convex.convex_hull(obj.mesh_obj()).contains([c])[0], f"{obj.category}: body centre {c}"
            continue
        mesh = obj.part_mesh_obj(part)
        lo, hi = mesh.bounds
        assert np.all(c >= lo - 1e-9) and np.all(c <= hi + 1e-9)
        inside = any(trimesh.convex.convex_hull(obj.pieces[i].mesh_obj()).contains([c])[0]
                     for i in obj.piece_indices(part))
        _, dist, _ = trimesh.proximity.closest_point(mesh, [c])
        assert inside or dist[0] <= 0.3 * np.ptp(mesh.bounds, axis=0).max(), (
            f"{obj.category}.{part}: centre {c} is {dist[0]:.4f} m from the part")


@pytest.mark.parametrize("obj", [o for o in OBJECTS if o.regions], ids=lambda o: o.category)
def test_regions_lie_within_the_object_footprint(obj):
    lo, hi = obj.bounds_obj()
    for r in obj.regions:
        assert r.part in REGION_PARTS
        assert np.all(np.asarray(r.box_min_obj[:2]) >= lo[:2] - 0.025)
        assert np.all(np.asarray(r.box_max_obj[:2]) <= hi[:2] + 0.025)
        floor = obj.part_mesh_obj(r.part).bounds
        assert r.center_obj[2] >= floor[1, 2] - 1e-6, f"{obj.category}: region centre below its floor/support"


def test_opening_centre_is_the_cavity_centre_not_the_floor():
    mug = build_object("mug", "mug_0")
    c = mug.part_center_obj("opening")
    assert np.allclose(c[:2], 0.0)
    assert 0.3 * mug.params.height_m < c[2] < 0.7 * mug.params.height_m


def test_compact_objects_share_body_and_grasp_pieces():
    apple = build_object("apple", "a")
    assert apple.piece_indices("grasp") == (0,)
    assert 0 in apple.piece_indices("body")
    assert np.allclose(apple.part_center_obj("grasp"), 0.0, atol=2e-3)


def test_region_contains_points_inside_its_box():
    r = PartRegion("opening", (0.0, 0.0, 0.05), (-0.02, -0.02, 0.0), (0.02, 0.02, 0.1))
    assert list(r.contains_obj([[0, 0, 0.05], [0.03, 0, 0.05], [0, 0, -0.01]])) == [True, False, False]
    with pytest.raises(ObjectLibraryError, match="must exceed"):
        PartRegion("opening", (0, 0, 0), (0, 0, 0), (0.1, 0.1, 0.0))


def test_unknown_part_and_missing_region_raise_typed_errors():
    mug = build_object("mug", "mug_0")
    with pytest.raises(ObjectLibraryError, match="no part 'spout'; parts: \\['grasp', 'body', 'opening'\\]"):
        mug.part_center_obj("spout")
    with pytest.raises(ObjectLibraryError, match="no region for part 'support'"):
        mug.region("support")


def test_model_rejects_parts_that_do_not_match_its_pieces():
    piece = GeomPiece("sphere", (0.02,), (0, 0, 0.02), (1, 0, 0, 0), "body", RGBA)
    with pytest.raises(ObjectLibraryError, match="has no 'grasp' part"):
        ObjectModel("x", "thing", (piece,), 0.1, (1, 0.005, 0.0001), 0.0, ("body",))
    with pytest.raises(ObjectLibraryError, match="differ from the parts of its pieces"):
        ObjectModel("x", "thing", (piece,), 0.1, (1, 0.005, 0.0001), 0.0, ("body", "grasp"))


def test_returned_meshes_and_centres_are_copies():
    bin_ = build_object("trash_bin", "bin")
    before = bin_.bounds_obj()
    m = bin_.mesh_obj()
    m.vertices += 1.0
    bin_.part_mesh_obj("grasp").vertices[:] = 0.0
    c = bin_.part_center_obj("grasp")
    c[:] = 9.0
    assert np.array_equal(bin_.bounds_obj(), before)
    assert not np.allclose(bin_.part_center_obj("grasp"), 9.0)
    assert bin_.part_mesh_obj("grasp").area > 0
