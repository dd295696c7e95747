"""Trash categories: crumpled paper, empty can, snack wrapper and small debris to sweep.

Crumpled shapes are random convex blobs turned onto their most stable face, so they rest in
the pose they are built in. Object frames: z up; origin at the centre of mass for blobs, at
the bottom centre otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from zerodex.sim.objects.palette import palette, shade
from zerodex.sim.objects.pieces import quat_wxyz_from_z_to, quat_wxyz_to_matrix
from zerodex.sim.objects.params import choice, ranged
from zerodex.sim.objects.registry import Shape, pick_colour, register
from zerodex.sim.objects.shapes import disc_piece, lumpy_blob_vertices, mesh_piece


def stable_blob_vertices(blobs: list[np.ndarray]) -> list[np.ndarray]:
    """Vertices of convex blobs (one (V, 3) array each) turned together onto a stable face.

    The solid is the union of the blobs' hulls, of uniform density; its centre of mass (the
    volume-weighted mean of the hulls', overlaps ignored as the inertia computation does) goes
    to the origin. The face plane of the union's hull nearest to that point is a stable resting
    face (the point projects inside it), so it is turned to point down.
    """
    hulls = [trimesh.convex.convex_hull(v) for v in blobs]
    vols = np.array([h.volume for h in hulls])
    com = (vols[:, None] * np.array([h.center_mass for h in hulls])).sum(axis=0) / vols.sum()
    outer = trimesh.convex.convex_hull(np.vstack([h.vertices for h in hulls]))
    normals = np.asarray(outer.face_normals)
    dist = np.einsum("ij,ij->i", normals, np.asarray(outer.triangles[:, 0]) - com)
    n = normals[int(np.argmin(dist))]
    R = quat_wxyz_to_matrix(quat_wxyz_from_z_to(-n)).T
    return [(np.asarray(h.vertices) - com) @ R.T for h in hulls]


# ---------------------------------------------------------------------------- crumpled paper
@dataclass(frozen=True)
class CrumpledPaperParams:
    """A ball of crumpled paper."""

    radius_m: float = ranged(0.022, 0.035)
    flatness: float = ranged(0.7, 0.95)
    mass_kg: float = ranged(0.003, 0.008)


@register("crumpled_paper", CrumpledPaperParams, "trash")
def build_crumpled_paper(p: CrumpledPaperParams, rng, rgba) -> Shape:
    """Crumpled paper: a dented convex blob with three smaller lumps (random per seed), resting on
    a stable face.
    Parts: body and grasp (the whole ball)."""
    c = pick_colour(rng, palette("paper", "white", "cream", "light_blue", "yellow"), rgba)
    r = p.radius_m
    blobs = [lumpy_blob_vertices(rng, (r, r * (0.85 + 0.15 * p.flatness), r * p.flatness), (0, 0, 0), 40, 0.3)]
    for _ in range(3):
        d = rng.normal(size=3)
        d *= 0.45 * r / np.linalg.norm(d)
        d[2] *= p.flatness
        blobs.append(lumpy_blob_vertices(rng, (0.6 * r,) * 3, d, 24, 0.35))
    pieces = [mesh_piece(v, "body", shade(c, 1.0 - 0.05 * k), extra_parts=("grasp",))
              for k, v in enumerate(stable_blob_vertices(blobs))]
    return Shape(pieces=pieces, mass_kg=p.mass_kg, friction=(0.9, 0.01, 0.001), description="crumpled paper")


# ---------------------------------------------------------------------------- can
@dataclass(frozen=True)
class CanParams:
    """Empty aluminium drink can standing upright."""

    radius_m: float = ranged(0.031, 0.034)
    height_m: float = ranged(0.112, 0.124)
    mass_kg: float = ranged(0.012, 0.018)


@register("can", CanParams, "trash")
def build_can(p: CanParams, rng, rgba) -> Shape:
    """Empty drink can: a cylinder with a narrower bottom dome and top neck; rolls when lying
    (condim 6). Parts: body and grasp (the cylinder), and the rims belong to body."""
    c = pick_colour(rng, palette("red", "blue", "silver_foil", "green", "yellow", "black"), rgba)
    metal = (0.78, 0.78, 0.80, 1.0)
    r, H = p.radius_m, p.height_m
    pieces = [
        disc_piece(0.0, 0.008, r - 0.005, "body", metal),
        disc_piece(0.008, H - 0.012, r, "body", c, extra_parts=("grasp",)),
        disc_piece(H - 0.012, H, r - 0.006, "body", metal),
    ]
    return Shape(pieces=pieces, mass_kg=p.mass_kg, friction=(0.6, 0.005, 0.0002), condim=6,
                 description="empty can")


# ---------------------------------------------------------------------------- wrapper
@dataclass(frozen=True)
class WrapperParams:
    """A crinkled, flattened snack wrapper."""

    length_m: float = ranged(0.08, 0.14)
    width_m: float = ranged(0.045, 0.07)
    thickness_m: float = ranged(0.004, 0.008)
    mass_kg: float = ranged(0.002, 0.005)


@register("wrapper", WrapperParams, "trash")
def build_wrapper(p: WrapperParams, rng, rgba) -> Shape:
    """Snack wrapper: two overlapping thin slabs with jittered outlines and crinkled top
    surfaces, flat underneath. Parts: body and grasp (the whole wrapper)."""
    c = pick_colour(rng, palette("silver_foil", "orange", "red", "purple", "green", "yellow"), rgba)
    L, W, t = p.length_m, p.width_m, p.thickness_m
    pieces = []
    for k, (x0, x1) in enumerate(((-L / 2, 0.12 * L), (-0.12 * L, L / 2))):
        xs = np.linspace(x0, x1, 4)
        outline = [(x, sy * W / 2 * (0.8 + 0.2 * rng.random())) for x in xs for sy in (-1.0, 1.0)]
        verts = [(x, y, 0.0) for x, y in outline]
        verts += [(x * 0.97, y * 0.92, t * (0.5 + 0.6 * rng.random())) for x, y in outline]
        pieces.append(mesh_piece(verts, "body", c if k == 0 else shade(c, 0.9), extra_parts=("grasp",)))
    return Shape(pieces=pieces, mass_kg=p.mass_kg, friction=(0.6, 0.005, 0.0001), description="snack wrapper")


# ---------------------------------------------------------------------------- debris
@dataclass(frozen=True)
class DebrisParams:
    """A small piece of debris (crumb, pebble, scrap) to sweep up."""

    size_m: float = ranged(0.008, 0.018)
    mass_kg: float = ranged(0.001, 0.004)
    kind: str = choice("crumb", "pebble", "scrap")


@register("debris", DebrisParams, "trash")
def build_debris(p: DebrisParams, rng, rgba) -> Shape:
    """Small debris: an irregular convex chunk (crumb: brown, rough; pebble: grey, rounded;
    scrap: a paper flake) on its most stable face. Parts: body and grasp (the piece)."""
    s = p.size_m / 2
    if p.kind == "crumb":
        c = pick_colour(rng, palette("brown", "tan", "cardboard"), rgba)
        v = lumpy_blob_vertices(rng, (s, 0.8 * s, 0.6 * s), (0, 0, 0), 20, 0.4)
    elif p.kind == "pebble":
        c = pick_colour(rng, palette("grey", "dark_grey", "tan"), rgba)
        v = lumpy_blob_vertices(rng, (s, 0.85 * s, 0.55 * s), (0, 0, 0), 24, 0.12)
    else:
        c = pick_colour(rng, palette("paper", "cream", "light_blue"), rgba)
        v = lumpy_blob_vertices(rng, (s, 0.8 * s, 0.25 * s), (0, 0, 0), 16, 0.2)
    (v,) = stable_blob_vertices([v])
    piece = mesh_piece(v, "body", c, extra_parts=("grasp",))
    return Shape(pieces=[piece], mass_kg=p.mass_kg, friction=(0.8, 0.005, 0.0005), description=f"{p.kind} (debris)")
