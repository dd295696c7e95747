"""Container categories: the trash bin and storage baskets (two colours).

Both are open-topped; their floors carry the 'opening' part and their region is the cavity.
Object frames: origin at the centre of the bottom, z up, the grasp side towards +x.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zerodex.sim.objects.categories.kitchen import cavity_region
from zerodex.sim.objects.model import PartRegion
from zerodex.sim.objects.palette import colour, palette, shade
from zerodex.sim.objects.params import choice, ranged
from zerodex.sim.objects.registry import Shape, pick_colour, register
from zerodex.sim.objects.shapes import (
    angle_within,
    box_piece,
    capsule_chain,
    disc_piece,
    revolved_wall,
)

BASKET_COLOURS = {"blue": colour("blue"), "red": colour("red")}


@dataclass(frozen=True)
class TrashBinParams:
    """Round, slightly tapered plastic trash bin."""

    top_radius_m: float = ranged(0.11, 0.15)
    height_m: float = ranged(0.20, 0.30)
    bottom_ratio: float = ranged(0.78, 0.9)
    wall_m: float = ranged(0.004, 0.007)
    mass_kg: float = ranged(0.5, 1.0)


@register("trash_bin", TrashBinParams, "container")
def build_trash_bin(p: TrashBinParams, rng, rgba) -> Shape:
    """Trash bin: a tapered round wall in three rings of sectors with a rolled rim, a flat floor.
    Fixed by default. Parts: grasp (the rim facing +x), body (wall), opening (floor; region =
    the cavity)."""
    c = pick_colour(rng, palette("dark_grey", "grey", "black", "green", "white", "light_blue"), rgba)
    rt, H = p.top_radius_m, p.height_m
    rb = rt * p.bottom_ratio
    bt = 0.01

    def r_at(z):
        return rb + (rt - rb) * z / H

    zr = H - 0.02
    prof = [(r_at(z), z) for z in (bt, 0.45 * H, zr)]
    pieces = revolved_wall(prof, p.wall_m, 28, lambda a, k: "body", c)
    rim = [(r_at(zr) + 0.006, zr), (r_at(H) + 0.006, H)]
    pieces += revolved_wall(rim, p.wall_m + 0.006, 28,
                            lambda a, k: "grasp" if angle_within(a, 0.0, np.radians(45)) else "body",
                            shade(c, 0.8))
    pieces.append(disc_piece(0.0, bt, rb, "opening", c))
    return Shape(
        pieces=pieces, mass_kg=p.mass_kg, friction=(0.7, 0.005, 0.0001), fixed_by_default=True,
        regions=(cavity_region(rb - p.wall_m, bt, H),),
    )


@dataclass(frozen=True)
class BasketParams:
    """Rectangular slatted storage basket; `colour_name` picks one of the two basket colours."""

    length_m: float = ranged(0.26, 0.36)
    width_m: float = ranged(0.18, 0.26)
    height_m: float = ranged(0.09, 0.14)
    wall_m: float = ranged(0.006, 0.01)
    handle_tube_radius_m: float = ranged(0.010, 0.012)
    mass_kg: float = ranged(0.25, 0.5)
    colour_name: str = choice("blue", "red")


@register("basket", BasketParams, "container")
def build_basket(p: BasketParams, rng, rgba) -> Shape:
    """Storage basket: floor, four walls of horizontal slats between corner posts, a top rim and
    a loop handle on each short side; blue or red. Parts: grasp (the +x handle),
    handle_secondary (the -x handle), body (walls, rim, posts), opening (floor; region = the
    cavity)."""
    c = tuple(rgba) if rgba is not None else BASKET_COLOURS[p.colour_name]
    L, W, H, t = p.length_m, p.width_m, p.height_m, p.wall_m
    ft = 0.008
    pieces = [box_piece((0.0, 0.0, ft / 2), (L / 2, W / 2, ft / 2), "opening", c)]
    n_slats = 4
    pitch = (H - ft - 0.012) / n_slats
    slat_h = 0.62 * pitch
    for k in range(n_slats):
        zc = ft + k * pitch + slat_h / 2
        for sx in (-1.0, 1.0):
            pieces.append(box_piece((sx * (L / 2 - t / 2), 0.0, zc), (t / 2, W / 2, slat_h / 2), "body", c))
        for sy in (-1.0, 1.0):
            pieces.append(box_piece((0.0, sy * (W / 2 - t / 2), zc), (L / 2, t / 2, slat_h / 2), "body", c))
    rim_c = shade(c, 0.75)
    zr = H - 0.006
    for sx in (-1.0, 1.0):
        pieces.append(box_piece((sx * (L / 2 - t / 2), 0.0, zr), (t / 2 + 0.002, W / 2 + 0.002, 0.006), "body", rim_c))
    for sy in (-1.0, 1.0):
        pieces.append(box_piece((0.0, sy * (W / 2 - t / 2), zr), (L / 2 + 0.002, t / 2 + 0.002, 0.006), "body", rim_c))
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            pieces.append(box_piece((sx * (L / 2 - t), sy * (W / 2 - t), H / 2), (t, t, H / 2), "body", rim_c))
    zh = H - 0.02
    hw = min(0.045, 0.3 * W)
    for sx, part in ((1.0, "grasp"), (-1.0, "handle_secondary")):
        x0, x1 = sx * (L / 2 - t + p.handle_tube_radius_m + 0.001), sx * (L / 2 + 0.036)
        pts = [(x0, -hw, zh), (x1, -hw, zh), (x1, hw, zh), (x0, hw, zh)]
        pieces += capsule_chain(pts, p.handle_tube_radius_m, lambda i, part=part: part, rim_c)
    inner = (L / 2 - t, W / 2 - t)
    region = PartRegion(
        part="opening",
        center_obj=(0.0, 0.0, 0.5 * (ft + H)),
        box_min_obj=(-0.9 * inner[0], -0.9 * inner[1], ft - 0.002),
        box_max_obj=(0.9 * inner[0], 0.9 * inner[1], H),
    )
    return Shape(
        pieces=pieces, mass_kg=p.mass_kg, friction=(0.8, 0.005, 0.0001), regions=(region,),
        description=f"{p.colour_name} basket" if rgba is None else "basket",
    )


