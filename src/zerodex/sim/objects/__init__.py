"""Procedural household objects and tools with semantic parts, as compounds of convex pieces."""

from zerodex.sim.objects.errors import ObjectLibraryError
from zerodex.sim.objects.model import ObjectModel, PartRegion, SlideHold
from zerodex.sim.objects.mujoco_spec import (
    OBJECT_GEOM_GROUP,
    add_object_to_spec,
    geom_name,
    inertia_of,
    parse_geom_name,
    single_object_spec,
)
from zerodex.sim.objects.params import param_ranges
from zerodex.sim.objects.pieces import GeomPiece
from zerodex.sim.objects.registry import (
    Category,
    build_object,
    categories_in_group,
    category_info,
    default_params,
    list_categories,
    sample_params,
)

__all__ = [
    "OBJECT_GEOM_GROUP",
    "Category",
    "GeomPiece",
    "ObjectLibraryError",
    "ObjectModel",
    "PartRegion",
    "SlideHold",
    "add_object_to_spec",
    "build_object",
    "categories_in_group",
    "category_info",
    "default_params",
    "geom_name",
    "inertia_of",
    "list_categories",
    "param_ranges",
    "parse_geom_name",
    "sample_params",
    "single_object_spec",
]
