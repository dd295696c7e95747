"""Tests of the category registry: coverage of the paper's tasks, building, determinism, errors."""

import dataclasses

import numpy as np
import pytest

from zerodex.sim.objects import (
    ObjectLibraryError,
    build_object,
    categories_in_group,
    category_info,
    default_params,
    list_categories,
)

REQUIRED = {
    "crumpled_paper", "can", "wrapper", "trash_bin", "basket", "pot", "stove", "kettle", "mug", "cup",
    "plate", "bowl", "broom", "debris", "dustpan", "pan", "hammer", "peg", "sponge", "bottle",
    "apple", "banana", "orange", "box",
}
SEEDS = (0, 1, 2)


def test_the_paper_task_objects_and_distractors_are_registered():
    cats = set(list_categories())
    assert REQUIRED <= cats
    assert len(categories_in_group("distractor")) >= 3


@pytest.mark.parametrize("category", list_categories())
def test_every_category_has_a_description(category):
    info = category_info(category)
    assert len(info.description) > 40
    assert "Parts:" in info.description


@pytest.mark.parametrize("category", list_categories())
def test_every_category_builds_for_several_seeds(category):
    for seed in SEEDS:
        obj = build_object(category, f"{category}_{seed}", rng=np.random.default_rng(seed))
        assert obj.category == category
        assert {"grasp", "body"} <= set(obj.part_names)
        assert obj.mass_kg > 0 and obj.rest_height_m >= 0.0
        assert isinstance(obj.params, category_info(category).params_type)
        ext = np.ptp(obj.bounds_obj(), axis=0)
        assert 0.004 < ext.max() < 0.6, f"{category} extent {ext} is not a tabletop size"


@pytest.mark.parametrize("category", list_categories())
def test_same_seed_gives_the_same_object(category):
    a = build_object(category, "a", rng=np.random.default_rng(5))
    b = build_object(category, "a", rng=np.random.default_rng(5))
    assert a.params == b.params and a.part_names == b.part_names and a.mass_kg == b.mass_kg
    assert len(a.pieces) == len(b.pieces)
    for pa, pb in zip(a.pieces, b.pieces):
        assert (pa.kind, pa.size, pa.pos_obj, pa.quat_obj_wxyz, pa.part, pa.rgba) == (
            pb.kind, pb.size, pb.pos_obj, pb.quat_obj_wxyz, pb.part, pb.rgba)
        if pa.kind == "mesh":
            assert np.array_equal(pa.vertices_obj, pb.vertices_obj)


def test_different_seeds_give_different_sizes():
    a = build_object("bowl", "b", rng=np.random.default_rng(0))
    b = build_object("bowl", "b", rng=np.random.default_rng(1))
    assert a.params != b.params


def test_no_rng_gives_default_params_and_a_fixed_shape():
    obj = build_object("mug", "mug_0")
    assert obj.params == default_params("mug")
    again = build_object("crumpled_paper", "p")
    assert np.array_equal(again.pieces[0].vertices_obj, build_object("crumpled_paper", "p").pieces[0].vertices_obj)


def test_rgba_overrides_the_main_colour():
    obj = build_object("mug", "mug_0", rgba=(0.1, 0.2, 0.3, 1.0))
    assert all(p.rgba == (0.1, 0.2, 0.3, 1.0) for p in obj.pieces)


def test_explicit_params_are_used_and_validated():
    p = dataclasses.replace(default_params("mug"), height_m=0.1)
    assert build_object("mug", "m", params=p).params.height_m == 0.1
    with pytest.raises(ObjectLibraryError, match="height_m=0.2"):
        build_object("mug", "m", params=dataclasses.replace(p, height_m=0.2))
    with pytest.raises(ObjectLibraryError, match="params must be MugParams"):
        build_object("mug", "m", params=default_params("bowl"))


@pytest.mark.parametrize(
    "args,match",
    [
        (("teapot", "t"), "unknown object category 'teapot'; known: apple"),
        (("mug", "a/b"), "must be non-empty and contain no '/'"),
        (("mug", ""), "must be non-empty"),
    ],
)
def test_bad_requests_raise_typed_errors(args, match):
    with pytest.raises(ObjectLibraryError, match=match):
        build_object(*args)


def test_bad_rgba_is_rejected():
    with pytest.raises(ObjectLibraryError, match="rgba must be 4 values"):
        build_object("mug", "m", rgba=(2.0, 0.0, 0.0, 1.0))


def test_basket_comes_in_two_colours_named_in_its_description():
    descs = {build_object("basket", "b", rng=np.random.default_rng(s)).description for s in range(12)}
    assert descs == {"blue basket", "red basket"}
