"""Trash categories: crumpled paper, empty can, snack wrapper and small debris to sweep.

Crumpled paper is a cluster of random convex blobs turned onto a stable, flattened base, so it
rests in the pose it is built in; debris is made of primitives. Object frames: z up; origin at the centre of mass for blobs, at
the bottom centre otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from zerodex.sim.objects.palette import palette, shade
from zerodex.sim.objects.params import choice, ranged
from zerodex.sim.objects.pieces import quat_wxyz_from_z_to, quat_wxyz_to_matrix
from zerodex.sim.objects.registry import Shape, pick_colour, register
from zerodex.sim.objects.shapes import (
    box_piece,
    disc_piece,
    ellipsoid_piece,
    lumpy_blob_vertices,
    mesh_piece,
)


def stable_blob_vertices(blobs: list[np.ndarray], flat_fraction: float = 0.12) -> list[np.ndarray]:
    """Vertices of convex blobs (one (V, 3) array each) turned together onto a stable flat base.

    The solid is the union of the blobs' hulls, of uniform density. The face plane of the
    union's hull nearest to its centre of mass (the volume-weighted mean of the hulls', overlaps
    ignored as the inertia computation does) is a stable resting face, so it is turned to point
    down; then the lowest `flat_fraction` of the height is cut flat, so the object stands on a
    base rather than a small facet (tiny light pieces rock on a small one in MuJoCo). The
    centre of mass of the result goes to the origin.
    """
    def com_of(hulls):
        vols = np.array([h.volume for h in hulls])
        return (vols[:, None] * np.array([h.center_mass for h in hulls])).sum(axis=0) / vols.sum()

    hulls = [trimesh.convex.convex_hull(v) for v in blobs]
    com = com_of(hulls)
    outer = trimesh.convex.convex_hull(np.vstack([h.vertices for h in hulls]))
    normals = np.asarray(outer.face_normals)
    dist = np.einsum("ij,ij->i", normals, np.asarray(outer.triangles[:, 0]) - com)
    n = normals[int(np.argmin(dist))]
    R = quat_wxyz_to_matrix(quat_wxyz_from_z_to(-n)).T
    turned = [(np.asarray(h.vertices) - com) @ R.T for h in hulls]
    zs = np.concatenate([v[:, 2] for v in turned])
    cut = zs.min() + flat_fraction * np.ptp(zs)
    cut_hulls = []
    for v in turned:
        v = v.copy()
        v[:, 2] = np.maximum(v[:, 2], cut)
        cut_hulls.append(trimesh.convex.convex_hull(v))
    com = com_of(cut_hulls)
    return [np.asarray(h.vertices) - com for h in cut_hulls]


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
    """Small debris: a crumb (two overlapping boxes turned against each other, brown), a pebble
    (a squat ellipsoid, grey) or a paper scrap (a thin slab), all MuJoCo primitives: convex
    meshes a few millimetres across rock forever on MuJoCo's soft contacts. Parts: body and
    grasp (the piece)."""
    s = p.size_m / 2
    if p.kind == "crumb":
        c = pick_colour(rng, palette("brown", "tan", "cardboard"), rgba)
        yaw = rng.uniform(0.0, np.pi)
        pieces = []
        for k, (fx, fy, fz) in enumerate(((1.0, 0.6, 0.45), (0.7, 0.75, 0.6))):
            hz = fz * s * rng.uniform(0.85, 1.0)
            pieces.append(box_piece((0.0, 0.0, hz), (fx * s, fy * s, hz), "body", shade(c, 1.0 - 0.1 * k),
                                    yaw_rad=yaw + k * rng.uniform(0.5, 1.0), extra_parts=("grasp",)))
    elif p.kind == "pebble":
        c = pick_colour(rng, palette("grey", "dark_grey", "tan"), rgba)
        hz = 0.5 * s
        pieces = [ellipsoid_piece((0.0, 0.0, hz), (s, 0.8 * s, hz), "body", c, extra_parts=("grasp",))]
    else:
        c = pick_colour(rng, palette("paper", "cream", "light_blue"), rgba)
        hz = 0.0015
        pieces = [box_piece((0.0, 0.0, hz), (s, 0.7 * s, hz), "body", c, yaw_rad=rng.uniform(0.0, np.pi),
                            extra_parts=("grasp",))]
    return Shape(pieces=pieces, mass_kg=p.mass_kg, friction=(0.8, 0.005, 0.0005), description=f"{p.kind} (debris)")
