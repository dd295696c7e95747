import numpy as np
import pytest

from zerodex.actions import ActionStore, NoTrajectory, ObjectTrajectory, object_trajectory
from zerodex.actions.demonstrations import SWEEP_SKIM_M
from zerodex.grounding import GroundingResult, KeypointResult
from zerodex.vlm.queries import PlanStep, PointTarget, RolesPlanAnswer

from .conftest import box_object, straight_action


def _grounding(mode, steps, points, manipulated="thing", recipe=None):
    """A GroundingResult with plan `steps` (labels) and lifted `points` by step index (None: failed)."""
    plan = RolesPlanAnswer.model_construct(
        recipe=recipe, need_tool=mode == "tool",
        plan=[PlanStep(label=l, moving_ref_kind="FUNCTIONAL_TIP", moving_ref_description="m", geometric_meaning="g") for l in steps],
    )
    kps = tuple(
        KeypointResult(PointTarget(name=f"step{i}_{steps[i].lower()}", step_index=i, label=steps[i], description="d"),
                       None if p is None else np.asarray(p, float), "triangulation" if p is not None else "failed", {}, None, p is not None)
        for i, p in points.items()
    )
    return GroundingResult("do it", ("a",), plan, mode, "a", kps, manipulated, None, (), ())


def _scene(category="box"):
    return [box_object("thing", (0.05, 0.05, 0.05), (0.0, -0.2, 0.0), category=category),
            box_object("table", (1.0, 1.0, 0.01), (0.0, 0.0, -0.01), category="table"),
            box_object("bin", (0.1, 0.1, 0.12), (0.2, 0.2, 0.0))]


def test_pick_mode_gives_a_transfer_to_the_waypoint():
    g = _grounding("pick", ["GRASP", "WAYPOINT", "RELEASE"], {0: (0, -0.2, 0.03), 1: (0.2, 0.2, 0.12)})
    traj = object_trajectory(g, _scene())
    assert isinstance(traj, ObjectTrajectory) and traj.kind == "transfer" and traj.release_at_end
    assert np.allclose(traj.T_world_obj[-1, :3, 3], [0.2, 0.2, 0.15])


def test_missing_points_are_reasons_not_exceptions():
    g = _grounding("pick", ["GRASP", "WAYPOINT", "RELEASE"], {0: (0, -0.2, 0.03), 1: None})
    result = object_trajectory(g, _scene())
    assert isinstance(result, NoTrajectory) and result.reason == "missing_point:WAYPOINT"
    g = _grounding("tool", ["GRASP", "APPLY_ACTION", "HOLD"], {0: (0, -0.2, 0.03), 1: None})
    assert object_trajectory(g, _scene("kettle")).reason == "missing_point:APPLY_ACTION"
    g = _grounding("pick", ["GRASP", "WAYPOINT"], {1: (0.2, 0.2, 0.1)}, manipulated=None)
    assert object_trajectory(g, _scene()).reason == "no_manipulated_object"


def test_tool_mode_retrieves_by_recipe_then_by_tool_and_aligns(tmp_path):
    store = ActionStore(tmp_path)
    store.add(straight_action(name="push", category="push", tool_category="box"))
    g = _grounding("tool", ["GRASP", "APPLY_ACTION", "WAYPOINT", "RELEASE"],
                   {0: (0, -0.2, 0.03), 1: (0.0, 0.0, 0.05), 2: (0.0, 0.25, 0.05)}, recipe="push")
    traj = object_trajectory(g, _scene(), store)
    assert traj.kind == "push" and traj.action == "push" and traj.release_at_end
    assert abs(traj.length_mismatch_m - 0.05) < 1e-9
    g = _grounding("tool", ["GRASP", "APPLY_ACTION", "HOLD"], {1: (0.0, 0.0, 0.05)}, recipe=None)
    assert object_trajectory(g, _scene(), store).reason == "missing_point:terminal"  # push needs two points
    assert object_trajectory(g, _scene("wok"), store).reason == "no_action:wok"


def test_a_pour_ends_held_at_its_last_pose_and_a_tool_whose_action_does_not_is_put_back(tmp_path):
    from dataclasses import replace

    g = _grounding("tool", ["GRASP", "APPLY_ACTION", "HOLD"], {0: (0, -0.2, 0.1), 1: (0.2, 0.2, 0.12)})
    scene = _scene("kettle")
    traj = object_trajectory(g, scene)  # the built-in pour ends held: its effect is the tilted kettle
    assert traj.kind == "pour" and not traj.release_at_end and traj.binding_range[1] == traj.n_samples
    assert traj.phases[-1][0] == "skill"
    assert any("one scene point" in n for n in traj.notes)
    store = ActionStore(tmp_path)
    store.add(replace(ActionStore.builtin().get("pour"), ends_held=False))
    traj = object_trajectory(g, scene, store)
    assert traj.kind == "pour" and traj.release_at_end and traj.binding_range[1] < traj.n_samples
    assert traj.phases[-1][0] == "put_down"
    rest = scene[0].T_world_obj
    assert np.allclose(traj.T_world_obj[-1][:3, :3], rest[:3, :3], atol=1e-9)  # standing as it stood
    assert np.allclose(traj.T_world_obj[-1][:3, 3], rest[:3, 3] + [0, 0, 0.01], atol=1e-9)  # 1 cm above its place


def test_release_and_pour_points_rise_above_the_object_under_them():
    import numpy as np
    import trimesh

    from zerodex.actions.from_grounding import _above_objects, release_floor_z
    from zerodex.known_objects import KnownObject

    T = np.eye(4)
    T[:3, 3] = [0.2, 0.1, 0.80]
    bin_ = KnownObject("bin", "trash_bin", trimesh.creation.box((0.2, 0.2, 0.1)), T)  # top at z 0.85
    inside = np.array([0.2, 0.1, 0.78])
    beside = np.array([0.6, 0.1, 0.78])
    assert release_floor_z(inside, [bin_]) == pytest.approx(0.85)
    assert release_floor_z(beside, [bin_]) == pytest.approx(0.78)
    assert _above_objects(inside, [bin_], 0.03)[2] == pytest.approx(0.88)
    assert _above_objects(beside, [bin_], 0.03)[2] == pytest.approx(0.78)


def test_contact_skills_name_what_the_tool_may_touch():
    # a hammer at the bin (its target): the bin, not the table; a broom over the table: the table too
    scene = _scene("hammer")
    g = _grounding("tool", ["GRASP", "APPLY_ACTION", "HOLD"], {0: (0, -0.2, 0.1), 1: (0.2, 0.2, 0.13)})
    traj = object_trajectory(g, scene)
    assert traj.kind == "hammer" and traj.tool_contacts == ("bin",)
    g = _grounding("tool", ["GRASP", "APPLY_ACTION", "WAYPOINT", "RELEASE"],
                   {0: (0, -0.2, 0.1), 1: (-0.2, 0.2, 0.0), 2: (0.2, 0.2, 0.0)})
    sweep = object_trajectory(g, _scene("broom"))
    assert sweep.kind == "sweep" and set(sweep.tool_contacts) == {"bin", "table"}
    kettle = object_trajectory(_grounding("tool", ["GRASP", "APPLY_ACTION", "HOLD"], {0: (0, -0.2, 0.1), 1: (0.2, 0.2, 0.12)}),
                               _scene("kettle"))
    assert kettle.tool_contacts == ()  # a pour stays clear of the cup


def test_a_sweep_may_touch_the_movable_objects_it_passes_over_not_those_beside_it():
    crumbs = [box_object(f"crumb_{i}", (0.01, 0.01, 0.01), (x, 0.2, 0.0)) for i, x in enumerate((-0.1, 0.0, 0.1))]
    aside = box_object("cup", (0.05, 0.05, 0.08), (0.0, -0.05, 0.0))      # on the way there, not in the sweep
    stove = box_object("stove", (0.1, 0.1, 0.05), (0.05, 0.2, 0.0), fixed=True)  # fixed: never pushed
    g = _grounding("tool", ["GRASP", "APPLY_ACTION", "WAYPOINT", "RELEASE"],
                   {0: (0, -0.2, 0.1), 1: (-0.2, 0.2, 0.0), 2: (0.2, 0.2, 0.0)})
    sweep = object_trajectory(g, _scene("broom")[:2] + crumbs + [aside, stove])
    assert sweep.kind == "sweep"
    assert set(sweep.tool_contacts) == {"crumb_0", "crumb_1", "crumb_2", "table"}


@pytest.mark.parametrize("above_table_m", [0.0, 0.006])
def test_a_sweep_strokes_on_the_table_top_and_ends_at_the_terminal_point(above_table_m):
    # the grounded debris centre lies a few millimetres up; the stroke skims 2 mm above the table
    # all the same, and the stroke (stretched) ends over the terminal point
    g = _grounding("tool", ["GRASP", "APPLY_ACTION", "WAYPOINT", "RELEASE"],
                   {0: (0, -0.2, 0.1), 1: (-0.2, 0.2, above_table_m), 2: (0.2, 0.25, 0.01)})
    sweep = object_trajectory(g, _scene("broom"))
    a, b = sweep.binding_range
    z = sweep.T_world_obj[a:b, 2, 3]
    assert z.min() == pytest.approx(SWEEP_SKIM_M, abs=1e-4)
    aligned_end = sweep.T_world_obj[b - 1, :3, 3]
    assert np.allclose(aligned_end[:2], [0.2, 0.25], atol=1e-6)  # over the terminal point after the lift
    assert any("stretched" in n for n in sweep.notes)


def test_an_object_put_into_a_container_is_dropped_from_higher_above_its_rim():
    from zerodex.actions.transfer import CONTAINER_RELEASE_HEIGHT_M, RELEASE_HEIGHT_M, object_bounds_world

    scene = _scene()
    bin_top = object_bounds_world(scene[2])[1][2]
    below = scene[0].T_world_obj[2, 3] - object_bounds_world(scene[0])[0][2]
    inside = _grounding("pick", ["GRASP", "WAYPOINT", "RELEASE"], {0: (0, -0.2, 0.03), 1: (0.2, 0.2, bin_top - 0.05)})
    traj = object_trajectory(inside, scene)
    assert traj.T_world_obj[-1, 2, 3] == pytest.approx(bin_top + CONTAINER_RELEASE_HEIGHT_M + below)
    on_top = _grounding("pick", ["GRASP", "WAYPOINT", "RELEASE"], {0: (0, -0.2, 0.03), 1: (0.2, 0.2, bin_top)})
    assert object_trajectory(on_top, scene).T_world_obj[-1, 2, 3] == pytest.approx(bin_top + RELEASE_HEIGHT_M + below)
    # a point 2.5 cm under the top is a plate's dish, not a container: set down 3 cm above the rim
    dish = _grounding("pick", ["GRASP", "WAYPOINT", "RELEASE"], {0: (0, -0.2, 0.03), 1: (0.2, 0.2, bin_top - 0.025)})
    assert object_trajectory(dish, scene).T_world_obj[-1, 2, 3] == pytest.approx(bin_top + RELEASE_HEIGHT_M + below)


def _basket_scene(basket_size=(0.30, 0.20, 0.10), occupant_at=(0.2, 0.2, 0.0)):
    return [box_object("thing", (0.05, 0.05, 0.05), (0.0, -0.2, 0.0)),
            box_object("table", (1.0, 1.0, 0.01), (0.0, 0.0, -0.01), category="table"),
            box_object("basket", basket_size, (0.2, 0.2, 0.0), category="basket"),
            box_object("box_in", (0.08, 0.08, 0.06), occupant_at)]


def test_a_place_taken_by_an_object_already_in_the_container_moves_to_the_nearest_free_spot():
    from zerodex.actions.from_grounding import FREE_SPOT_MARGIN_M, free_spot
    from zerodex.actions.transfer import object_bounds_world

    scene = _basket_scene()
    thing, others = scene[0], [o for o in scene[2:]]
    place = np.array([0.2, 0.2, 0.06])  # grounded on the top of the box already in the basket
    moved, taken_by = free_spot(place, thing, others)
    assert taken_by == ("box_in",)
    # the basket leaves no room across (0.20 wide), so the spot is beside the box along x, on the grid
    assert abs(moved[0] - 0.2) == pytest.approx(0.08) and moved[1] == pytest.approx(0.2) and moved[2] == place[2]
    lo, hi = object_bounds_world(others[1])
    half = 0.025 + FREE_SPOT_MARGIN_M
    assert moved[0] + half < lo[0] or moved[0] - half > hi[0]  # clear of the box, margin included
    b_lo, b_hi = object_bounds_world(others[0])
    assert b_lo[0] + half <= moved[0] <= b_hi[0] - half  # and inside the basket
    # nothing in the way, or the box elsewhere in the basket: the point stays
    assert free_spot(place, thing, others[:1])[1] == ()
    aside = _basket_scene(occupant_at=(0.32, 0.2, 0.0))
    assert np.allclose(free_spot(place, thing, aside[2:])[0], place)
    # a basket with no room left: the point stays too (the motion stage and the loop judge the rest)
    full = _basket_scene(basket_size=(0.12, 0.12, 0.10))
    same, names = free_spot(place, thing, full[2:])
    assert names == () and np.allclose(same, place)


def test_the_transfer_into_a_taken_place_ends_at_the_free_spot_and_says_so():
    scene = _basket_scene()
    g = _grounding("pick", ["GRASP", "WAYPOINT", "RELEASE"], {0: (0, -0.2, 0.03), 1: (0.2, 0.2, 0.06)})
    traj = object_trajectory(g, scene)
    end = traj.T_world_obj[-1, :3, 3]
    assert abs(end[0] - 0.2) == pytest.approx(0.08) and end[1] == pytest.approx(0.2)
    assert any("taken by box_in" in n for n in traj.notes)
    # the place on the empty table beside the basket is left alone
    g = _grounding("pick", ["GRASP", "WAYPOINT", "RELEASE"], {0: (0, -0.2, 0.03), 1: (-0.2, 0.2, 0.0)})
    traj = object_trajectory(g, scene)
    assert np.allclose(traj.T_world_obj[-1, :2, 3], [-0.2, 0.2]) and not any("taken" in n for n in traj.notes)


def test_the_free_spot_stays_over_the_containers_floor_not_its_handles():
    import trimesh

    from zerodex.actions.from_grounding import free_spot
    from zerodex.known_objects import KnownObject

    body = trimesh.creation.box(extents=(0.20, 0.20, 0.10))
    body.apply_translation([0.0, 0.0, 0.05])
    handle = trimesh.creation.box(extents=(0.16, 0.04, 0.02))  # sticks out 6 cm beyond the wall at +x
    handle.apply_translation([0.14, 0.0, 0.07])
    T = np.eye(4)
    T[:3, 3] = (0.2, 0.2, 0.0)
    basket = KnownObject("basket", "basket", trimesh.util.concatenate([body, handle]), T)
    box_in = box_object("box_in", (0.08, 0.08, 0.06), (0.2, 0.2, 0.0))
    thing = box_object("thing", (0.05, 0.05, 0.05), (0.0, -0.2, 0.0))
    # the floor leaves no room beside the box (its outline's bounds, handle included, would: +x)
    moved, names = free_spot(np.array([0.2, 0.2, 0.06]), thing, [basket, box_in])
    assert names == () and np.allclose(moved, [0.2, 0.2, 0.06])


def test_a_place_in_a_bowl_standing_on_a_larger_support_is_not_moved_off_the_bowl():
    """A wok on a stove: the stove's outline is the larger, but the wok stands on it, so the place
    grounded in the wok is in the wok (it used to be moved onto the stove beside it, 'taken by wok')."""
    from zerodex.actions.from_grounding import free_spot

    stove = box_object("stove", (0.60, 0.30, 0.06), (0.2, 0.2, 0.0), category="stove")
    wok = box_object("wok", (0.24, 0.24, 0.06), (0.2, 0.2, 0.06), category="wok")  # stands on the stove's top
    food = box_object("food", (0.07, 0.07, 0.07), (0.0, -0.2, 0.0))
    place = np.array([0.2, 0.2, 0.09])
    moved, names = free_spot(place, food, [stove, wok])
    assert names == () and np.allclose(moved, place)
    # a place on the stove beside the wok, overlapping it, is on the stove: moved clear of the wok
    beside = np.array([0.34, 0.2, 0.06])
    moved, names = free_spot(beside, food, [stove, wok])
    assert names == ("wok",) and moved[0] - 0.045 >= 0.32 - 1e-9
