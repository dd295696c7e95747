"""Distractor categories: book, toy block, marker pen and tape roll.

They clutter scenes so grounding must tell objects apart. Object frames: z up in the resting
pose, origin at the bottom centre (the marker's at its axis).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zerodex.sim.objects.palette import colour, palette, shade
from zerodex.sim.objects.params import ranged
from zerodex.sim.objects.registry import Shape, pick_colour, register
from zerodex.sim.objects.shapes import (
    angle_within,
    box_piece,
    capsule_between,
    cylinder_between,
    revolved_wall,
)


@dataclass(frozen=True)
class BookParams:
    """A closed book lying flat."""

    length_m: float = ranged(0.15, 0.24)
    width_m: float = ranged(0.11, 0.17)
    thickness_m: float = ranged(0.015, 0.04)
    mass_kg: float = ranged(0.2, 0.7)


@register("book", BookParams, "distractor")
def build_book(p: BookParams, rng, rgba) -> Shape:
    """Book: two covers, a spine on -y and a white page block between them. Parts: body and
    grasp (covers and spine), pages."""
    c = pick_colour(rng, palette("navy", "dark_red", "dark_green", "orange", "purple", "black"), rgba)
    L, W, T = p.length_m, p.width_m, p.thickness_m
    ct = 0.0025
    pieces = [
        box_piece((0.0, 0.0, ct / 2), (L / 2, W / 2, ct / 2), "body", c, extra_parts=("grasp",)),
        box_piece((0.0, 0.0, T - ct / 2), (L / 2, W / 2, ct / 2), "body", c, extra_parts=("grasp",)),
        box_piece((0.0, -W / 2 + ct / 2, T / 2), (L / 2, ct / 2, T / 2), "body", shade(c, 0.8)),
        box_piece((0.0, 0.0015, T / 2), (L / 2 - 0.003, W / 2 - 0.004, T / 2 - ct + 0.0005), "pages", colour("paper")),
    ]
    return Shape(pieces=pieces, mass_kg=p.mass_kg, friction=(0.7, 0.005, 0.0001))


@dataclass(frozen=True)
class ToyBlockParams:
    """A wooden toy cube."""

    edge_m: float = ranged(0.03, 0.05)
    mass_kg: float = ranged(0.015, 0.06)


@register("toy_block", ToyBlockParams, "distractor")
def build_toy_block(p: ToyBlockParams, rng, rgba) -> Shape:
    """Toy block: a brightly painted cube. Parts: body and grasp (the cube)."""
    c = pick_colour(rng, palette("red", "blue", "yellow", "green", "orange", "purple"), rgba)
    e = p.edge_m / 2
    return Shape(
        pieces=[box_piece((0.0, 0.0, e), (e, e, e), "body", c, extra_parts=("grasp",))],
        mass_kg=p.mass_kg, friction=(0.8, 0.005, 0.0001), description="toy block",
    )


@dataclass(frozen=True)
class MarkerParams:
    """A marker pen lying on the table."""

    length_m: float = ranged(0.12, 0.14)
    radius_m: float = ranged(0.008, 0.01)
    mass_kg: float = ranged(0.01, 0.02)


@register("marker", MarkerParams, "distractor")
def build_marker(p: MarkerParams, rng, rgba) -> Shape:
    """Marker pen lying along x: a white barrel and a coloured cap at +x; rolls (condim 6).
    Parts: body and grasp (barrel), cap."""
    c = pick_colour(rng, palette("black", "red", "blue", "green"), rgba)
    L, r = p.length_m, p.radius_m
    x0, x1, x2 = -L / 2 + r, L / 2 - 0.045, L / 2 - r
    pieces = [
        capsule_between((x0, 0.0, r), (x1, 0.0, r), r, "body", colour("white"), extra_parts=("grasp",)),
        capsule_between((x1, 0.0, r), (x2, 0.0, r), r, "cap", c),
        cylinder_between((x1, 0.0, r + 0.6 * r), (x2 - 0.01, 0.0, r + 0.6 * r), 0.25 * r, "cap", c),
    ]
    return Shape(pieces=pieces, mass_kg=p.mass_kg, friction=(0.6, 0.005, 0.0005), condim=6, description="marker pen")


@dataclass(frozen=True)
class TapeRollParams:
    """A roll of adhesive tape lying flat."""

    outer_radius_m: float = ranged(0.042, 0.055)
    inner_radius_m: float = ranged(0.032, 0.038)
    height_m: float = ranged(0.019, 0.05)
    mass_kg: float = ranged(0.04, 0.12)


@register("tape_roll", TapeRollParams, "distractor")
def build_tape_roll(p: TapeRollParams, rng, rgba) -> Shape:
    """Tape roll: a ring of tape lying flat, built of convex sectors, with a cardboard core
    lining its hole. Parts: grasp (the ring facing +x), body (rest of the ring and the core)."""
    c = pick_colour(rng, palette("tan", "grey", "silver_foil", "blue"), rgba)
    ro, ri, h = p.outer_radius_m, p.inner_radius_m, p.height_m
    core = 0.003
    pieces = revolved_wall(
        [(ro, 0.0), (ro, h)], ro - ri - core, 20,
        lambda a, k: "grasp" if angle_within(a, 0.0, np.radians(45)) else "body", c,
    )
    pieces += revolved_wall([(ri + core, 0.0), (ri + core, h)], core, 20, lambda a, k: "body", colour("cardboard"))
    return Shape(pieces=pieces, mass_kg=p.mass_kg, friction=(0.8, 0.005, 0.0001), description="tape roll")
