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
