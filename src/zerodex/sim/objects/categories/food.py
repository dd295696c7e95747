"""Food categories: apple, banana and orange, with their real sizes and masses, and small pieces
of cooked food (diced vegetables, balls, slices) to toss in a wok.

Round fruit and balls roll, so they use condim 6 (rolling friction). Object frames: z up; origin
at the fruit's centre for round fruit, at the bottom of the middle of the arc for the banana, at
the bottom centre for food pieces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zerodex.sim.objects.palette import colour, palette
from zerodex.sim.objects.params import choice, ranged
from zerodex.sim.objects.registry import Shape, pick_colour, register
from zerodex.sim.objects.shapes import (
    box_piece,
    capsule_between,
    cylinder_between,
    ellipsoid_piece,
    sphere_piece,
)

FRUIT_FRICTION = (0.9, 0.01, 0.002)


@dataclass(frozen=True)
class AppleParams:
    """An apple."""

    radius_m: float = ranged(0.035, 0.045)
    mass_kg: float = ranged(0.15, 0.22)


@register("apple", AppleParams, "food")
def build_apple(p: AppleParams, rng, rgba) -> Shape:
    """Apple: a slightly squat ellipsoid with a short brown stem. Parts: body and grasp (the
    fruit), stem."""
    c = pick_colour(rng, palette("red", "dark_red", "apple_green", "yellow"), rgba)
    r = p.radius_m
    pieces = [
        ellipsoid_piece((0.0, 0.0, 0.0), (r, r, 0.9 * r), "body", c, extra_parts=("grasp",)),
        cylinder_between((0.0, 0.0, 0.85 * r), (0.002, 0.0, 0.9 * r + 0.012), 0.002, "stem", colour("brown")),
    ]
    return Shape(pieces=pieces, mass_kg=p.mass_kg, friction=FRUIT_FRICTION, condim=6)


@dataclass(frozen=True)
class OrangeParams:
    """An orange."""

    radius_m: float = ranged(0.035, 0.045)
    mass_kg: float = ranged(0.13, 0.2)


@register("orange", OrangeParams, "food")
def build_orange(p: OrangeParams, rng, rgba) -> Shape:
    """Orange: a nearly round ellipsoid with a small green calyx on top. Parts: body and grasp
    (the fruit), stem (calyx)."""
    c = pick_colour(rng, palette("orange"), rgba)
    r = p.radius_m
    pieces = [
        ellipsoid_piece((0.0, 0.0, 0.0), (r, r, 0.95 * r), "body", c, extra_parts=("grasp",)),
        cylinder_between((0.0, 0.0, 0.9 * r), (0.0, 0.0, 0.95 * r + 0.002), 0.005, "stem", colour("dark_green")),
    ]
    return Shape(pieces=pieces, mass_kg=p.mass_kg, friction=FRUIT_FRICTION, condim=6)


@dataclass(frozen=True)
class BananaParams:
    """A banana lying on its side, curved in the horizontal plane."""

    length_m: float = ranged(0.17, 0.22)
    radius_m: float = ranged(0.016, 0.02)
    curvature_radius_m: float = ranged(0.12, 0.18)
    mass_kg: float = ranged(0.12, 0.2)


@register("banana", BananaParams, "food")
def build_banana(p: BananaParams, rng, rgba) -> Shape:
    """Banana: six capsules along an arc in the xy plane, thick in the middle and thin at the
    ends, each resting on the table, with a dark stem at one end and a dark tip at the other.
    Parts: grasp (middle two segments), body (the others and the tip), stem."""
    c = pick_colour(rng, palette("banana_yellow", "yellow"), rgba)
    tip_c = colour("brown")
    L, r, Rc = p.length_m, p.radius_m, p.curvature_radius_m
    theta = L / Rc
    n = 6
    angles = np.linspace(-theta / 2, theta / 2, n + 1)
    pts = [np.array([Rc * np.sin(a), Rc * (1.0 - np.cos(a)) - Rc * (1.0 - np.cos(theta / 4)), 0.0]) for a in angles]
    radii = [0.6, 0.85, 1.0, 1.0, 0.85, 0.6]
    pieces = []
    for i in range(n):
        ri = radii[i] * r
        a, b = pts[i].copy(), pts[i + 1].copy()
        a[2] = b[2] = ri
        part = "grasp" if i in (2, 3) else "body"
        pieces.append(capsule_between(a, b, ri, part, c))
    for (end, nxt), part, length in (((pts[0], pts[1]), "stem", 0.018), ((pts[-1], pts[-2]), "body", 0.006)):
        d = (end - nxt) / np.linalg.norm(end - nxt)
        rr = 0.6 * r
        a = end.copy()
        a[2] = rr
        pieces.append(cylinder_between(a, a + length * d, 0.35 * rr, part, tip_c))
    return Shape(pieces=pieces, mass_kg=p.mass_kg, friction=FRUIT_FRICTION)


@dataclass(frozen=True)
class FoodPieceParams:
    """A small piece of cooked food: a diced vegetable, a ball (meatball, fish ball) or a slice."""

    size_m: float = ranged(0.014, 0.022)
    mass_kg: float = ranged(0.003, 0.008)
    kind: str = choice("dice", "ball", "slice")


#: Cooked food on oiled steel: slippery (the wok's 0.4 applies where it is larger).
FOOD_PIECE_FRICTION = (0.35, 0.005, 0.0005)


@register("food_piece", FoodPieceParams, "food")
def build_food_piece(p: FoodPieceParams, rng, rgba) -> Shape:
    """Food piece: a diced cube (green, orange, red or yellow vegetable), a ball (brown) or a
    thick slice (a flat slab, pale), `size_m` across, all MuJoCo primitives (a squat ellipsoid
    touches at one point and spins on MuJoCo's soft contacts for ever). Balls roll (condim 6).
    Parts: body and grasp (the piece)."""
    s = p.size_m
    if p.kind == "dice":
        c = pick_colour(rng, palette("green", "orange", "red", "yellow"), rgba)
        pieces = [box_piece((0.0, 0.0, s / 2), (s / 2, s / 2, s / 2), "body", c, extra_parts=("grasp",))]
        condim = 4
    elif p.kind == "ball":
        c = pick_colour(rng, palette("brown", "tan"), rgba)
        pieces = [sphere_piece((0.0, 0.0, s / 2), s / 2, "body", c, extra_parts=("grasp",))]
        condim = 6
    else:
        c = pick_colour(rng, palette("cream", "tan", "apple_green"), rgba)
        pieces = [box_piece((0.0, 0.0, 0.175 * s), (s / 2, 0.4 * s, 0.175 * s), "body", c, extra_parts=("grasp",))]
        condim = 4
    return Shape(pieces=pieces, mass_kg=p.mass_kg, friction=FOOD_PIECE_FRICTION, condim=condim, description=f"food piece ({p.kind})")
