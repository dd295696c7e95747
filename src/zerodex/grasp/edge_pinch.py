"""The edge pinch: a flat object overhanging the table's edge, pinched across its thickness.

A snack wrapper a few millimetres thick leaves no room for a fingertip under it on the table, and
every grasp of its top or its rim pushes it away (docs/grasp.md). Dragged over the table's edge
(`execution.slide.slide_to_edge`), its overhanging strip can be pinched: the thumb rises under it
just past the edge, and the index and middle fingertips come down on it, the three tips closing
towards each other across its thickness.

The hand's own pinch (`HandModel` fingertips over the command grid, docs/grasp.md): with the thumb
rotated to `THUMB_ROTATION_RAD` (its tip between the index's and the middle's), the index at
`REFERENCE_FINGER_RAD` and the thumb bend at `REFERENCE_THUMB_BEND_RAD` close along the line between
their tips (within about 20 degrees), which runs 37 degrees from the palm's normal towards the
wrist. The palm therefore faces down with its fingers pointing into the table, pitched
fingers-up so that the line is nearer the vertical (the object's normal), and turned about the
vertical, the wrist towards the arm's base (the arm reaches the table's long edges only so;
`EdgePinchSettings`). The pinch point lies a little past the edge (the thumb's tip clear of the
table's side) at mid-thickness of the object's column there, in the columns along the edge where
the object overhangs it by at least `MIN_OVERHANG_M`. The fingers then close onto the object (held
still, kinematics: `closing.close_fingers`, fine steps so that the thumb cannot step over a thin
strip); a candidate needs the thumb and the index or the middle on it. The ring and little fingers
close fully, out of the way.

Not validated on six axes: the protocol's scene has no table and no gravity, and in it the squeeze of
a 3 g wrapper turns it 16-60 degrees (every edge pinch of throw_away_trash seed 101 fails there),
while in physics, the wrapper resting on the table as the fingers close, the same pinch lifts it
and carries it into the bin (docs/grasp.md, "The edge pinch").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from zerodex.geometry.se3 import rotation_about
from zerodex.grasp.closing import ClosingSettings, close_fingers
from zerodex.grasp.errors import GraspError
from zerodex.grasp.grasp import Grasp
from zerodex.grasp.scene import GraspScene
from zerodex.grasp.template import _contacts

#: The thumb's rotation: its tip between the index's and the middle's (RH56 command order index 5).
THUMB_ROTATION_RAD = 1.308
#: The reference pinch (index and middle, thumb bend) whose tips' midpoint is placed on the object.
REFERENCE_FINGER_RAD = 0.6
REFERENCE_THUMB_BEND_RAD = 0.25
#: How far the object must overhang the edge (m) at a pinch column.
MIN_OVERHANG_M = 0.018
#: Columns along the edge tried, those that overhang it the most first, and the spacing of the
#: search for them (m).
COLUMNS = 3
COLUMN_STEP_M = 0.002
#: The open hand: index and middle at this command, ring and little as well, the thumb unbent.
PREGRASP_FINGER_RAD = 0.35
#: Closing steps over each DoF's range: a 4 mm strip must not fall between two steps.
CLOSING_STEPS = 48


@dataclass(frozen=True)
class EdgePinchSettings:
    """pitches_deg: the palm's pitches from palm-down, fingers up, in the order tried (25 held tuning
    seed 101's wrapper at 6 of 6 poses, 20 at 5; the arm reaches 25 along x = -0.30..0 m of the
    table's -y edge and 20 along -0.40..+0.05, 30 nowhere; docs/grasp.md); yaws_deg: turns about
    the vertical, the wrist towards the arm's base, in the order tried (at 50-65 the arm reaches the
    edge; 40 nowhere, 70 with the forearm on the table); inset_m: how far past the edge
    the pinch point lies (the thumb's tip clear of the table's side); squeeze_rad: past contact on
    every DoF that touched (a harder squeeze pushes the 3 g strip out along the fingertips, 0.25:
    never held; a softer one lets the drives reach their command, 0.05: the monitor's "no longer
    press"; docs/grasp.md); thumb_squeeze_rad: the thumb bend's, when it differs (None: the same)."""

    pitches_deg: tuple[float, ...] = (25.0, 20.0)
    yaws_deg: tuple[float, ...] = (60.0, 55.0, 65.0, 50.0)
    inset_m: float = 0.012
    squeeze_rad: float = 0.1
    thumb_squeeze_rad: float | None = None

    def __post_init__(self) -> None:
        if not self.pitches_deg or not all(0.0 <= p < 90.0 for p in self.pitches_deg):
            raise GraspError(f"edge pinch: pitches_deg must be pitches in [0, 90), got {self.pitches_deg}")
        if not 0.0 < self.inset_m < MIN_OVERHANG_M:
            raise GraspError(f"edge pinch: inset_m must lie in (0, {MIN_OVERHANG_M}), got {self.inset_m}")
        if not self.yaws_deg or not all(0.0 <= abs(y) < 90.0 for y in self.yaws_deg):
            raise GraspError(f"edge pinch: yaws_deg must be turns in (-90, 90), got {self.yaws_deg}")
        for name in ("squeeze_rad", "thumb_squeeze_rad"):
            value = getattr(self, name)
            if value is not None and not 0.0 <= value <= 0.5:
                raise GraspError(f"edge pinch: {name} must lie in [0, 0.5], got {value}")

    @property
    def closing(self) -> ClosingSettings:
        m = self.squeeze_rad
        t = m if self.thumb_squeeze_rad is None else self.thumb_squeeze_rad
        return ClosingSettings(coarse_steps=CLOSING_STEPS, squeeze_margin_rad=(m, m, m, m, t, 0.0))


@dataclass(frozen=True)
class EdgeOverhang:
    """Where a flat object overhangs one of the table's long edges: the edge's y (m), its side (-1:
    the edge at the table's least y, +1 its greatest) and how far the object's outermost point
    lies past it (m)."""

    edge_y_m: float
    side: float
    past_m: float


def edge_overhang(mesh_world: trimesh.Trimesh, table_mesh_world: trimesh.Trimesh) -> EdgeOverhang:
    """The long edge (along x) of the table top that the object overhangs the farther."""
    ty = np.asarray(table_mesh_world.vertices)[:, 1]
    low, high = float(ty.min()), float(ty.max())
    past_low, past_high = past_edge_m(mesh_world, low, -1.0), past_edge_m(mesh_world, high, 1.0)
    return EdgeOverhang(low, -1.0, past_low) if past_low >= past_high else EdgeOverhang(high, 1.0, past_high)


def past_edge_m(mesh_world: trimesh.Trimesh, edge_y_m: float, side: float) -> float:
    """How far the mesh's outermost point lies past the table edge at y = `edge_y_m` (m; negative:
    short of it); `side` < 0 for the edge at the table's least y, else its greatest."""
    y = np.asarray(mesh_world.vertices)[:, 1]
    return edge_y_m - float(y.min()) if side < 0 else float(y.max()) - edge_y_m


def edge_pinch_grasps(scene: GraspScene, T_world_obj: np.ndarray, edge: EdgeOverhang, base_xy: np.ndarray,
                      settings: EdgePinchSettings = EdgePinchSettings()) -> list[Grasp]:
    """Edge pinches of the scene's object (its estimate at `T_world_obj`) overhanging `edge`, the
    arm's base at `base_xy` (x, y), best first: the settings' pitches in order, for each the columns
    that overhang the most first, then the yaws in order. Empty when no column overhangs by
    `MIN_OVERHANG_M`."""
    inset_m = settings.inset_m
    T_world_obj = np.asarray(T_world_obj, dtype=np.float64)
    mesh = trimesh.util.concatenate(list(scene.object.hulls_obj))
    mesh.apply_transform(T_world_obj)
    columns = _pinch_columns(mesh, edge, inset_m)
    if not columns:
        return []
    hand = scene.hand
    q_ref = np.array([0.0, 0.0, REFERENCE_FINGER_RAD, REFERENCE_FINGER_RAD, REFERENCE_THUMB_BEND_RAD,
                      THUMB_ROTATION_RAD])
    tips = hand.fingertips_world(np.eye(4), q_ref)
    pinch_palm = 0.5 * (0.5 * (tips[2] + tips[3]) + tips[4])  # midway between index-middle and thumb
    inward = np.array([0.0, -edge.side, 0.0])
    down = np.array([0.0, 0.0, -1.0])
    q_pre = np.array([PREGRASP_FINGER_RAD] * 4 + [0.0, THUMB_ROTATION_RAD])
    T_obj_world = np.linalg.inv(T_world_obj)
    out: list[Grasp] = []
    tries = [(p, c, y) for p in settings.pitches_deg for c in columns for y in settings.yaws_deg]
    for rank, (pitch_deg, (x, _, z_mid), yaw) in enumerate(tries):
        p_world = np.array([x, edge.edge_y_m + edge.side * inset_m, z_mid])
        to_base = np.asarray(base_xy, dtype=np.float64)[:2] - p_world[:2]
        pitch = rotation_about(np.array([0.0, 1.0, 0.0]), np.radians(pitch_deg))
        R = _palm_rotation(inward, down, yaw, to_base) @ pitch
        T_world_palm = np.eye(4)
        T_world_palm[:3, :3], T_world_palm[:3, 3] = R, p_world - R @ pinch_palm
        T_obj_palm = T_obj_world @ T_world_palm
        closed = close_fingers(scene, T_obj_palm, q_pre, settings.closing)
        if "thumb" not in closed.touched or not {"index", "middle"} & set(closed.touched):
            continue
        scene.set_grasp(T_obj_palm, closed.q_grasp_rad)
        dist = {f: scene.finger_distance(f, distmax=0.01) for f in scene.finger_geoms}
        out.append(Grasp(scene.object.name, T_obj_palm, q_pre, closed.q_grasp_rad, closed.q_squeeze_rad,
                         tuple(_contacts(scene, dist)), "edge_pinch",
                         score=-float(rank),
                         label=f"edge_pinch x{x:+.3f} pitch{pitch_deg:.0f} yaw{yaw:.0f}"))
    return out


def _palm_rotation(inward: np.ndarray, down: np.ndarray, yaw_deg: float, to_base: np.ndarray) -> np.ndarray:
    """Palm down, fingers along `inward` turned by `yaw_deg` about the vertical the way that puts the
    wrist (the palm's -x) towards `to_base`."""
    best = None
    for sign in (1.0, -1.0):
        x_axis = rotation_about(np.array([0.0, 0.0, 1.0]), sign * np.radians(yaw_deg)) @ inward
        towards = float(-x_axis[:2] @ to_base)
        if best is None or towards > best[0]:
            best = (towards, x_axis)
    x_axis = best[1]
    return np.column_stack([x_axis, np.cross(down, x_axis), down])


def _pinch_columns(mesh_world: trimesh.Trimesh, edge: EdgeOverhang, inset_m: float) -> list[tuple[float, float, float]]:
    """(x, local overhang m, mid-thickness z at the pinch point) of the `COLUMNS` positions along
    the edge where the object overhangs it the most, at least `MIN_OVERHANG_M`."""
    V = np.asarray(mesh_world.vertices)
    top = float(V[:, 2].max())
    xs = np.linspace(V[:, 0].min() + 0.01, V[:, 0].max() - 0.01, 13)

    def column(x: float, y: float) -> tuple[float, float] | None:
        hits, _, _ = mesh_world.ray.intersects_location([[x, y, top + 0.05]], [[0.0, 0.0, -1.0]])
        return (float(hits[:, 2].max()), float(hits[:, 2].min())) if len(hits) >= 2 else None

    found = []
    for x in xs:
        over = 0.0
        for d in np.arange(0.0, 0.08, COLUMN_STEP_M):
            if column(float(x), edge.edge_y_m + edge.side * d) is None:
                break
            over = float(d)
        if over >= MIN_OVERHANG_M:
            at = column(float(x), edge.edge_y_m + edge.side * inset_m)
            if at is not None:
                found.append((float(x), over, 0.5 * (at[0] + at[1])))
    found.sort(key=lambda c: -c[1])
    return found[:COLUMNS]
