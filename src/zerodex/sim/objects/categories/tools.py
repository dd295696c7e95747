"""Tool categories: hand broom, dustpan, hammer, peg and peg board, knife, sponge.

Each tool has a `grasp` handle (2 to 3.2 cm thick for a power grasp) and a `functional_tip`
where it acts. Object frames: z up in the resting pose, the handle towards +x.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zerodex.sim.objects.model import PartRegion
from zerodex.sim.objects.palette import colour, palette, shade
from zerodex.sim.objects.params import ranged
from zerodex.sim.objects.registry import Shape, pick_colour, register
from zerodex.sim.objects.shapes import (
    box_piece,
    capsule_between,
    disc_piece,
    mesh_piece,
)


def _prism(outline_xy, z0: float, z1: float) -> np.ndarray:
    """(2N, 3) vertices of a vertical prism over a convex (N, 2) outline between z0 and z1."""
    o = np.asarray(outline_xy, dtype=float)
    return np.vstack([np.c_[o, np.full(len(o), z0)], np.c_[o, np.full(len(o), z1)]])


# ---------------------------------------------------------------------------- broom
@dataclass(frozen=True)
class BroomParams:
    """Hand broom (bench brush) standing on its bristles, handle in line with the head."""

    head_length_m: float = ranged(0.14, 0.20)
    head_width_m: float = ranged(0.045, 0.06)
    head_height_m: float = ranged(0.018, 0.026)
    bristle_length_m: float = ranged(0.03, 0.045)
    handle_length_m: float = ranged(0.12, 0.17)
    handle_radius_m: float = ranged(0.011, 0.014)
    mass_kg: float = ranged(0.12, 0.25)


@register("broom", BroomParams, "tool")
def build_broom(p: BroomParams, rng, rgba) -> Shape:
    """Hand broom: a wooden or plastic head block on three rows of bristles, the handle
    continuing from the head's +x end and rising 8 degrees. Parts: grasp (handle),
    body (head block), functional_tip (bristles)."""
    c = pick_colour(rng, palette("wood", "red", "blue", "green", "yellow"), rgba)
    bristle_c = pick_colour(rng, palette("black", "tan", "dark_grey"), None)
    L, W, hh, bl = p.head_length_m, p.head_width_m, p.head_height_m, p.bristle_length_m
    pieces = [box_piece((0.0, 0.0, bl + hh / 2), (L / 2, W / 2, hh / 2), "body", c)]
    row_w = (W - 0.008) / 3
    for k in range(3):
        y = -W / 2 + 0.004 + row_w * (k + 0.5)
        pieces.append(box_piece((0.0, y, bl / 2 + 0.001), (L / 2 - 0.004, 0.42 * row_w, bl / 2 + 0.001),
                                "functional_tip", bristle_c, density_scale=0.35))
    tilt = np.radians(8.0)
    d = np.array([np.cos(tilt), 0.0, np.sin(tilt)])
    p0 = np.array([L / 2 - 0.01, 0.0, bl + hh / 2])
    pieces.append(capsule_between(p0, p0 + p.handle_length_m * d, p.handle_radius_m, "grasp", c))
    return Shape(pieces=pieces, mass_kg=p.mass_kg, friction=(0.9, 0.005, 0.0001), description="hand broom")


# ---------------------------------------------------------------------------- dustpan
@dataclass(frozen=True)
class DustpanParams:
    """Dustpan with a low front lip, sloping side walls and a rear handle."""

    width_m: float = ranged(0.20, 0.28)
    depth_m: float = ranged(0.16, 0.22)
    wall_height_m: float = ranged(0.045, 0.07)
    thickness_m: float = ranged(0.003, 0.005)
    handle_length_m: float = ranged(0.09, 0.13)
    handle_radius_m: float = ranged(0.011, 0.014)
    mass_kg: float = ranged(0.15, 0.3)


@register("dustpan", DustpanParams, "tool")
def build_dustpan(p: DustpanParams, rng, rgba) -> Shape:
    """Dustpan: a flat floor that ends in a thin wedge lip at -x, side walls sloping down to the
    front, a back wall and a handle rising 15 degrees towards +x. Parts: grasp (handle),
    body (walls), functional_tip (front lip), opening (floor; region = above the floor inside)."""
    c = pick_colour(rng, palette("red", "blue", "green", "dark_grey", "yellow"), rgba)
    W, D, H, t = p.width_m, p.depth_m, p.wall_height_m, p.thickness_m
    pieces = [box_piece((0.0, 0.0, t / 2), (D / 2, W / 2, t / 2), "opening", c)]
    lip = [(-D / 2 - 0.02, y, 0.0) for y in (-W / 2, W / 2)] + [(-D / 2, y, z) for y in (-W / 2, W / 2) for z in (0.0, t)]
    pieces.append(mesh_piece(lip, "functional_tip", c))
    for sy in (-1.0, 1.0):
        y0, y1 = sy * (W / 2 - t), sy * W / 2
        verts = [(x, y, z) for y in (y0, y1) for (x, z) in ((-D / 2, 0.0), (-D / 2, 0.25 * H), (D / 2, 0.0), (D / 2, H))]
        pieces.append(mesh_piece(verts, "body", c))
    pieces.append(box_piece((D / 2 - t / 2, 0.0, H / 2), (t / 2, W / 2, H / 2), "body", c))
    a = np.radians(15.0)
    d = np.array([np.cos(a), 0.0, np.sin(a)])
    p0 = np.array([D / 2 - 0.004, 0.0, 0.75 * H])
    pieces.append(capsule_between(p0, p0 + p.handle_length_m * d, p.handle_radius_m, "grasp", shade(c, 0.8)))
    region = PartRegion(
        part="opening",
        center_obj=(0.0, 0.0, t + 0.25 * H),
        box_min_obj=(-D / 2 - 0.02, -W / 2 + t, 0.0),
        box_max_obj=(D / 2 - t, W / 2 - t, H),
    )
    return Shape(pieces=pieces, mass_kg=p.mass_kg, friction=(0.7, 0.005, 0.0001), regions=(region,))


# ---------------------------------------------------------------------------- hammer
@dataclass(frozen=True)
class HammerParams:
    """Claw hammer lying on its side: steel head along y, wooden handle along +x."""

    handle_length_m: float = ranged(0.25, 0.32)
    handle_radius_m: float = ranged(0.012, 0.015)
    head_length_m: float = ranged(0.09, 0.12)
    head_half_section_m: float = ranged(0.013, 0.017)
    mass_kg: float = ranged(0.35, 0.6)


@register("hammer", HammerParams, "tool")
def build_hammer(p: HammerParams, rng, rgba) -> Shape:
    """Hammer lying on the table: a steel head block along y (striking face at +y, claw at -y)
    and a handle along +x that slopes down to touch the table at its end. The head is eight
    times denser than the handle. Parts: grasp (the handle's outer 65%), body (head and handle
    neck), functional_tip (striking face)."""
    c = pick_colour(rng, palette("wood", "black", "red", "yellow"), rgba)
    steel = colour("steel")
    hl, hs, L, r = p.head_length_m, p.head_half_section_m, p.handle_length_m, p.handle_radius_m
    face = 0.014
    pieces = [
        box_piece((0.0, -face / 2, hs), (hs, hl / 2 - face / 2, hs), "body", steel, density_scale=8.0),
        box_piece((0.0, hl / 2 - face / 2, 1.05 * hs), (1.05 * hs, face / 2, 1.05 * hs), "functional_tip",
                  shade(steel, 0.85), density_scale=8.0),
    ]
    p0 = np.array([0.5 * hs, 0.0, hs])
    p1 = np.array([L, 0.0, r])
    mid = p0 + 0.35 * (p1 - p0)
    pieces.append(capsule_between(p0, mid, r * 0.9, "body", c))
    pieces.append(capsule_between(mid, p1, r, "grasp", c))
    return Shape(pieces=pieces, mass_kg=p.mass_kg, friction=(0.8, 0.005, 0.0001))


# ---------------------------------------------------------------------------- peg
@dataclass(frozen=True)
class PegParams:
    """Wooden peg standing upright, to be hammered into a peg board."""

    radius_m: float = ranged(0.008, 0.012)
    length_m: float = ranged(0.06, 0.09)
    mass_kg: float = ranged(0.01, 0.03)


@register("peg", PegParams, "tool")
def build_peg(p: PegParams, rng, rgba) -> Shape:
    """Peg: an upright cylindrical shaft with a wider round head on top (where a hammer strikes).
    Parts: grasp (upper shaft), body (lower shaft), top (head)."""
    c = pick_colour(rng, palette("wood", "red", "blue", "yellow", "green"), rgba)
    r, L = p.radius_m, p.length_m
    pieces = [
        disc_piece(0.0, 0.5 * L, r, "body", c),
        disc_piece(0.5 * L, L, r, "grasp", c),
        disc_piece(L, L + 0.008, 1.4 * r, "top", shade(c, 0.85)),
    ]
    return Shape(pieces=pieces, mass_kg=p.mass_kg, friction=(0.8, 0.005, 0.0001))


@dataclass(frozen=True)
class PegBoardParams:
    """Wooden block with a square blind hole for a peg."""

    side_m: float = ranged(0.10, 0.14)
    height_m: float = ranged(0.035, 0.05)
    hole_half_m: float = ranged(0.0135, 0.016)
    mass_kg: float = ranged(0.2, 0.4)


@register("peg_board", PegBoardParams, "tool")
def build_peg_board(p: PegBoardParams, rng, rgba) -> Shape:
    """Peg board: a square block with a square blind hole in its centre, built as a base plate
    and four frame blocks. Parts: grasp (the +x frame block), body (the rest), opening (hole
    floor; region = the hole)."""
    c = pick_colour(rng, palette("wood", "tan", "brown"), rgba)
    S, H, a = p.side_m, p.height_m, p.hole_half_m
    bt = 0.01
    hz = (H - bt) / 2
    zc = bt + hz
    side = (S / 2 - a) / 2
    pieces = [
        box_piece((0.0, 0.0, bt / 2), (S / 2, S / 2, bt / 2), "body", c),
        box_piece((0.0, 0.0, bt - 0.001), (a, a, 0.001), "opening", shade(c, 0.6)),
        box_piece((a + side, 0.0, zc), (side, S / 2, hz), "grasp", c),
        box_piece((-(a + side), 0.0, zc), (side, S / 2, hz), "body", c),
        box_piece((0.0, a + side, zc), (a, side, hz), "body", c),
        box_piece((0.0, -(a + side), zc), (a, side, hz), "body", c),
    ]
    region = PartRegion(
        part="opening", center_obj=(0.0, 0.0, 0.5 * (bt + H)),
        box_min_obj=(-a, -a, bt - 0.002), box_max_obj=(a, a, H + 0.02),
    )
    return Shape(pieces=pieces, mass_kg=p.mass_kg, friction=(0.8, 0.005, 0.0001), regions=(region,))


# ---------------------------------------------------------------------------- knife
@dataclass(frozen=True)
class KnifeParams:
    """Kitchen knife lying flat: handle towards +x, blade towards -x, edge on -y."""

    handle_length_m: float = ranged(0.10, 0.13)
    handle_width_m: float = ranged(0.022, 0.026)
    handle_thickness_m: float = ranged(0.018, 0.022)
    blade_length_m: float = ranged(0.12, 0.19)
    blade_width_m: float = ranged(0.028, 0.042)
    mass_kg: float = ranged(0.08, 0.18)


@register("knife", KnifeParams, "tool")
def build_knife(p: KnifeParams, rng, rgba) -> Shape:
    """Kitchen knife lying flat: a box handle along +x and a thin steel blade along -x tapering
    to a point, split into the spine and a narrow cutting-edge strip on -y. Parts: grasp
    (handle), body (blade spine), functional_tip (cutting edge)."""
    c = pick_colour(rng, palette("black", "wood", "red", "dark_grey"), rgba)
    steel = colour("steel")
    Lh, hw, ht = p.handle_length_m, p.handle_width_m, p.handle_thickness_m
    Lb, bw = p.blade_length_m, p.blade_width_m
    bt = 0.0025
    pieces = [box_piece((Lh / 2, 0.0, ht / 2), (Lh / 2, hw / 2, ht / 2), "grasp", c)]
    y_top, y_bot = bw * 0.35, -bw * 0.65
    e = 0.006
    spine = [(0.005, y_top), (0.005, y_bot + e), (-0.85 * Lb, y_bot + e), (-Lb, y_top * 0.2), (-0.6 * Lb, y_top)]
    edge = [(0.005, y_bot + e), (0.005, y_bot), (-0.8 * Lb, y_bot + 0.3 * e), (-0.85 * Lb, y_bot + e)]
    pieces.append(mesh_piece(_prism(spine, 0.0, bt), "body", steel, density_scale=4.0))
    pieces.append(mesh_piece(_prism(edge, 0.0, bt * 0.8), "functional_tip", shade(steel, 1.1), density_scale=4.0))
    return Shape(pieces=pieces, mass_kg=p.mass_kg, friction=(0.7, 0.005, 0.0001))


# ---------------------------------------------------------------------------- sponge
@dataclass(frozen=True)
class SpongeParams:
    """Kitchen sponge: a foam block with a scrubbing layer on top."""

    length_m: float = ranged(0.09, 0.11)
    width_m: float = ranged(0.06, 0.07)
    foam_height_m: float = ranged(0.025, 0.035)
    scrub_thickness_m: float = ranged(0.004, 0.007)
    mass_kg: float = ranged(0.008, 0.02)


@register("sponge", SpongeParams, "tool")
def build_sponge(p: SpongeParams, rng, rgba) -> Shape:
    """Sponge: a soft foam block with a green scrubbing pad on top; high friction.
    Parts: body and grasp (the foam), functional_tip (the scrubbing pad)."""
    c = pick_colour(rng, palette("yellow", "pink", "light_blue", "orange"), rgba)
    L, W, hf, hs = p.length_m, p.width_m, p.foam_height_m, p.scrub_thickness_m
    pieces = [
        box_piece((0.0, 0.0, hf / 2), (L / 2, W / 2, hf / 2), "body", c, extra_parts=("grasp",)),
        box_piece((0.0, 0.0, hf + hs / 2), (L / 2, W / 2, hs / 2), "functional_tip", colour("dark_green"),
                  density_scale=2.0),
    ]
    return Shape(pieces=pieces, mass_kg=p.mass_kg, friction=(1.2, 0.01, 0.001))
