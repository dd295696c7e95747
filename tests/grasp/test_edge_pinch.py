"""The edge pinch of a flat object overhanging the table's edge: where it overhangs, the thumb under
it and a finger over it, the wrist towards the arm's base; nothing when too little overhangs."""

import numpy as np
import pytest
import trimesh

from zerodex.grasp.edge_pinch import MIN_OVERHANG_M, EdgePinchSettings, edge_overhang, edge_pinch_grasps
from zerodex.grasp.errors import GraspError
from zerodex.grasp.scene import GraspObject, GraspScene

TABLE_TOP_Z = 0.75
EDGE_Y = -0.45
BASE_XY = np.array([-0.40, 0.0])
SIZE = (0.10, 0.13, 0.006)  # a wrapper: 10 x 13 cm, 6 mm thick


def _table() -> trimesh.Trimesh:
    table = trimesh.creation.box((1.2, 0.9, 0.04))
    table.apply_translation((0.0, 0.0, TABLE_TOP_Z - 0.02))
    return table


def _slab_pose(past_m: float, x: float = -0.03) -> np.ndarray:
    """The slab on the table, its outer side `past_m` past the -y edge."""
    T = np.eye(4)
    T[:3, 3] = (x, EDGE_Y - past_m + SIZE[1] / 2, TABLE_TOP_Z + SIZE[2] / 2)
    return T


@pytest.fixture(scope="module")
def scene():
    return GraspScene(GraspObject.from_mesh("trash", trimesh.creation.box(SIZE)))


def _world(mesh: trimesh.Trimesh, T: np.ndarray) -> trimesh.Trimesh:
    out = mesh.copy()
    out.apply_transform(T)
    return out


def test_the_overhang_is_measured_on_the_edge_the_object_crosses():
    slab = trimesh.creation.box(SIZE)
    low = edge_overhang(_world(slab, _slab_pose(0.027)), _table())
    assert low.side == -1.0 and low.edge_y_m == pytest.approx(EDGE_Y) and low.past_m == pytest.approx(0.027)
    T = _slab_pose(0.0)
    T[1, 3] = 0.45 + 0.02 - SIZE[1] / 2  # 2 cm past the +y edge
    high = edge_overhang(_world(slab, T), _table())
    assert high.side == 1.0 and high.edge_y_m == pytest.approx(0.45) and high.past_m == pytest.approx(0.02)


def test_pinches_hold_the_overhang_thumb_under_and_a_finger_over_with_the_wrist_towards_the_base(scene):
    T_world_obj = _slab_pose(0.027)
    edge = edge_overhang(_world(trimesh.creation.box(SIZE), T_world_obj), _table())
    grasps = edge_pinch_grasps(scene, T_world_obj, edge, BASE_XY)
    assert grasps, "no edge pinch of a slab 2.7 cm over the edge"
    assert [g.score for g in grasps] == sorted((g.score for g in grasps), reverse=True)
    for g in grasps:
        assert g.method == "edge_pinch" and g.validation is None
        by = {c.finger: c for c in g.contacts}
        assert "thumb" in by and {"index", "middle"} & set(by)
        thumb_z = by["thumb"].p_obj[2]
        finger_z = max(by[f].p_obj[2] for f in ("index", "middle") if f in by)
        assert thumb_z < 0.0 < finger_z  # under the slab's mid-plane and over it (object frame: centre 0)
        T_world_palm = T_world_obj @ g.T_obj_palm
        wrist = -T_world_palm[:3, 0]
        assert wrist[0] < 0.0 and wrist[1] < 0.0  # out of the table and towards the base's side
        assert np.all(g.q_squeeze_rad >= g.q_grasp_rad - 1e-12)
        # the thumb touches the slab past the edge, clear of the table's side
        thumb_world = T_world_obj[:3, :3] @ np.array(by["thumb"].p_obj) + T_world_obj[:3, 3]
        assert thumb_world[1] < EDGE_Y - EdgePinchSettings().inset_m / 2


def test_too_little_overhang_gives_no_pinch(scene):
    T_world_obj = _slab_pose(MIN_OVERHANG_M - 0.006)
    edge = edge_overhang(_world(trimesh.creation.box(SIZE), T_world_obj), _table())
    assert edge_pinch_grasps(scene, T_world_obj, edge, BASE_XY) == []


def test_bad_settings_are_grasp_errors():
    with pytest.raises(GraspError, match="pitches_deg"):
        EdgePinchSettings(pitches_deg=(25.0, 95.0))
    with pytest.raises(GraspError, match="inset_m"):
        EdgePinchSettings(inset_m=MIN_OVERHANG_M)
    with pytest.raises(GraspError, match="yaws_deg"):
        EdgePinchSettings(yaws_deg=())
    with pytest.raises(GraspError, match="squeeze_rad"):
        EdgePinchSettings(squeeze_rad=-0.1)
    with pytest.raises(GraspError, match="thumb_squeeze_rad"):
        EdgePinchSettings(thumb_squeeze_rad=0.7)
    assert EdgePinchSettings(squeeze_rad=0.2).closing.squeeze_margin_rad[:5] == (0.2,) * 5
    assert EdgePinchSettings(squeeze_rad=0.2, thumb_squeeze_rad=0.1).closing.squeeze_margin_rad[3:5] == (0.2, 0.1)
