"""Putting library objects into a MuJoCo model through MjSpec: one body, one geom per piece.

Geoms are named `<prefix><object>/<part>/<piece index>` so a segmentation render maps geom ids
back to (object, part); the body carries the object's mass and the inertia of its pieces.
"""

from __future__ import annotations

import mujoco
import numpy as np

from zerodex.sim.objects.errors import ObjectLibraryError
from zerodex.sim.objects.model import ObjectModel

OBJECT_GEOM_GROUP = 1
# Bodies of a few grams and millimetres (debris) have inertias near 1e-8 kg m^2, which make
# MuJoCo's contact solver rock them forever at a 2 ms step; their principal inertias are raised
# to at least mass * MIN_GYRATION_RADIUS_M**2 (it changes nothing for larger objects).
MIN_GYRATION_RADIUS_M = 0.008
# A friction-held slide joint (`SlideHold`) sticks through MuJoCo's soft friction constraint,
# which lets a load under the friction limit creep at a speed proportional to the constraint's
# regularisation (1 - d) / d and its time constant. With MuJoCo's defaults (d = 0.9, 0.02 s) an
# 11 N press creeps a 20 g peg by centimetres a second; with the stiffest impedance MuJoCo
# allows (d = 0.9999) and a time constant of two 2 ms steps it creeps about 0.01 mm/s per newton
# (measured: 11.3 N for 3 s moves it 0.35 mm); the hold's armature (50 g by default) cuts that
# by the ratio of the masses (0.11 mm in 3 s for a 10 g peg). The joint limit is as stiff.
SLIDE_SOLREF = (0.004, 1.0)
SLIDE_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
_GEOM_TYPES = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
    "mesh": mujoco.mjtGeom.mjGEOM_MESH,
}


def add_object_to_spec(
    parent: mujoco.MjsBody,
    obj: ObjectModel,
    pos_world,
    quat_world_wxyz=(1.0, 0.0, 0.0, 0.0),
    free: bool = True,
    name_prefix: str = "",
) -> mujoco.MjsBody:
    """Add `obj` as a child body of `parent` at pos_world / quat_world_wxyz (w, x, y, z).

    free: give the body a freejoint `<prefix><object>/free` (only under the world body), or,
    when the object has a `hold`, a slide joint `<prefix><object>/slide` along its z axis with the
    hold's friction and travel; otherwise it is fixed to its parent. Returns the new body, named `<prefix><object>`.
    Mass and inertia are set explicitly on the body (total = obj.mass_kg) and, consistently,
    through per-geom densities. The default class `<prefix><object>/main` gives every geom
    friction obj.friction, condim obj.condim, contype = conaffinity = 1 and group
    OBJECT_GEOM_GROUP.
    """
    if free and parent.name != "world":
        raise ObjectLibraryError(
            f"add_object_to_spec({obj.name!r}): a free object must be a child of the world body, "
            f"not of {parent.name!r}; pass free=False to fix it to that body"
        )
    pos = np.asarray(pos_world, dtype=float)
    quat = np.asarray(quat_world_wxyz, dtype=float)
    if pos.shape != (3,) or not np.all(np.isfinite(pos)):
        raise ObjectLibraryError(f"add_object_to_spec({obj.name!r}): pos_world must be 3 finite values, got {pos_world!r}")
    if quat.shape != (4,) or abs(np.linalg.norm(quat) - 1.0) > 1e-6:
        raise ObjectLibraryError(
            f"add_object_to_spec({obj.name!r}): quat_world_wxyz must be a unit (w, x, y, z), got {quat_world_wxyz!r}"
        )
    child = _object_spec(obj, free)
    frame = parent.add_frame(pos=pos.tolist(), quat=quat.tolist())
    body = frame.attach_body(child.body("root"), f"{name_prefix}{obj.name}/", "")
    body.name = f"{name_prefix}{obj.name}"
    return body


def geom_name(obj: ObjectModel, piece_index: int, name_prefix: str = "") -> str:
    """The MuJoCo geom name of piece `piece_index` of `obj`."""
    return f"{name_prefix}{obj.name}/{obj.pieces[piece_index].part}/{piece_index}"


def parse_geom_name(name: str) -> tuple[str, str, int] | None:
    """(object name with prefix, part, piece index) of an object geom name, or None if not one."""
    bits = name.rsplit("/", 2)
    if len(bits) != 3 or not bits[2].isdigit():
        return None
    return bits[0], bits[1], int(bits[2])


def inertia_of(obj: ObjectModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(com_obj (3,), inertia_obj (3, 3) about the com, densities (n_pieces,) kg/m^3) of `obj`.

    Each piece is a solid of uniform density proportional to its density_scale; the densities
    are scaled so the pieces' masses sum to obj.mass_kg.
    """
    meshes = [p.mesh_obj() for p in obj.pieces]
    vols = np.array([abs(m.volume) for m in meshes])
    scales = np.array([p.density_scale for p in obj.pieces])
    rho = obj.mass_kg / float(np.sum(vols * scales)) * scales
    masses = rho * vols
    coms = np.array([m.center_mass for m in meshes])
    com = (masses[:, None] * coms).sum(axis=0) / masses.sum()
    inertia = np.zeros((3, 3))
    for m, mass_i, rho_i, c in zip(meshes, masses, rho, coms):
        d = c - com
        inertia += np.asarray(m.moment_inertia) * (rho_i / m.density) + mass_i * (d @ d * np.eye(3) - np.outer(d, d))
    return com, inertia, rho


def single_object_spec(obj: ObjectModel, drop_height_m: float = 0.0, free: bool = True, timestep_s: float = 0.002) -> mujoco.MjSpec:
    """A minimal world: a table plane at z = 0, a light, and `obj` upright above it."""
    spec = mujoco.MjSpec()
    spec.option.timestep = timestep_s
    spec.worldbody.add_geom(
        name="table", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2.0, 2.0, 0.05], rgba=[0.8, 0.8, 0.8, 1.0],
        friction=[0.9, 0.005, 0.0001],
    )
    spec.worldbody.add_light(pos=[0.0, 0.0, 2.0], dir=[0.0, 0.0, -1.0])
    add_object_to_spec(spec.worldbody, obj, (0.0, 0.0, obj.rest_height_m + drop_height_m), free=free)
    return spec


def _object_spec(obj: ObjectModel, free: bool) -> mujoco.MjSpec:
    child = mujoco.MjSpec()
    # Shared contact settings live in the object's default class ('<object>/main' once attached).
    child.default.geom.friction = list(obj.friction)
    child.default.geom.condim = obj.condim
    child.default.geom.contype = 1
    child.default.geom.conaffinity = 1
    child.default.geom.group = OBJECT_GEOM_GROUP
    body = child.worldbody.add_body(name="root")
    if free and obj.hold is not None:
        _add_slide_hold(body, obj.hold)
    elif free:
        body.add_freejoint(name="free")
    com, inertia, rho = inertia_of(obj)
    inertia = _with_min_gyration_radius(inertia, obj.mass_kg)
    body.explicitinertial = True
    body.mass = float(obj.mass_kg)
    body.ipos = com.tolist()
    body.fullinertia = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]
    for i, piece in enumerate(obj.pieces):
        geom = body.add_geom(name=f"{piece.part}/{i}", type=_GEOM_TYPES[piece.kind])
        if piece.kind == "mesh":
            mesh = child.add_mesh(name=f"mesh/{i}")
            mesh.uservert = np.asarray(piece.vertices_obj, dtype=float).ravel().tolist()
            geom.meshname = f"mesh/{i}"
        else:
            size = list(piece.size) + [0.0] * (3 - len(piece.size))
            geom.size = size
            geom.pos = list(piece.pos_obj)
            geom.quat = list(piece.quat_obj_wxyz)
        geom.rgba = list(piece.rgba)
        geom.density = float(rho[i])
    return child


def _add_slide_hold(body: mujoco.MjsBody, hold) -> None:
    joint = body.add_joint(name="slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0.0, 0.0, 1.0])
    joint.frictionloss = float(hold.frictionloss_n)
    joint.armature = float(hold.armature_kg)
    joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    joint.range = [-float(hold.travel_down_m), float(hold.travel_up_m)]
    joint.solref_friction = list(SLIDE_SOLREF)
    joint.solimp_friction = list(SLIDE_SOLIMP)
    joint.solref_limit = list(SLIDE_SOLREF)
    joint.solimp_limit = list(SLIDE_SOLIMP)


def _with_min_gyration_radius(inertia: np.ndarray, mass_kg: float) -> np.ndarray:
    floor = mass_kg * MIN_GYRATION_RADIUS_M**2
    w, V = np.linalg.eigh(inertia)
    if np.all(w >= floor):
        return inertia
    return V @ np.diag(np.maximum(w, floor)) @ V.T
