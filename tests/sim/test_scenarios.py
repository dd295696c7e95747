"""Scenario files, seeded scenes, determinism, and success checks on initial and solved states."""

import numpy as np
import pytest

from zerodex.sim.errors import SimError
from zerodex.sim.objects import build_object, list_categories
from zerodex.sim.scenarios import (
    SUITE_ORDER,
    get_scenario,
    list_scenarios,
    load_scenario_file,
)
from zerodex.sim.scene import make_scene

W, H = 160, 120


def test_the_suite_is_registered_with_descriptions_and_instructions():
    assert tuple(list_scenarios()[: len(SUITE_ORDER)]) == SUITE_ORDER
    for name in SUITE_ORDER:
        scn = get_scenario(name)
        assert "Randomized" in scn.description and "Success" in scn.description
        assert scn.instruction
    with pytest.raises(SimError, match="unknown scenario 'nope'; known: throw_away_trash"):
        get_scenario("nope")


@pytest.mark.parametrize("name", SUITE_ORDER)
def test_scenario_categories_parts_and_regions_exist_in_the_object_library(name):
    spec = get_scenario(name).spec
    known = set(list_categories())
    by_group = {o.name: o for o in spec.objects}
    for entry in spec.objects:
        assert set(entry.categories) <= known, entry.categories
    assert set(spec.distractors.categories) <= known

    def options(obj_name):
        group = obj_name if obj_name in by_group else obj_name.rpartition("_")[0]
        return [build_object(c, "probe") for c in by_group[group].categories]

    for target in spec.targets.values():
        for o in target.objects:
            assert all(target.part in m.part_names for m in options(o)), (o, target.part)
    for cond in spec.success:
        if cond.region_of is None:
            continue  # moved_down: judged on the objects' own poses
        for m in options(cond.region_of):
            m.region(cond.part)  # raises if the container has no such region
        if cond.kind == "pouring":
            assert all(cond.tip_part in m.part_names for m in options(cond.objects[0]))
        if cond.point_part is not None:
            assert all(cond.point_part in m.part_names for o in cond.objects for m in options(o)), cond.point_part
    for o in spec.roles.values():
        assert o in by_group


def test_a_malformed_scenario_file_names_the_file_and_field(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('name = "bad"\nmode = "fly"\ndescription = "x"\ninstructions = ["x"]\nroles = {}\ntargets = {}\nsuccess = []\nobjects = []\n')
    with pytest.raises(SimError, match=r"bad.toml: field 'mode'"):
        load_scenario_file(path)


def test_the_same_seed_gives_identical_images_and_ground_truth():
    a = make_scene("broom_clean", 3, n_cameras=2, width=W, height=H)
    b = make_scene("broom_clean", 3, n_cameras=2, width=W, height=H)
    va, vb = a.render(), b.render()
    for cam in a.rig.names:
        assert np.array_equal(va[cam].rgb, vb[cam].rgb)
        assert np.array_equal(va[cam].depth_m, vb[cam].depth_m)
        assert np.array_equal(va[cam].labels, vb[cam].labels)
    assert a.ground_truth(va).to_dict() == b.ground_truth(vb).to_dict()
    assert np.array_equal(a.data.qpos, b.data.qpos)
    c = make_scene("broom_clean", 4, n_cameras=2, width=W, height=H)
    assert [o.x_m for o in c.layout] != [o.x_m for o in a.layout]
    for s in (a, b, c):
        s.close()


@pytest.mark.parametrize("name", SUITE_ORDER)
def test_success_is_false_initially_and_true_once_solved(name):
    scene = make_scene(name, 0, n_cameras=1, width=W, height=H)
    result = scene.evaluate()
    assert result["success"] is False and result["conditions"]
    assert scene.settle_report.at_rest and scene.settle_report.max_penetration_m <= 1e-3
    history = scene.arrange_solved()
    assert scene.evaluate(history)["success"] is True
    scene.reset()
    assert scene.evaluate()["success"] is False
    scene.close()


@pytest.mark.slow
@pytest.mark.parametrize("name", SUITE_ORDER)
def test_every_scenario_renders_for_five_seeds(name):
    for seed in range(5):
        scene = make_scene(name, seed, n_cameras=5, width=W, height=H)
        views = scene.render(depth=True, segmentation=True)
        assert len(views) == 5
        role_groups = {role: set(names) for role, names in scene.roles.items()}
        for view in views.values():
            assert view.rgb.std() > 10  # not a blank frame
            assert (view.depth_m > 0).mean() > 0.99  # the room closes the scene: depth everywhere
        seen = {scene.labels[i][0] for v in views.values() for i in np.unique(v.labels)}
        for role, names in role_groups.items():  # every role is seen (for debris: some piece of it)
            assert names & seen, f"{name} seed {seed}: role {role} ({sorted(names)}) seen by no camera"
        assert scene.settle_report.max_penetration_m <= 1e-3 and scene.settle_report.at_rest
        assert scene.evaluate()["success"] is False
        assert scene.robot.robot_contacts() == []  # the robot at home touches nothing
        scene.close()


# ---------------------------------------------------------------------------- hammer and wok_toss
import mujoco  # noqa: E402

from zerodex.sim.scenarios.spec import ScenarioSpec  # noqa: E402

#: The Inspire hand's weight (0.55 kg) plus the heaviest hammer (0.6 kg) resting on the peg.
HAND_AND_HAMMER_N = (0.55 + 0.6) * 9.81


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_new_scenarios_put_objects_in_and_on_their_containers(seed):
    hammer = make_scene("hammer", seed, n_cameras=1, width=W, height=H, include_robot=False)
    w = hammer.world
    T_board, T_peg = w.T_world_obj("board"), w.T_world_obj("peg")
    hole = w.objects["board"].region("opening")
    peg_obj = (T_peg[:3, 3] - T_board[:3, 3]) @ T_board[:3, :3]
    assert np.allclose(peg_obj[:2], hole.center_obj[:2], atol=1e-6)
    assert peg_obj[2] == pytest.approx(hole.box_min_obj[2] + 0.002 + 0.015, abs=2e-4)  # 1.5 cm above the hole floor
    m = w.model
    jnt = m.body_jntadr[w.object_body_ids["peg"]]
    assert m.jnt_type[jnt] == mujoco.mjtJoint.mjJNT_SLIDE and m.dof_frictionloss[m.jnt_dofadr[jnt]] == 15.0
    assert np.allclose(m.jnt_range[jnt], [-0.014, 0.01])
    assert m.body_jntadr[w.object_body_ids["board"]] < 0  # welded to the table
    hammer.close()
    wok = make_scene("wok_toss", seed, n_cameras=1, width=W, height=H, include_robot=False)
    assert wok.settle_report.at_rest and wok.settle_report.max_penetration_m <= 1e-3
    from zerodex.sim.ground_truth import region_contains

    assert region_contains(wok.world, "stove", "support", wok.world.T_world_obj("wok")[None, :3, 3])[0]
    assert 3 <= len(wok.instances["food"]) <= 5
    assert wok.evaluate()["conditions"][1]["satisfied"]  # every piece in the wok
    handle = wok.world.T_world_obj("wok")[:3, 0]
    assert handle[0] < -0.5  # the handle points towards the robot (-x)
    wok.close()


def _strike(scene, speed_m_s: float, seconds: float = 0.5) -> float:
    """Drop the free hammer, striking face down, onto the peg's head at `speed_m_s`; the depth driven (m)."""
    scene.reset()
    w = scene.world
    ham = w.objects["hammer"]
    T_peg = w.T_world_obj("peg")
    top_z = T_peg[2, 3] + w.objects["peg"].bounds_obj()[1, 2]
    face_obj = np.array([0.0, ham.params.head_length_m / 2, 1.05 * ham.params.head_half_section_m])
    T = np.eye(4)
    T[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # the face (+y) turned down
    T[:3, 3] = np.array([T_peg[0, 3], T_peg[1, 3], top_z + 0.003]) - T[:3, :3] @ face_obj
    w.set_object_pose("hammer", T)
    dof = w.model.jnt_dofadr[w.model.body_jntadr[w.object_body_ids["hammer"]]]
    w.data.qvel[dof + 2] = -speed_m_s
    mujoco.mj_step(w.model, w.data, nstep=round(seconds / w.model.opt.timestep))
    return scene.evaluate()["conditions"][0]["value"]


def _press(scene, force_n: float, seconds: float = 3.0) -> float:
    scene.reset()
    w = scene.world
    bid = w.object_body_ids["peg"]
    w.data.xfrc_applied[bid, 2] = -force_n
    mujoco.mj_step(w.model, w.data, nstep=round(seconds / w.model.opt.timestep))
    w.data.xfrc_applied[bid, 2] = 0.0
    return scene.evaluate()["conditions"][0]["value"]


@pytest.mark.parametrize("seed", [0, 3])
def test_a_hammer_strike_drives_the_peg_and_a_slow_press_does_not(seed):
    scene = make_scene("hammer", seed, n_cameras=1, width=W, height=H, include_robot=False)
    assert scene.evaluate()["success"] is False
    assert _press(scene, HAND_AND_HAMMER_N) < 0.001  # hand and hammer resting on it for 3 s: under 1 mm
    assert scene.evaluate()["success"] is False
    slow = _strike(scene, 0.5)
    assert 0.002 < slow < 0.01  # a gentle tap drives it a few millimetres
    assert _strike(scene, 1.0) >= 0.01  # a plausible strike drives it the stated depth
    assert scene.evaluate()["success"] is True
    scene.reset()
    assert scene.evaluate()["success"] is False
    scene.close()


def _spec_doc(**over):
    doc = {
        "name": "t", "mode": "pick", "description": "x", "instructions": ["x"],
        "objects": [{"name": "box", "category": "box", "x_m": [0, 0], "y_m": [0, 0]},
                    {"name": "bin", "category": "trash_bin", "x_m": [0.1, 0.1], "y_m": [0, 0]}],
        "roles": {"target": "box"}, "targets": {},
        "success": [{"kind": "in_region", "objects": ["box"], "region_of": "bin", "part": "opening"}],
    }
    doc.update(over)
    return doc


@pytest.mark.parametrize(
    "over, match",
    [
        ({"skill": "pour"}, "a skill belongs to a tool task"),
        ({"objects": [{"name": "box", "category": "box", "x_m": [0, 0], "y_m": [0, 0], "inside": "bin"},
                      {"name": "bin", "category": "trash_bin", "x_m": [0, 0], "y_m": [0, 0]}]}, "not an earlier object"),
        ({"success": [{"kind": "left_and_returned", "objects": ["box"]}]}, "needs region_of and part"),
        ({"success": [{"kind": "moved_down", "objects": ["box"], "min_depth_m": 0.0}]}, "greater than 0"),
    ],
)
def test_bad_scenario_specs_are_refused_with_the_reason(over, match):
    from pydantic import ValidationError

    ScenarioSpec.model_validate(_spec_doc())
    with pytest.raises(ValidationError, match=match):
        ScenarioSpec.model_validate(_spec_doc(**over))


def test_tool_scenarios_name_the_skill_of_a_built_in_action():
    skills = {n: get_scenario(n).spec.skill for n in SUITE_ORDER if get_scenario(n).spec.mode == "tool"}
    assert skills == {"broom_clean": "sweep", "pour_kettle": "pour", "hammer": "hammer", "wok_toss": "wok_toss"}


def test_only_a_skill_that_carries_its_target_into_the_destination_ends_there():
    """The broom sweeps the debris into the dustpan (judged in the dustpan's region); the wok's
    food lands back in the wok, the hammer has no region, the kettle's target is its destination,
    and pick tasks have no skill."""
    from zerodex.sim.scenarios.spec import skill_ends_at_destination, subtask_spec

    ends = {name: skill_ends_at_destination(get_scenario(name).spec)
            for name in ("broom_clean", "wok_toss", "hammer", "pour_kettle", "throw_away_trash")}
    assert ends == {"broom_clean": True, "wok_toss": False, "hammer": False, "pour_kettle": False,
                    "throw_away_trash": False}
    sweep = get_scenario("clear_and_sweep").spec
    assert [skill_ends_at_destination(subtask_spec(sweep, i)) for i in range(len(sweep.steps))] == [False, False, True]
