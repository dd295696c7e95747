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


def straight_action(name="push", category="push", length_m=0.2, n=21, rate_hz=20.0, single_anchor=None, **kw):
    """A tool translated along its x by `length_m`; anchors at the start and end positions of its origin."""
    from zerodex.actions import AtomicAction

    poses = np.repeat(np.eye(4)[None], n, axis=0)
    poses[:, 0, 3] = np.linspace(0.0, length_m, n)
    args = dict(name=name, category=category, description="straight push", rate_hz=rate_hz, poses=poses,
                Xs=np.zeros(3), Xe=np.array([length_m, 0.0, 0.0]), tool_category="box", source="test",
                single_anchor=single_anchor)
    args.update(kw)
    return AtomicAction(**args)


def yaw(angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
