"""The category registry: every object category, its parameters, builder and description.

`build_object` turns a category name, parameters and a seed into an `ObjectModel`;
`list_categories` and `category_info` say what exists.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from zerodex.sim.objects.errors import ObjectLibraryError
from zerodex.sim.objects.model import ObjectModel, PartRegion
from zerodex.sim.objects.params import sample_params_of, validate_params
from zerodex.sim.objects.pieces import GeomPiece

CANONICAL_PART_ORDER = ("grasp", "body", "functional_tip", "opening", "support")
GROUPS = ("trash", "container", "kitchen", "tool", "food", "household", "distractor")


@dataclass(frozen=True)
class Shape:
    """What a category builder returns: pieces plus physical properties (object frame)."""

    pieces: list[GeomPiece]
    mass_kg: float
    friction: tuple[float, float, float] = (0.9, 0.005, 0.0001)
    regions: tuple[PartRegion, ...] = ()
    condim: int = 4
    fixed_by_default: bool = False
    description: str = ""


@dataclass(frozen=True)
class Category:
    """A registered category: its parameter type, builder, group and one-paragraph description."""

    name: str
    params_type: type
    build: Callable[[object, np.random.Generator, tuple | None], Shape]
    group: str
    description: str


_REGISTRY: dict[str, Category] = {}


def register(name: str, params_type: type, group: str):
    """Decorator registering a builder `fn(params, rng, rgba) -> Shape`; its docstring describes it."""
    if group not in GROUPS:
        raise ObjectLibraryError(f"category {name!r}: group {group!r} is not one of {GROUPS}")

    def deco(fn):
        if name in _REGISTRY:
            raise ObjectLibraryError(f"category {name!r} is registered twice")
        doc = " ".join((fn.__doc__ or "").split())
        if not doc:
            raise ObjectLibraryError(f"category {name!r}: its builder needs a docstring description")
        _REGISTRY[name] = Category(name, params_type, fn, group, doc)
        return fn

    return deco


def list_categories() -> list[str]:
    """Names of every registered category, sorted."""
    _load_builtin()
    return sorted(_REGISTRY)


def category_info(category: str) -> Category:
    """The registered `Category` (parameter type, group, description) of `category`."""
    _load_builtin()
    try:
        return _REGISTRY[category]
    except KeyError:
        raise ObjectLibraryError(
            f"unknown object category {category!r}; known: {', '.join(sorted(_REGISTRY))}"
        ) from None


def categories_in_group(group: str) -> list[str]:
    """Sorted names of the categories of one group ('trash', 'container', 'kitchen', ...)."""
    if group not in GROUPS:
        raise ObjectLibraryError(f"unknown category group {group!r}; known: {GROUPS}")
    return [c for c in list_categories() if _REGISTRY[c].group == group]


def default_params(category: str):
    """The parameters of `category` at the middle of every range."""
    return category_info(category).params_type()


def sample_params(category: str, rng: np.random.Generator):
    """Parameters of `category` drawn uniformly within their real-world ranges."""
    return sample_params_of(category_info(category).params_type, rng)


def build_object(
    category: str,
    name: str,
    params=None,
    rng: np.random.Generator | None = None,
    rgba=None,
) -> ObjectModel:
    """Build one instance of `category` named `name` (unique in its scene).

    params: the category's parameter dataclass; when None it is drawn with `rng`, or taken at
    the middle of the ranges when rng is None too. rng also drives colour choice and shape
    noise (crumpling); rng None means a fixed seed 0. rgba: (4,) main colour overriding the
    category's palette. Same inputs, same object.
    """
    cat = category_info(category)
    if not name or "/" in name:
        raise ObjectLibraryError(f"{category}: object name {name!r} must be non-empty and contain no '/'")
    if params is None:
        params = cat.params_type() if rng is None else sample_params(category, rng)
    elif not isinstance(params, cat.params_type):
        raise ObjectLibraryError(
            f"{category}: params must be {cat.params_type.__name__}, got {type(params).__name__}"
        )
    validate_params(category, params)
    if rng is None:
        rng = np.random.default_rng(0)
    if rgba is not None:
        rgba = tuple(float(c) for c in rgba)
        if len(rgba) != 4 or not all(0.0 <= c <= 1.0 for c in rgba):
            raise ObjectLibraryError(f"{category}: rgba must be 4 values in [0, 1], got {rgba!r}")
    shape = cat.build(params, rng, rgba)
    used = {p for piece in shape.pieces for p in piece.parts}
    part_names = tuple(p for p in CANONICAL_PART_ORDER if p in used) + tuple(
        sorted(used - set(CANONICAL_PART_ORDER))
    )
    rest_height = 0.0 - min(piece.lowest_z_obj() for piece in shape.pieces) + 0.0
    return ObjectModel(
        name=name,
        category=category,
        pieces=tuple(shape.pieces),
        mass_kg=float(shape.mass_kg),
        friction=tuple(float(f) for f in shape.friction),
        rest_height_m=float(rest_height),
        part_names=part_names,
        regions=tuple(shape.regions),
        condim=shape.condim,
        fixed_by_default=shape.fixed_by_default,
        description=shape.description or category.replace("_", " "),
        params=dataclasses.replace(params),
    )


def pick_colour(rng: np.random.Generator, palette, rgba) -> tuple[float, float, float, float]:
    """The override colour when given, else one drawn from `palette` (a list of rgba)."""
    if rgba is not None:
        return tuple(rgba)
    return tuple(float(c) for c in palette[int(rng.integers(len(palette)))])


def _load_builtin() -> None:
    # The category modules register themselves on import.
    from zerodex.sim.objects.categories import (  # noqa: F401
        containers,
        distractors,
        food,
        household,
        kitchen,
        tools,
        trash,
    )
