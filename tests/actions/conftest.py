"""Shared builders for the actions tests: box-shaped known objects."""

from __future__ import annotations

import numpy as np
import trimesh

from zerodex.known_objects import KnownObject


def box_object(name: str, size_m, centre_world, yaw_rad: float = 0.0, category: str = "box", fixed: bool = False) -> KnownObject:
    """A box of `size_m` (x, y, z) whose frame is at its bottom centre, standing at `centre_world`'s xy."""
    size = np.asarray(size_m, dtype=float)
    mesh = trimesh.creation.box(extents=size)
    mesh.apply_translation([0.0, 0.0, size[2] / 2])
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    T = np.eye(4)
    T[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    T[:3, 3] = centre_world
    return KnownObject(name, category, mesh, T, fixed)
