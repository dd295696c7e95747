"""Small scenes for the motion tests: the arm on a table, a block, a carried box."""

from __future__ import annotations

import warnings

import numpy as np
import trimesh

from zerodex.known_objects import KnownObject
from zerodex.motion.robot_model import BoxObstacle, PlanningModel, build_planning_model, table_box

TABLE_TOP_Z_M = 0.75


def T_world_base() -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (-0.40, 0.0, TABLE_TOP_Z_M)
    return T


def table() -> BoxObstacle:
    return table_box(TABLE_TOP_Z_M, (0.60, 0.45), 0.04)


def box_object(name: str, center_world: tuple[float, float, float], size_m: tuple[float, float, float], fixed: bool = False) -> KnownObject:
    T = np.eye(4)
    T[:3, 3] = center_world
    return KnownObject(name, "box", trimesh.creation.box(extents=size_m), T, fixed=fixed)


def planning_model(obstacles=None, **kwargs) -> PlanningModel:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return build_planning_model([table()] if obstacles is None else obstacles, T_world_base(), **kwargs)


def line_of_poses(T_start: np.ndarray, delta_world_m: tuple[float, float, float], n: int) -> np.ndarray:
    """(n, 4, 4) poses moving the origin of `T_start` by `delta_world_m` in a straight line."""
    out = np.repeat(T_start[None], n, axis=0)
    out[:, :3, 3] += np.linspace(0.0, 1.0, n)[:, None] * np.asarray(delta_world_m)[None]
    return out
