"""Shared fixtures of the grasp tests: a can-like cylinder, its side band as the region, a known grasp."""

import numpy as np
import trimesh

from zerodex.grasp.scene import GraspObject

CAN_RADIUS_M = 0.033
CAN_HEIGHT_M = 0.12


def can_object() -> GraspObject:
    return GraspObject.from_mesh("can", trimesh.creation.cylinder(radius=CAN_RADIUS_M, height=CAN_HEIGHT_M, sections=32))


def can_side_region(obj: GraspObject, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Surface samples on the can's side within 3 cm of its middle: a handle-like band."""
    p, n = obj.surface_points(3000, seed=seed)
    keep = (np.abs(n[:, 2]) < 0.1) & (np.abs(p[:, 2]) < 0.03)
    return p[keep], n[keep]


def wrap_pose(angle_deg: float = 60.0, offset_m: float = 0.01) -> np.ndarray:
    """T_obj_palm facing the can's side at +x, lateral axis along the can turned by `angle_deg` about
    the normal (the template's convention), the palm `offset_m` off the surface."""
    n = np.array([1.0, 0.0, 0.0])
    z = -n
    y0 = np.array([0.0, 0.0, 1.0])
    x0 = np.cross(y0, z)
    c, s = np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))
    x = c * x0 - s * y0
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, np.cross(z, x), z
    T[:3, 3] = (CAN_RADIUS_M + offset_m) * n
    return T


def closed_can_wrap(scene) -> tuple[np.ndarray, object]:
    """The wrap at `wrap_pose()` with its fingers closed on the can in `scene` (pose, `ClosingResult`)."""
    from zerodex.grasp.closing import close_fingers
    from zerodex.grasp.hand_model import command_from_normalized

    T = wrap_pose(60.0, 0.01)
    return T, close_fingers(scene, T, command_from_normalized(np.array([0, 0, 0, 0, 0, 0.3])))
