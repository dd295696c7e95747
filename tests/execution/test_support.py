"""Estimated poses settle on their supports: only the height changes, and only for resting contact."""

import numpy as np
import trimesh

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
    assert {m.name: m.support for m in moved} == {"can": "table", "pan": "stove"}
    assert np.allclose(by["far"].T_world_obj, _scene(0.797)[4].T_world_obj)  # 3 cm gap: not resting
    assert np.allclose(by["can"].T_world_obj[:3, :3], _scene(0.797, 2.0)[2].T_world_obj[:3, :3])  # tilt kept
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
