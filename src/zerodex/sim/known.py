"""The known objects of a simulated scene: what a real rig would get from scanning and pose estimation.

Each library object's own mesh at its current pose, and the table top as a fixed box: the simulated
table's slab (same extent and thickness). This is the scene geometry the pipeline may use; part
labels, segmentation and evaluation targets stay in sim/.
"""

from __future__ import annotations

import numpy as np
import trimesh

from zerodex.known_objects import KnownObject
from zerodex.sim.world import TABLE_HALF_SIZE_XY_M, TABLE_THICKNESS_M, TABLE_TOP_Z_M


def known_objects_from_scene(scene) -> tuple[KnownObject, ...]:
    """Known objects of a `SimScene` at its current state: every object, plus the table as 'table'."""
    out = []
    for name, obj in scene.world.objects.items():
        mesh = obj.mesh_obj()
        mesh = trimesh.Trimesh(vertices=np.asarray(mesh.vertices), faces=np.asarray(mesh.faces), process=False)
        fixed = bool(getattr(obj, "fixed", False)) or _is_fixed_body(scene, name)
        out.append(KnownObject(name, obj.category, mesh, scene.world.T_world_obj(name), fixed=fixed))
    hx, hy = TABLE_HALF_SIZE_XY_M
    T_table = np.eye(4)
    T_table[:3, 3] = [0.0, 0.0, TABLE_TOP_Z_M - TABLE_THICKNESS_M / 2]
    out.append(KnownObject("table", "table", trimesh.creation.box((2 * hx, 2 * hy, TABLE_THICKNESS_M)), T_table, fixed=True))
    return tuple(out)


def _is_fixed_body(scene, name: str) -> bool:
    from zerodex.sim.ground_truth import _is_fixed

    return bool(_is_fixed(scene.world, name))
