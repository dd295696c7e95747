"""Household categories: closed cardboard and product boxes to pick, stack and organize.

Object frame: origin at the bottom centre, z up, the long side along x.
"""

from __future__ import annotations

from dataclasses import dataclass

from zerodex.sim.objects.palette import colour, palette, shade
from zerodex.sim.objects.params import ranged
from zerodex.sim.objects.registry import Shape, pick_colour, register
from zerodex.sim.objects.shapes import box_piece


@dataclass(frozen=True)
class BoxParams:
    """A closed box (cardboard, cereal or tea box)."""

    length_m: float = ranged(0.07, 0.20)
    width_m: float = ranged(0.05, 0.12)
    height_m: float = ranged(0.04, 0.15)
    mass_kg: float = ranged(0.05, 0.4)


@register("box", BoxParams, "household")
def build_box(p: BoxParams, rng, rgba) -> Shape:
    """Box: a closed rectangular box with a tape strip (cardboard) or a label band (printed)
    across it. Parts: body and grasp (the box), label (the strip)."""
    c = pick_colour(rng, palette("cardboard", "white", "red", "blue", "green", "yellow"), rgba)
    L, W, H = p.length_m, p.width_m, p.height_m
    band = colour("tan") if c == colour("cardboard") else shade(c, 0.6)
    pieces = [
        box_piece((0.0, 0.0, H / 2), (L / 2, W / 2, H / 2), "body", c, extra_parts=("grasp",)),
        box_piece((0.0, 0.0, H / 2 + 0.0004), (0.12 * L, W / 2 + 0.0008, H / 2 + 0.0004), "label", band,
                  density_scale=0.1),
    ]
    return Shape(pieces=pieces, mass_kg=p.mass_kg, friction=(0.7, 0.005, 0.0001))
