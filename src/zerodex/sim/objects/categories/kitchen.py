"""Kitchen categories: mug, cup, plate, bowl, pot, pan, wok, kettle, stove and bottle.

Vessels are thin walls of revolution made of convex sectors, so items dropped in stay inside.
Object frames: origin at the centre of the bottom, z up, handles and spouts towards +x.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zerodex.sim.objects.model import PartRegion
from zerodex.sim.objects.palette import colour, palette, shade
from zerodex.sim.objects.params import choice, ranged
from zerodex.sim.objects.registry import Shape, pick_colour, register
from zerodex.sim.objects.shapes import (
    angle_within,
    arc_points,
    box_piece,
    capsule_between,
    capsule_chain,
    cylinder_between,
    disc_piece,
    revolved_wall,
    solid_of_revolution,
)

CERAMIC = (0.8, 0.005, 0.0001)
METAL = (0.6, 0.005, 0.0001)
PLASTIC = (0.7, 0.005, 0.0001)


def cavity_region(radius_inner_m: float, z_floor_m: float, z_rim_m: float) -> PartRegion:
    """The 'opening' region of a round vessel: centre halfway up the cavity, box inside the walls."""
    half = 0.75 * radius_inner_m
    return PartRegion(
        part="opening",
        center_obj=(0.0, 0.0, 0.5 * (z_floor_m + z_rim_m)),
        box_min_obj=(-half, -half, z_floor_m - 0.002),
        box_max_obj=(half, half, z_rim_m),
    )


def support_region(center_xy, radius_m: float, z_top_m: float) -> PartRegion:
    """The 'support' region of a flat top: centre on the surface, box up to 8 cm above it."""
    x, y = center_xy
    half = 0.8 * radius_m
    return PartRegion(
        part="support",
        center_obj=(x, y, z_top_m),
        box_min_obj=(x - half, y - half, z_top_m - 0.005),
        box_max_obj=(x + half, y + half, z_top_m + 0.08),
    )


# ---------------------------------------------------------------------------- mug
@dataclass(frozen=True)
class MugParams:
    """Ceramic mug with a side handle (metres, kg)."""

    height_m: float = ranged(0.09, 0.11)
    radius_m: float = ranged(0.038, 0.045)
    wall_m: float = ranged(0.004, 0.006)
    handle_tube_radius_m: float = ranged(0.010, 0.012)
    handle_reach_m: float = ranged(0.036, 0.044)
    mass_kg: float = ranged(0.28, 0.38)


@register("mug", MugParams, "kitchen")
def build_mug(p: MugParams, rng, rgba) -> Shape:
    """Ceramic mug: cylindrical wall of convex sectors, flat bottom, D-shaped handle towards +x.
    Parts: grasp (handle), body (wall), opening (inner floor; region = the cavity)."""
    c = pick_colour(rng, palette("white", "red", "blue", "yellow", "dark_green", "black", "cream"), rgba)
    h, r, t = p.height_m, p.radius_m, p.wall_m
    bottom_t = 0.008
    pieces = revolved_wall([(r, bottom_t), (r, h)], t, 20, lambda a, k: "body", c)
    pieces.append(disc_piece(0.0, bottom_t, r, "opening", c))
    zc = 0.5 * h
    tr = p.handle_tube_radius_m
    x_attach = r - t + tr + 0.001  # the capsule caps stay inside the wall, not poking into the cup
    x_out = r - 0.5 * t + p.handle_reach_m
    arc = arc_points((0.0, 0.0, 0.0), 1.0, (1.0, 0.0, 0.0), (0.0, 0.0, 1.0), np.pi / 2, -np.pi / 2, 7)
    arc = [np.array([x_attach + q[0] * (x_out - x_attach), 0.0, zc + q[2] * 0.30 * h]) for q in arc]
    pieces += capsule_chain(arc, tr, lambda i: "grasp", c)
    return Shape(
        pieces=pieces, mass_kg=p.mass_kg, friction=CERAMIC,
        regions=(cavity_region(r - t, bottom_t, h),),
    )


# ---------------------------------------------------------------------------- cup
@dataclass(frozen=True)
class CupParams:
    """Paper or plastic drinking cup, tapered, no handle."""

    height_m: float = ranged(0.08, 0.12)
    top_radius_m: float = ranged(0.035, 0.045)
    bottom_ratio: float = ranged(0.68, 0.8)
    wall_m: float = ranged(0.003, 0.004)
    mass_kg: float = ranged(0.012, 0.03)


@register("cup", CupParams, "kitchen")
def build_cup(p: CupParams, rng, rgba) -> Shape:
    """Paper/plastic cup: tapered wall in three rings of sectors and a flat bottom.
    Parts: grasp (the middle band of the wall facing +x), body (rest of the wall),
    opening (inner floor; region = the cavity)."""
    c = pick_colour(rng, palette("white", "paper", "red", "light_blue", "yellow", "green"), rgba)
    h, rt = p.height_m, p.top_radius_m
    rb = rt * p.bottom_ratio
    bt = 0.004

    def r_at(z):
        return rb + (rt - rb) * z / h

    prof = [(r_at(z), z) for z in (bt, 0.35 * h, 0.75 * h, h)]

    def part(a, k):
        return "grasp" if k == 1 and angle_within(a, 0.0, np.radians(55)) else "body"

    pieces = revolved_wall(prof, p.wall_m, 18, part, c)
    pieces.append(disc_piece(0.0, bt, rb, "opening", c))
    return Shape(
        pieces=pieces, mass_kg=p.mass_kg, friction=PLASTIC,
        regions=(cavity_region(rb - p.wall_m, bt, h),),
    )


# ---------------------------------------------------------------------------- bowl
@dataclass(frozen=True)
class BowlParams:
    """Ceramic bowl with a curved wall."""

    top_radius_m: float = ranged(0.06, 0.09)
    height_m: float = ranged(0.05, 0.075)
    bottom_ratio: float = ranged(0.45, 0.55)
    wall_m: float = ranged(0.004, 0.006)
    mass_kg: float = ranged(0.2, 0.45)


@register("bowl", BowlParams, "kitchen")
def build_bowl(p: BowlParams, rng, rgba) -> Shape:
    """Ceramic bowl: a curved wall (flat near the bottom, steep at the rim) in four rings of
    sectors on a flat base. Parts: grasp (the rim ring facing +x), body (rest of the wall),
    opening (inner floor; region = the cavity)."""
    c = pick_colour(rng, palette("white", "cream", "light_blue", "red", "dark_green", "black"), rgba)
    rt, h = p.top_radius_m, p.height_m
    rb = rt * p.bottom_ratio
    bt = 0.006
    prof = []
    for s in np.linspace(0.0, 1.0, 5):
        prof.append((rb + (rt - rb) * np.sin(np.pi * s / 2), bt + (h - bt) * (1 - np.cos(np.pi * s / 2))))

    def part(a, k):
        return "grasp" if k == 3 and angle_within(a, 0.0, np.radians(50)) else "body"

    pieces = revolved_wall(prof, p.wall_m, 20, part, c)
    pieces.append(disc_piece(0.0, bt, rb, "opening", c))
    return Shape(
        pieces=pieces, mass_kg=p.mass_kg, friction=CERAMIC,
        regions=(cavity_region(rb - p.wall_m, bt, h),),
    )


# ---------------------------------------------------------------------------- plate
@dataclass(frozen=True)
class PlateParams:
    """Dinner plate: flat base with a flared rim."""

    radius_m: float = ranged(0.10, 0.13)
    height_m: float = ranged(0.016, 0.025)
    base_ratio: float = ranged(0.62, 0.72)
    thickness_m: float = ranged(0.004, 0.006)
    mass_kg: float = ranged(0.35, 0.6)


@register("plate", PlateParams, "kitchen")
def build_plate(p: PlateParams, rng, rgba) -> Shape:
    """Dinner plate: flat round base and a flared rim ring of sectors.
    Parts: grasp (the rim facing +x), body (rest of the rim), support (top of the base;
    region = above it)."""
    c = pick_colour(rng, palette("white", "cream", "light_blue", "dark_green"), rgba)
    R, h, t = p.radius_m, p.height_m, p.thickness_m
    rb = R * p.base_ratio

    def part(a, k):
        return "grasp" if angle_within(a, 0.0, np.radians(40)) else "body"

    pieces = revolved_wall([(rb, 0.0), (R, h)], t * 1.2, 24, part, c, inward=True)
    pieces.append(disc_piece(0.0, t, rb, "support", c))
    return Shape(
        pieces=pieces, mass_kg=p.mass_kg, friction=CERAMIC,
        regions=(support_region((0.0, 0.0), rb, t),),
    )


# ---------------------------------------------------------------------------- pot
@dataclass(frozen=True)
class PotParams:
    """Cooking pot with two loop handles."""

    radius_m: float = ranged(0.08, 0.11)
    height_m: float = ranged(0.08, 0.13)
    wall_m: float = ranged(0.004, 0.006)
    handle_tube_radius_m: float = ranged(0.010, 0.012)
    handle_reach_m: float = ranged(0.038, 0.046)
    mass_kg: float = ranged(0.8, 1.4)


@register("pot", PotParams, "kitchen")
def build_pot(p: PotParams, rng, rgba) -> Shape:
    """Cooking pot: cylindrical metal wall, thick bottom, a U-shaped loop handle on each side.
    Parts: grasp (the +x handle), handle_secondary (the -x handle), body (wall),
    opening (inner floor; region = the cavity)."""
    c = pick_colour(rng, palette("steel", "dark_grey", "red", "black"), rgba)
    hc = colour("black")
    r, h, t = p.radius_m, p.height_m, p.wall_m
    bt = 0.007
    pieces = revolved_wall([(r, bt), (r, 0.55 * h), (r, h)], t, 24, lambda a, k: "body", c)
    pieces.append(disc_piece(0.0, bt, r, "opening", c))
    zh = 0.82 * h
    w = 0.035
    for sign, part in ((1.0, "grasp"), (-1.0, "handle_secondary")):
        x0, x1 = sign * (r - t + p.handle_tube_radius_m + 0.001), sign * (r + p.handle_reach_m)
        pts = [(x0, -w, zh), (x1, -w, zh), (x1, w, zh), (x0, w, zh)]
        pieces += capsule_chain(pts, p.handle_tube_radius_m, lambda i, part=part: part, hc, density_scale=0.5)
    return Shape(
        pieces=pieces, mass_kg=p.mass_kg, friction=METAL,
        regions=(cavity_region(r - t, bt, h),),
    )


# ---------------------------------------------------------------------------- pan
@dataclass(frozen=True)
class PanParams:
    """Frying pan (or shallow wok when `style` is 'wok') with a long handle."""

    radius_m: float = ranged(0.09, 0.13)
    height_m: float = ranged(0.035, 0.05)
    base_ratio: float = ranged(0.72, 0.84)
    wall_m: float = ranged(0.004, 0.005)
    handle_length_m: float = ranged(0.15, 0.2)
    handle_radius_m: float = ranged(0.011, 0.014)
    mass_kg: float = ranged(0.6, 1.0)
    style: str = choice("frying_pan", "wok")


@register("pan", PanParams, "kitchen")
def build_pan(p: PanParams, rng, rgba) -> Shape:
    """Frying pan or wok: flared (wok: curved) wall on a flat base and a long handle towards +x,
    rising 10 degrees. Parts: grasp (handle grip), body (wall and handle neck),
    opening (cooking surface; region = the space above it inside the wall)."""
    c = pick_colour(rng, palette("black", "dark_grey", "steel"), rgba)
    hc = colour("black") if c != colour("black") else colour("brown")
    R, h, t = p.radius_m, p.height_m, p.wall_m
    rb = R * p.base_ratio if p.style == "frying_pan" else R * 0.55
    bt = 0.005
    if p.style == "wok":
        prof = [(rb + (R - rb) * np.sin(np.pi * s / 2), bt + (h * 1.5 - bt) * (1 - np.cos(np.pi * s / 2)))
                for s in np.linspace(0, 1, 4)]
        h = h * 1.5
    else:
        prof = [(rb, bt), (R, h)]
    pieces = revolved_wall(prof, t, 24, lambda a, k: "body", c)
    pieces.append(disc_piece(0.0, bt, rb, "opening", c))
    z0 = 0.7 * h
    tilt = np.radians(10.0)
    d = np.array([np.cos(tilt), 0.0, np.sin(tilt)])
    r_wall = float(np.interp(z0, [z for _, z in prof], [r for r, _ in prof]))
    p0 = np.array([r_wall - 0.5 * t, 0.0, z0])
    neck = p0 + 0.25 * p.handle_length_m * d
    end = p0 + p.handle_length_m * d
    pieces.append(cylinder_between(p0, neck, 0.6 * p.handle_radius_m, "body", c, density_scale=0.5))
    pieces.append(capsule_between(neck, end, p.handle_radius_m, "grasp", hc, density_scale=0.3))
    return Shape(
        pieces=pieces, mass_kg=p.mass_kg, friction=METAL,
        regions=(cavity_region(rb - t, bt, h),),
        description="wok" if p.style == "wok" else "frying pan",
    )


# ---------------------------------------------------------------------------- wok
@dataclass(frozen=True)
class WokParams:
    """Carbon-steel wok: a wide shallow bowl with one long handle (a small, tabletop-sized one)."""

    rim_radius_m: float = ranged(0.11, 0.14)
    depth_m: float = ranged(0.05, 0.065)
    base_ratio: float = ranged(0.40, 0.48)
    wall_m: float = ranged(0.003, 0.004)
    handle_length_m: float = ranged(0.16, 0.20)
    handle_radius_m: float = ranged(0.012, 0.014)
    mass_kg: float = ranged(0.5, 0.8)


#: Friction of an oiled carbon-steel wok (MuJoCo takes the larger of two touching geoms' values,
#: so food on it slides as on 0.4 when its own is lower; the hand's fingers keep their own).
WOK_FRICTION = (0.4, 0.005, 0.0001)


@register("wok", WokParams, "kitchen")
def build_wok(p: WokParams, rng, rgba) -> Shape:
    """Wok: a wide shallow bowl, a flat base curving up to a steep rim in rings of convex
    sectors (4 rings of 20), and one long handle towards +x rising 12 degrees from just under the rim.
    Parts: grasp (handle grip), body (wall and handle neck), opening (the flat base; region =
    the bowl up to its rim), functional_tip (the centre of the base, where the food sits and the
    toss acts: an extra part of the base)."""
    c = pick_colour(rng, palette("black", "dark_grey", "steel"), rgba)
    hc = colour("wood") if c != colour("steel") else colour("black")
    R, D, t = p.rim_radius_m, p.depth_m, p.wall_m
    rb = R * p.base_ratio
    bt = 0.004
    prof = [(rb + (R - rb) * np.sin(np.pi * s / 2), bt + (D - bt) * (1 - np.cos(np.pi * s / 2)))
            for s in np.linspace(0.0, 1.0, 5)]
    pieces = revolved_wall(prof, t, 20, lambda a, k: "body", c)
    pieces.append(disc_piece(0.0, bt, rb, "opening", c, extra_parts=("functional_tip",)))
    z0 = 0.85 * D
    tilt = np.radians(12.0)
    d = np.array([np.cos(tilt), 0.0, np.sin(tilt)])
    r_wall = float(np.interp(z0, [z for _, z in prof], [r for r, _ in prof]))
    p0 = np.array([r_wall - 0.5 * t, 0.0, z0])
    neck = p0 + 0.3 * p.handle_length_m * d
    end = p0 + p.handle_length_m * d
    pieces.append(cylinder_between(p0, neck, 0.55 * p.handle_radius_m, "body", c, density_scale=0.35))
    pieces.append(capsule_between(neck, end, p.handle_radius_m, "grasp", hc, density_scale=0.1))
    half = 0.7 * (R - t)
    region = PartRegion(part="opening", center_obj=(0.0, 0.0, 0.5 * (bt + D)),
                        box_min_obj=(-half, -half, bt - 0.002), box_max_obj=(half, half, D))
    return Shape(pieces=pieces, mass_kg=p.mass_kg, friction=WOK_FRICTION, regions=(region,), description="wok")


# ---------------------------------------------------------------------------- kettle
@dataclass(frozen=True)
class KettleParams:
    """Kettle with a side grip and a spout."""

    base_radius_m: float = ranged(0.07, 0.085)
    height_m: float = ranged(0.16, 0.21)
    top_ratio: float = ranged(0.72, 0.86)
    grip_radius_m: float = ranged(0.011, 0.014)
    spout_length_m: float = ranged(0.06, 0.085)
    mass_kg: float = ranged(0.8, 1.3)


@register("kettle", KettleParams, "kitchen")
def build_kettle(p: KettleParams, rng, rgba) -> Shape:
    """Kettle: a tapered convex body with a rounded shoulder and a lid knob, a vertical grip bar
    on -x joined by two arms, a spout rising at 40 degrees towards +x. Parts: grasp (grip bar),
    body (body and arms), functional_tip (spout mouth), lid (knob)."""
    c = pick_colour(rng, palette("steel", "white", "black", "red", "cream"), rgba)
    dark = colour("black") if c != colour("black") else colour("dark_grey")
    rb, h = p.base_radius_m, p.height_m
    rt = rb * p.top_ratio
    zs = 0.85 * h
    prof = [(0.0, 0.0), (rb, 0.0), (rb, 0.03 * h)]
    prof += [(rb + (rt - rb) * s, 0.03 * h + (zs - 0.03 * h) * s) for s in (0.5, 1.0)]
    prof += [(rt * 0.85, 0.95 * h), (rt * 0.6, h), (0.0, h)]
    pieces = [solid_of_revolution(prof, 28, "body", c)]
    pieces.append(disc_piece(h - 0.002, h + 0.016, 0.016, "lid", dark))

    def r_at(z):
        return rb + (rt - rb) * (z - 0.03 * h) / (zs - 0.03 * h)

    gr = p.grip_radius_m
    xg = -(rb + 0.034 + gr)
    z_lo, z_hi = 0.22 * h, 0.80 * h
    pieces.append(capsule_between((xg, 0.0, z_lo), (xg, 0.0, z_hi), gr, "grasp", dark, density_scale=0.5))
    for z in (z_lo, z_hi):
        pieces.append(capsule_between((-(r_at(z) - 0.006), 0.0, z), (xg, 0.0, z), 0.8 * gr, "body", dark, density_scale=0.5))
    a = np.radians(40.0)
    d = np.array([np.cos(a), 0.0, np.sin(a)])
    z0 = 0.38 * h
    s0 = np.array([r_at(z0) - 0.012, 0.0, z0])
    s1 = s0 + (0.012 + 0.7 * p.spout_length_m) * d
    s2 = s0 + (0.012 + p.spout_length_m) * d
    pieces.append(capsule_between(s0, s1, 0.013, "body", c, density_scale=0.3))
    pieces.append(capsule_between(s1, s2, 0.009, "functional_tip", c, density_scale=0.3))
    return Shape(pieces=pieces, mass_kg=p.mass_kg, friction=METAL)


# ---------------------------------------------------------------------------- stove
@dataclass(frozen=True)
class StoveParams:
    """Portable tabletop hob with one or two burners and front knobs."""

    width_m: float = ranged(0.30, 0.45)
    depth_m: float = ranged(0.25, 0.34)
    height_m: float = ranged(0.045, 0.07)
    burner_radius_m: float = ranged(0.06, 0.08)
    n_burners: str = choice("1", "2")
    mass_kg: float = ranged(2.0, 4.0)


@register("stove", StoveParams, "kitchen")
def build_stove(p: StoveParams, rng, rgba) -> Shape:
    """Tabletop stove: a flat box body, one or two dark burner discs on top, round knobs on the
    front face (-y). Fixed by default. Parts: support (the first burner; region = above it),
    grasp (the first knob), body (the box), burner (other burners), knob (other knobs)."""
    c = pick_colour(rng, palette("white", "steel", "black", "dark_grey"), rgba)
    burner_c = colour("dark_grey") if c != colour("dark_grey") else colour("black")
    w, d, h, rb = p.width_m, p.depth_m, p.height_m, p.burner_radius_m
    n = int(p.n_burners)
    rb = min(rb, 0.45 * d, (0.23 * w) if n == 2 else 0.45 * w)
    pieces = [box_piece((0.0, 0.0, h / 2), (w / 2, d / 2, h / 2), "body", c)]
    xs = [0.0] if n == 1 else [-w / 4, w / 4]
    for i, x in enumerate(xs):
        part = "support" if i == 0 else "burner"
        pieces.append(disc_piece(h - 0.001, h + 0.006, rb, part, burner_c, center_xy=(x, 0.02 * d)))
        pieces.append(disc_piece(h + 0.003, h + 0.0065, 0.35 * rb, part, shade(colour("red"), 0.8), center_xy=(x, 0.02 * d)))
    knob_c = colour("black") if c != colour("black") else colour("steel")
    for i, x in enumerate(xs):
        y0 = -d / 2
        pieces.append(cylinder_between((x, y0 + 0.002, h / 2), (x, y0 - 0.018, h / 2), 0.015,
                                       "grasp" if i == 0 else "knob", knob_c))
    return Shape(
        pieces=pieces, mass_kg=p.mass_kg, friction=METAL, fixed_by_default=True,
        regions=(support_region((xs[0], 0.02 * d), rb, h + 0.0065),),
    )


# ---------------------------------------------------------------------------- bottle
@dataclass(frozen=True)
class BottleParams:
    """Plastic or glass bottle with liquid in it."""

    radius_m: float = ranged(0.030, 0.037)
    height_m: float = ranged(0.20, 0.26)
    neck_radius_m: float = ranged(0.012, 0.015)
    mass_kg: float = ranged(0.15, 0.5)


@register("bottle", BottleParams, "kitchen")
def build_bottle(p: BottleParams, rng, rgba) -> Shape:
    """Bottle: cylindrical base and middle, a conical shoulder, a neck and a cap; rolls when
    lying (condim 6). Parts: grasp (middle of the cylinder), body (base, shoulder, neck),
    functional_tip (cap / mouth, where it pours)."""
    c = pick_colour(rng, palette("clear_plastic", "green", "light_blue", "brown", "white"), rgba)
    cap_c = pick_colour(rng, palette("white", "blue", "red", "black"), None)
    r, H, rn = p.radius_m, p.height_m, p.neck_radius_m
    pieces = [
        disc_piece(0.0, 0.3 * H, r, "body", c),
        disc_piece(0.3 * H, 0.65 * H, r, "grasp", c),
        solid_of_revolution([(r, 0.65 * H), (0.8 * r, 0.75 * H), (rn, 0.83 * H)], 24, "body", c),
        disc_piece(0.83 * H - 0.002, 0.94 * H, rn, "body", c),
        disc_piece(0.94 * H, H, rn + 0.002, "functional_tip", cap_c),
    ]
    return Shape(pieces=pieces, mass_kg=p.mass_kg, friction=PLASTIC, condim=6)
