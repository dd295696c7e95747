"""Estimated poses settle on their supports, levelled on the face they rest on, and only for resting contact."""

import numpy as np
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from zerodex.execution.support import settle_on_supports
from zerodex.known_objects import KnownObject


def _at(name, mesh, xyz, fixed=False, tilt_deg=0.0):
    T = np.eye(4)
    a = np.radians(tilt_deg)
    T[:3, :3] = [[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]]
    T[:3, 3] = xyz
    return KnownObject(name, name, mesh, T, fixed=fixed)


def _scene(can_z, tilt_deg=0.0):
    table = _at("table", trimesh.creation.box((1.0, 1.0, 0.04)), (0, 0, 0.73), fixed=True)   # top at 0.75
    stove = _at("stove", trimesh.creation.box((0.3, 0.3, 0.05)), (0.3, 0.3, 0.775), fixed=True)  # top at 0.80
    can = _at("can", trimesh.creation.cylinder(radius=0.03, height=0.1), (0.0, 0.0, can_z), tilt_deg=tilt_deg)
    pan = _at("pan", trimesh.creation.box((0.1, 0.1, 0.02)), (0.3, 0.3, 0.80 + 0.01 - 0.004))   # 4 mm into the stove
    far = _at("far", trimesh.creation.box((0.05, 0.05, 0.05)), (-0.3, -0.3, 0.75 + 0.025 + 0.03))  # 3 cm above: held, not resting
    return [table, stove, can, pan, far]


def _lowest(obj):
    return obj.mesh_world().vertices[:, 2].min()


def test_resting_objects_touch_their_support_and_others_stay():
    known, moved = settle_on_supports(_scene(can_z=0.75 + 0.05 - 0.003, tilt_deg=2.0))
    by = {o.name: o for o in known}
    assert abs(_lowest(by["can"]) - 0.75) < 1e-9 and abs(_lowest(by["pan"]) - 0.80) < 1e-9
    assert np.allclose(by["can"].T_world_obj[:3, :3], _scene(0.797, 2.0)[2].T_world_obj[:3, :3])  # tilt kept
    assert all(m.tilt_deg == 0.0 for m in moved)


def test_levelled_resting_objects_stand_on_their_face_and_touch_their_support():
    known, moved = settle_on_supports(_scene(can_z=0.75 + 0.05 - 0.003, tilt_deg=2.0), level=True)
    by = {o.name: o for o in known}
    assert abs(_lowest(by["can"]) - 0.75) < 1e-9 and abs(_lowest(by["pan"]) - 0.80) < 1e-9
    assert {m.name: m.support for m in moved} == {"can": "table", "pan": "stove"}
    assert np.allclose(by["far"].T_world_obj, _scene(0.797)[4].T_world_obj)  # 3 cm gap: not resting
    assert np.allclose(by["can"].T_world_obj[:3, :3], np.eye(3))  # the 2 degree tilt is gone: it stands on its base
    assert {m.name: round(m.tilt_deg, 6) for m in moved} == {"can": 2.0, "pan": 0.0}
    assert by["table"] is known[0] and by["stove"].fixed


def test_nothing_moves_when_everything_already_rests():
    known, moved = settle_on_supports(_scene(can_z=0.80)[:3])
    assert [m.name for m in moved] == [] and abs(_lowest(known[2]) - 0.75) < 1e-9


def test_objects_resting_in_a_movable_container_are_left_as_estimated():
    table = _at("table", trimesh.creation.box((1.0, 1.0, 0.04)), (0, 0, 0.73), fixed=True)
    stove = _at("stove", trimesh.creation.box((0.4, 0.4, 0.05)), (0.3, 0.3, 0.775), fixed=True)   # top at 0.80
    wok = _at("wok", trimesh.creation.box((0.25, 0.25, 0.06)), (0.3, 0.3, 0.80 + 0.03 + 0.004))    # 4 mm gap
    food = _at("food", trimesh.creation.box((0.02, 0.02, 0.02)), (0.3, 0.3, 0.80 + 0.01 + 0.01))  # on the wok floor, 1 cm over the stove
    known, moved = settle_on_supports([table, stove, wok, food])
    assert [m.name for m in moved] == ["wok"]
    assert np.allclose(known[3].T_world_obj, food.T_world_obj)


def test_objects_in_a_container_ride_with_it_and_nothing_else_does():
    from zerodex.execution.support import riders_of

    table = _at("table", trimesh.creation.box((1.0, 1.0, 0.04)), (0, 0, 0.73), fixed=True)
    wok = _at("wok", trimesh.creation.cylinder(radius=0.12, height=0.06), (0.2, 0.0, 0.78))
    food = _at("food", trimesh.creation.box((0.03, 0.03, 0.02)), (0.22, 0.01, 0.765))
    low = _at("low", trimesh.creation.box((0.03, 0.03, 0.02)), (0.18, -0.03, 0.758))  # estimated 2 mm under the bottom
    beside = _at("can", trimesh.creation.cylinder(radius=0.03, height=0.1), (-0.2, 0.0, 0.80))
    known = [table, wok, food, low, beside]
    assert riders_of("wok", known) == frozenset({"food", "low"})
    assert riders_of("can", known) == frozenset() and riders_of("food", known) == frozenset()
    assert riders_of("missing", known) == frozenset()


def test_support_under_names_the_fixed_object_an_object_rests_on():
    from zerodex.execution.grasp_input import arm_prior
    from zerodex.execution.support import support_under

    known = _scene(can_z=0.75 + 0.05 - 0.003)
    assert support_under("can", known).name == "table"
    assert support_under("pan", known).name == "stove"  # the highest support under it, not the table
    assert support_under("far", known) is None  # 3 cm above anything: held
    assert support_under("nothing", known) is None
    by = {o.name: o for o in known}
    T_base = np.eye(4)
    # the grasp's support plane is the stove's top under the pan, the table's under the can
    pan_plane = arm_prior(by["pan"], known, T_base).support_plane()
    can_plane = arm_prior(by["can"], known, T_base).support_plane()
    to_world = lambda obj, plane: obj.T_world_obj[2, 3] + plane.offset_m  # noqa: E731  (frames are upright)
    assert abs(to_world(by["pan"], pan_plane) - 0.80) < 1e-9
    assert abs(to_world(by["can"], can_plane) - 0.75) < 1e-9


def _rot(axis, deg):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    a = np.radians(deg)
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K


@settings(max_examples=25, deadline=None)
@given(yaw=st.floats(-180, 180), axis=st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: np.linalg.norm(v) > 0.1),
       error_deg=st.floats(0.0, 4.0))
def test_levelling_removes_the_tilt_of_an_estimate_and_keeps_its_heading(yaw, axis, error_deg):
    from zerodex.execution.support import level_on_resting_face

    broom_like = trimesh.creation.box((0.30, 0.05, 0.03))
    R_true = _rot((0, 0, 1), yaw)
    T = np.eye(4)
    T[:3, :3] = _rot(axis, error_deg) @ R_true  # the estimate: turned by the error about any axis
    T[:3, 3] = (0.1, 0.0, 0.765)
    T_level, tilt = level_on_resting_face(KnownObject("broom", "broom", broom_like, T))
    R = T_level[:3, :3]
    assert np.allclose(R[:, 2], (0, 0, 1), atol=1e-9)  # its bottom face is horizontal again
    residual = R @ R_true.T  # what is left of the error: a turn about the vertical only
    assert np.allclose(residual[:, 2], (0, 0, 1), atol=1e-9)
    assert np.degrees(np.arccos(np.clip((np.trace(residual) - 1) / 2, -1, 1))) <= error_deg + 1e-6
    assert tilt <= error_deg + 1e-6


def test_round_and_leaning_objects_are_not_levelled():
    from zerodex.execution.support import level_on_resting_face

    T = np.eye(4)
    T[:3, :3] = _rot((1, 1, 0), 3.0)
    T[:3, 3] = (0.0, 0.0, 0.79)
    ball = KnownObject("apple", "apple", trimesh.creation.icosphere(subdivisions=3, radius=0.04), T)
    assert np.array_equal(level_on_resting_face(ball)[0], T)  # no face big enough to stand on
    T[:3, :3] = _rot((1, 0, 0), 20.0)
    leaning = KnownObject("book", "book", trimesh.creation.box((0.2, 0.15, 0.03)), T)
    T_out, tilt = level_on_resting_face(leaning)
    assert tilt == 0.0 and np.array_equal(T_out, T)  # 20 degrees is not an estimate's error
