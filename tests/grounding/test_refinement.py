import numpy as np
import pytest
import trimesh

from tests.grounding.helpers import mug_world
from zerodex.grounding.errors import NoCollisionFreePlacementError, RefinementError
from zerodex.grounding.refinement import (
    ConvexPieces,
    Obstacle,
    PlacedShape,
    SceneGeometry,
    grid_offsets,
    max_penetration_m,
    penetration,
    refine_placement,
)

CUBE = trimesh.creation.box((0.06, 0.06, 0.06))  # centred at its origin: bottom centre (0, 0, -0.03)


def tall_wall(x_min=0.05):
    wall = trimesh.creation.box((0.1, 0.4, 0.5))
    wall.apply_translation([x_min + 0.05, 0.0, 0.25])
    return Obstacle("wall", wall)


def test_refinement_lifts_a_placement_out_of_the_table():
    scene = SceneGeometry(table_height_m=0.70)
    r = refine_placement(CUBE, [0.1, 0.2, 0.685], scene)
    assert np.allclose(r.move_m, [0, 0, 0.02])
    assert np.allclose(r.point_world, [0.1, 0.2, 0.705])
    assert r.penetration_before_m == pytest.approx(0.015)
    assert r.penetration_after_m == 0.0
    assert r.positions_tested == 2 and r.moved


def test_collision_free_candidate_stays_put():
    scene = SceneGeometry((tall_wall(),), table_height_m=0.0)
    r = refine_placement(CUBE, [-0.1, 0.0, 0.0], scene)
    assert not r.moved and r.positions_tested == 1
    assert np.array_equal(r.point_world, [-0.1, 0.0, 0.0])


def test_when_vertical_moves_fail_the_nearest_sideways_move_wins():
    scene = SceneGeometry((tall_wall(0.05),), table_height_m=0.0)
    # The cube spans x in [0.03, 0.09] at x = 0.06: 4 cm into the wall, which is too tall to clear.
    r = refine_placement(CUBE, [0.03, 0.0, 0.0], scene)
    assert np.allclose(r.move_m, [-0.02, 0.0, 0.0])
    assert r.penetration_before_m == pytest.approx(0.01, abs=1e-6)
    assert r.positions_tested == 6  # zero, four vertical, then the first sideways move


def test_no_collision_free_position_is_a_typed_failure_with_the_least_penetration():
    block = trimesh.creation.box((0.4, 0.4, 0.4))
    block.apply_translation([0.0, 0.0, 0.2])
    scene = SceneGeometry((Obstacle("wall", block),), table_height_m=0.0)
    pattern = r"125 positions tested, least penetration [0-9.]+ mm \(into 'wall'\)"
    with pytest.raises(NoCollisionFreePlacementError, match=pattern) as exc:
        refine_placement(CUBE, [0.0, 0.0, 0.1], scene)
    assert exc.value.reason == "no_collision_free_placement"


def test_penetration_matches_trimesh_signed_distance_for_convex_shapes():
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.03)
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    box.apply_translation([0.07, 0.0, 0.05])
    scene = SceneGeometry((Obstacle("box", box),))
    shape = PlacedShape.from_mesh(sphere, anchor="origin")
    for x in (-0.01, 0.0, 0.01, 0.03):
        ours = penetration(shape, [x, 0.0, 0.05], scene).max_m
        pts = shape.pieces.samples + [x, 0.0, 0.05]
        reference = max(0.0, float(trimesh.proximity.signed_distance(box, pts).max()))
        assert ours == pytest.approx(reference, abs=1e-4), x
    assert penetration(shape, [-0.01, 0.0, 0.05], scene).max_m == pytest.approx(0.0, abs=1e-6)
    assert penetration(shape, [0.0, 0.0, 0.05], scene).max_m == pytest.approx(0.01, abs=1e-3)


def test_obstacle_edge_piercing_the_object_face_is_seen():
    # A thin blade enters the cube's side face by 1 cm: hardly any cube sample lies in the blade's
    # 2 mm sliver, but the blade's own samples lie inside the cube.
    blade = trimesh.creation.box((0.2, 0.002, 0.2))
    blade.apply_translation([0.1 + 0.02, 0.0, 0.0])
    scene = SceneGeometry((Obstacle("blade", blade),))
    pen = penetration(PlacedShape.from_mesh(CUBE, anchor="origin"), [0.0, 0.0, 0.0], scene)
    assert pen.deepest == "blade"
    assert pen.max_m == pytest.approx(0.01, abs=1e-3)


def test_anchor_conventions():
    scene = SceneGeometry(table_height_m=0.0)
    assert max_penetration_m(CUBE, [0, 0, 0], scene, anchor="bottom_centre") == 0.0
    assert max_penetration_m(CUBE, [0, 0, 0], scene, anchor="origin") == pytest.approx(0.03)
    shifted = CUBE.copy()
    shifted.apply_translation([0.5, 0.5, 0.5])
    assert max_penetration_m(shifted, [0, 0, -0.004], scene) == pytest.approx(0.004)


def test_table_bounds_limit_the_table():
    scene = SceneGeometry(table_height_m=0.0, table_bounds_xy=((-0.5, -0.5), (0.5, 0.5)))
    assert max_penetration_m(CUBE, [0.0, 0.0, -0.01], scene) == pytest.approx(0.01)
    assert max_penetration_m(CUBE, [1.0, 0.0, -0.01], scene) == 0.0


def test_mug_placed_on_another_mug_penetrates_it():
    mug, _, _ = mug_world()
    other, _, _ = mug_world((0.0, 0.0))
    scene = SceneGeometry((Obstacle("mug_b", other),), table_height_m=0.0)
    shape = PlacedShape.from_mesh(mug)
    assert shape.pieces.approximated  # the torus handle is not convex: its hull stands in
    assert penetration(shape, [0.0, 0.0, 0.05], scene).max_m > 0.03
    r = refine_placement(shape, [0.0, 0.0, 0.085], scene)
    assert np.allclose(r.move_m, [0.0, 0.0, 0.02])


def test_grid_offsets_order():
    off = grid_offsets()
    assert off.shape == (125, 3)
    assert len({tuple(np.round(o, 6)) for o in off}) == 125
    assert np.allclose(off[:5], [[0, 0, 0], [0, 0, 0.02], [0, 0, -0.02], [0, 0, 0.04], [0, 0, -0.04]])
    norms = np.linalg.norm(off[5:], axis=1)
    assert np.all(np.diff(norms) >= -1e-12)
    assert np.allclose(off[5], [-0.02, 0, 0])


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: refine_placement(CUBE, [0, 0], SceneGeometry()), "finite \\(3,\\) point"),
        (lambda: PlacedShape.from_mesh(CUBE, anchor="top"), "anchor must be"),
        (lambda: ConvexPieces.from_mesh(trimesh.Trimesh(), name="x"), "x: mesh has no faces"),
        (lambda: SceneGeometry((tall_wall(), tall_wall())), "unique"),
        (lambda: grid_offsets(0.04, 0.0), "step_m > 0"),
    ],
)
def test_bad_input_is_a_refinement_error(call, message):
    with pytest.raises(RefinementError, match=message):
        call()


def _u_container():
    """Bottom plate and two walls that share corner vertices exactly, concatenated as pieces."""
    parts = []
    for extents, centre in (((0.2, 0.2, 0.02), (0, 0, 0.01)), ((0.02, 0.2, 0.1), (-0.09, 0, 0.05)), ((0.02, 0.2, 0.1), (0.09, 0, 0.05))):
        b = trimesh.creation.box(extents)
        b.apply_translation(centre)
        parts.append(b)
    return trimesh.util.concatenate(parts)


def test_touching_pieces_stay_separate_so_a_cavity_stays_free():
    container = _u_container()
    scene = SceneGeometry((Obstacle("tray", container),), table_height_m=0.0)
    small = trimesh.creation.box((0.1, 0.1, 0.05))
    assert max_penetration_m(small, [0.0, 0.0, 0.02], scene) == pytest.approx(0.0, abs=1e-9)
    assert max_penetration_m(small, [0.0, 0.0, 0.01], scene) == pytest.approx(0.01, abs=1e-6)
    assert len(Obstacle("tray", container).pieces.planes) == 3


def test_triangle_soup_meshes_are_merged_into_solids():
    soup = CUBE.copy()
    soup.unmerge_vertices()
    assert len(soup.vertices) == 3 * len(soup.faces)
    pieces = ConvexPieces.from_mesh(soup)
    assert len(pieces.planes) == 1 and not pieces.approximated
    assert pieces.depth_of(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.029], [0.1, 0, 0]])) == pytest.approx([0.03, 0.001, 0.0])
