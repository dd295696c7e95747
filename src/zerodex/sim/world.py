"""Scene composition: floor, table, lights, robot, objects and cameras compiled into one MuJoCo model.

`build_world` assembles an `MjSpec` and compiles it; `World.settle` steps physics until every free
object is at rest and checks that nothing interpenetrates by more than 1 mm. The world frame has z
up, its origin on the floor under the table centre; the table top is at `TABLE_TOP_Z_M`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from zerodex.geometry.errors import GeometryError
from zerodex.geometry.rig import Rig
from zerodex.geometry.se3 import matrix_to_quat_wxyz, rigid_transform
from zerodex.sim.cameras import add_camera_to_spec
from zerodex.sim.errors import SimError

if TYPE_CHECKING:  # the object library is another module's; only its interface is used here
    from zerodex.sim.objects import ObjectModel

#: Height of the table top above the floor, metres.
TABLE_TOP_Z_M = 0.75
#: Half extents of the table top (x, y), metres; the table is centred on the world origin.
TABLE_HALF_SIZE_XY_M = (0.60, 0.45)
#: Thickness of the table top slab, metres (its top face at TABLE_TOP_Z_M; legs below it).
TABLE_THICKNESS_M = 0.04
#: Robot base on the table, at the back edge, facing +x.
ROBOT_BASE_POS_WORLD = (-0.40, 0.0, TABLE_TOP_Z_M)
#: Name prefix of every robot element in the scene.
ROBOT_PREFIX = "robot/"
#: Centre of the region where scenarios put objects (on the table top).
WORKSPACE_CENTER_WORLD = (0.05, 0.0, TABLE_TOP_Z_M)
#: Largest tolerated interpenetration after settling, metres.
MAX_PENETRATION_M = 1e-3
#: Contact time constant of the table and the objects (seconds; MuJoCo's default is 0.02).
CONTACT_TIMECONST_S = 0.005
#: Friction cone regularisation (MuJoCo `impratio`): 10 makes friction as hard as the normal
#: constraint, so a held object does not creep out of a grasp (docs/execution.md, measured).
IMPRATIO = 10.0
#: Contact dimension and friction (tangential, torsional, rolling) of the hand's collision geoms:
#: condim 6 gives fingertip contacts torsional and rolling friction, so a pinch resists the object
#: turning about the contact normal (MuJoCo uses the larger value of the two geoms in a contact).
HAND_CONDIM = 6
HAND_FRICTION = (1.0, 0.02, 0.0001)
#: Collision bits of the hand's geoms: they collide with everything else (the arm, objects, the
#: table: conaffinity 1) but not with each other (contype 2 & conaffinity 1 = 0), as in the grasp
#: scene; a finger stalled on the thumb would read as a held object to the hand's own sensing.
HAND_CONTYPE, HAND_CONAFFINITY = 2, 1
#: Cell size of the vertex clustering that simplifies the robot's visual-only meshes, metres.
VISUAL_MESH_CELL_M = 0.0025
#: Speeds under which an object counts as at rest.
REST_LINEAR_SPEED_M_S = 2e-3
REST_ANGULAR_SPEED_RAD_S = 2e-2

#: Geom groups the renderer draws, and the group collision-only duplicates are moved to.
DEFAULT_RENDERED_GROUPS = (0, 1, 2)
HIDDEN_GEOM_GROUP = 3

#: Label of pixels that show nothing (the background) in segmentation tables.
BACKGROUND_LABEL = ("background", "")


@dataclass(frozen=True)
class PlacedObject:
    """An object of the library and where its origin goes (world frame; quaternion w, x, y, z)."""

    obj: ObjectModel
    pos_world: tuple[float, float, float]
    quat_world_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    free: bool = True


@dataclass(frozen=True)
class SettleReport:
    """Outcome of `World.settle`: simulated time, final speeds, worst contact penetration."""

    sim_time_s: float
    steps: int
    at_rest: bool
    max_linear_speed_m_s: float
    max_angular_speed_rad_s: float
    max_penetration_m: float
    worst_contact: tuple[str, str] | None


@dataclass(eq=False)
class World:
    """A compiled scene. `labels[i]` is the (object, part) of segmentation label i (0 = background);
    `geom_label[g]` is the label of geom g. `object_body_ids` maps object name -> root body id."""

    model: mujoco.MjModel
    data: mujoco.MjData
    rig: Rig
    objects: dict[str, ObjectModel]
    object_body_ids: dict[str, int]
    labels: tuple[tuple[str, str], ...]
    geom_label: np.ndarray
    robot: Any = None
    _renderers: dict[tuple[int, int, bool, bool], Any] = field(default_factory=dict, repr=False)
    _part_geoms: dict[tuple[str, str], np.ndarray] = field(default_factory=dict, repr=False)

    # ----------------------------------------------------------------- poses
    def forward(self) -> None:
        mujoco.mj_forward(self.model, self.data)

    def T_world_obj(self, name: str) -> np.ndarray:
        """4x4 pose of object `name`'s frame in the world (current `data`, after forward)."""
        bid = self._body(name)
        T = np.eye(4)
        T[:3, :3] = self.data.xmat[bid].reshape(3, 3)
        T[:3, 3] = self.data.xpos[bid]
        return T

    def set_object_pose(self, name: str, T_world_obj: np.ndarray) -> None:
        """Teleport a free object (velocity zeroed) and recompute positions."""
        bid = self._body(name)
        jnt = self.model.body_jntadr[bid]
        if jnt < 0 or self.model.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_FREE:
            raise SimError(f"object '{name}' is not free: it cannot be moved")
        try:
            T = rigid_transform(T_world_obj, f"object '{name}': T_world_obj")
        except GeometryError as exc:
            raise SimError(str(exc)) from None
        qadr, vadr = self.model.jnt_qposadr[jnt], self.model.jnt_dofadr[jnt]
        quat = matrix_to_quat_wxyz(T[:3, :3])
        self.data.qpos[qadr : qadr + 3] = T[:3, 3]
        self.data.qpos[qadr + 3 : qadr + 7] = quat
        self.data.qvel[vadr : vadr + 6] = 0.0
        mujoco.mj_forward(self.model, self.data)

    # ----------------------------------------------------------------- physics
    def settle(self, max_time_s: float = 3.0, min_time_s: float = 0.3, check_every: int = 25) -> SettleReport:
        """Step until every free object is at rest (or `max_time_s`), then measure interpenetration."""
        steps = 0
        dt = float(self.model.opt.timestep)
        max_steps = round(max_time_s / dt)
        min_steps = round(min_time_s / dt)
        lin = ang = float("inf")
        at_rest = False
        self._hold_robot()
        while steps < max_steps:
            mujoco.mj_step(self.model, self.data, nstep=check_every)
            steps += check_every
            lin, ang = self._max_free_speeds()
            if steps >= min_steps and lin < REST_LINEAR_SPEED_M_S and ang < REST_ANGULAR_SPEED_RAD_S:
                at_rest = True
                break
        mujoco.mj_forward(self.model, self.data)
        pen, worst = self.max_penetration()
        return SettleReport(steps * dt, steps, at_rest, lin, ang, pen, worst)

    def max_penetration(self) -> tuple[float, tuple[str, str] | None]:
        """Deepest interpenetration among current contacts (metres, >= 0) and the two geoms' names."""
        worst, pair = 0.0, None
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            depth = -float(c.dist)
            if depth > worst:
                worst = depth
                pair = (self._geom_name(c.geom1), self._geom_name(c.geom2))
        return worst, pair

    def object_speeds(self, name: str) -> tuple[float, float]:
        """(linear m/s, angular rad/s) of a free object."""
        bid = self._body(name)
        jnt = self.model.body_jntadr[bid]
        if jnt < 0 or self.model.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_FREE:
            return 0.0, 0.0
        v = self.data.qvel[self.model.jnt_dofadr[jnt] : self.model.jnt_dofadr[jnt] + 6]
        return float(np.linalg.norm(v[:3])), float(np.linalg.norm(v[3:]))

    # ----------------------------------------------------------------- rendering
    def renderer(self, width: int | None = None, height: int | None = None, shadows: bool = False, reflections: bool = False):
        """A cached `Renderer` for this model at W x H (default: the rig's first camera's size)."""
        from zerodex.sim.render import Renderer

        w = int(width or self.rig.cameras[0].width)
        h = int(height or self.rig.cameras[0].height)
        key = (w, h, bool(shadows), bool(reflections))
        if key not in self._renderers:
            self._renderers[key] = Renderer(self.model, w, h, shadows=shadows, reflections=reflections)
        return self._renderers[key]

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()

    def part_geom_ids(self, obj: str, part: str) -> np.ndarray:
        """Geom ids of the pieces of `part` of object `obj` (pieces that carry it as an extra part too)."""
        key = (obj, part)
        cache = self._part_geoms
        if key not in cache:
            model_obj = self.objects.get(obj)
            if model_obj is None:
                raise SimError(f"no object named '{obj}' in the world (objects: {', '.join(self.objects)})")
            ids = []
            for i in model_obj.piece_indices(part):
                name = f"{obj}/{model_obj.pieces[i].part}/{i}"
                gid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, name)
                if gid < 0:
                    raise SimError(f"object '{obj}': geom '{name}' of part '{part}' is missing from the model")
                ids.append(gid)
            cache[key] = np.array(ids, dtype=np.int32)
        return cache[key]

    def label_of(self, obj: str, part: str) -> int:
        """Segmentation label id of (object, part); SimError if there is none."""
        try:
            return self.labels.index((obj, part))
        except ValueError:
            raise SimError(f"no segmentation label for object '{obj}' part '{part}'") from None

    # ----------------------------------------------------------------- private
    def _body(self, name: str) -> int:
        try:
            return self.object_body_ids[name]
        except KeyError:
            raise SimError(f"no object named '{name}' in the world (objects: {', '.join(self.objects)})") from None

    def _geom_name(self, gid: int) -> str:
        return mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_GEOM, gid) or f"geom#{gid}"

    def _max_free_speeds(self) -> tuple[float, float]:
        lin = ang = 0.0
        for name in self.object_body_ids:
            l, a = self.object_speeds(name)
            lin, ang = max(lin, l), max(ang, a)
        return lin, ang

    def _hold_robot(self) -> None:
        """Servo targets at the robot's current configuration, so that settling does not move it."""
        if self.robot is not None:
            self.robot.set_arm_targets(self.robot.arm_qpos())


def build_world(
    objects: Sequence[PlacedObject],
    rig: Rig,
    include_robot: bool = True,
    timestep_s: float = 0.002,
) -> World:
    """Compose floor, table, lights, the robot (optional), `objects` and `rig`'s cameras; compile."""
    spec = mujoco.MjSpec()
    spec.modelname = "zerodex_tabletop"
    spec.compiler.degree = False
    spec.option.timestep = timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = IMPRATIO
    _set_visual(spec, rig)
    _add_room(spec)
    robot_binding = None
    if include_robot:
        robot_binding = _add_robot(spec)
        _simplify_visual_meshes(spec, ROBOT_PREFIX, VISUAL_MESH_CELL_M)
    names = [p.obj.name for p in objects]
    if len(set(names)) != len(names):
        raise SimError(f"object names must be unique in a scene, got {names}")
    from zerodex.sim.objects import add_object_to_spec

    body_names: dict[str, str] = {}
    for placed in objects:
        body = add_object_to_spec(
            spec.worldbody, placed.obj, np.asarray(placed.pos_world, float), np.asarray(placed.quat_world_wxyz, float), free=placed.free
        )
        body_names[placed.obj.name] = body.name
    for cam in rig:
        add_camera_to_spec(spec, cam)
    try:
        model = spec.compile()
    except Exception as exc:  # MuJoCo's compiler reports a bad spec with a plain ValueError
        raise SimError(f"scene does not compile: {exc}") from None
    _hide_duplicate_collision_geoms(model)
    _stiffen_object_contacts(model, list(body_names))
    _set_hand_friction(model)
    data = mujoco.MjData(model)
    robot = robot_binding(model, data) if robot_binding is not None else None
    mujoco.mj_forward(model, data)
    object_body_ids = {n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, b) for n, b in body_names.items()}
    labels, geom_label = _label_geoms(model, list(body_names))
    return World(
        model=model,
        data=data,
        rig=rig,
        objects={p.obj.name: p.obj for p in objects},
        object_body_ids=object_body_ids,
        labels=labels,
        geom_label=geom_label,
        robot=robot,
    )


# ---------------------------------------------------------------------------- private
def _set_visual(spec: mujoco.MjSpec, rig: Rig) -> None:
    vis = spec.visual
    vis.global_.offwidth = max(max(c.width for c in rig), 640)
    vis.global_.offheight = max(max(c.height for c in rig), 480)
    vis.quality.shadowsize = 2048
    vis.quality.offsamples = 0  # no multisampling: crisp segmentation edges, faster on llvmpipe
    vis.headlight.ambient = [0.35, 0.35, 0.35]
    vis.headlight.diffuse = [0.35, 0.35, 0.35]
    vis.headlight.specular = [0.05, 0.05, 0.05]
    vis.map.znear = 0.01
    vis.map.zfar = 50.0
    spec.stat.extent = 2.0
    spec.stat.center = list(WORKSPACE_CENTER_WORLD)


def _add_room(spec: mujoco.MjSpec) -> None:
    floor_tex = spec.add_texture()
    floor_tex.name = "floor_tex"
    floor_tex.type = mujoco.mjtTexture.mjTEXTURE_2D
    floor_tex.builtin = mujoco.mjtBuiltin.mjBUILTIN_CHECKER
    floor_tex.rgb1 = [0.36, 0.34, 0.31]
    floor_tex.rgb2 = [0.30, 0.28, 0.26]
    floor_tex.width = 256
    floor_tex.height = 256
    floor_mat = spec.add_material()
    floor_mat.name = "floor_mat"
    floor_mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "floor_tex"
    floor_mat.texrepeat = [8, 8]
    floor_mat.reflectance = 0.05
    wood_tex = spec.add_texture()
    wood_tex.name = "table_tex"
    wood_tex.type = mujoco.mjtTexture.mjTEXTURE_2D
    wood_tex.builtin = mujoco.mjtBuiltin.mjBUILTIN_FLAT
    wood_tex.rgb1 = [0.62, 0.47, 0.33]
    wood_tex.rgb2 = [0.55, 0.41, 0.28]
    wood_tex.mark = mujoco.mjtMark.mjMARK_RANDOM
    wood_tex.random = 0.08
    wood_tex.markrgb = [0.50, 0.37, 0.25]
    wood_tex.width = 512
    wood_tex.height = 512
    table_mat = spec.add_material()
    table_mat.name = "table_mat"
    table_mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "table_tex"
    table_mat.texrepeat = [2, 2]
    table_mat.reflectance = 0.1
    wb = spec.worldbody
    floor = wb.add_geom()
    floor.name = "floor"
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [4.0, 4.0, 0.1]
    floor.material = "floor_mat"
    hx, hy = TABLE_HALF_SIZE_XY_M
    top = wb.add_geom()
    top.name = "table/top"
    top.type = mujoco.mjtGeom.mjGEOM_BOX
    top.size = [hx, hy, TABLE_THICKNESS_M / 2]
    top.pos = [0.0, 0.0, TABLE_TOP_Z_M - TABLE_THICKNESS_M / 2]
    top.material = "table_mat"
    top.friction = [0.8, 0.005, 0.0001]
    leg_h = TABLE_TOP_Z_M - TABLE_THICKNESS_M
    for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        leg = wb.add_geom()
        leg.name = f"table/leg/{i}"
        leg.type = mujoco.mjtGeom.mjGEOM_BOX
        leg.size = [0.025, 0.025, leg_h / 2]
        leg.pos = [sx * (hx - 0.05), sy * (hy - 0.05), leg_h / 2]
        leg.rgba = [0.35, 0.26, 0.18, 1.0]
    for i, (pos, size) in enumerate(
        (([2.2, 0.0, 1.5], [0.02, 3.0, 1.5]), ([-2.2, 0.0, 1.5], [0.02, 3.0, 1.5]),
         ([0.0, 3.0, 1.5], [2.2, 0.02, 1.5]), ([0.0, -3.0, 1.5], [2.2, 0.02, 1.5]))
    ):
        wall = wb.add_geom()
        wall.name = f"room/wall/{i}"
        wall.type = mujoco.mjtGeom.mjGEOM_BOX
        wall.size = size
        wall.pos = pos
        wall.rgba = [0.78, 0.77, 0.74, 1.0]
        wall.contype = 0
        wall.conaffinity = 0
    key = wb.add_light()
    key.name = "key_light"
    key.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    key.pos = [0.6, 0.4, 3.0]
    key.dir = _unit([-0.25, -0.15, -1.0])
    key.diffuse = [0.55, 0.55, 0.52]
    key.specular = [0.15, 0.15, 0.15]
    key.ambient = [0.05, 0.05, 0.05]
    key.castshadow = True
    fill = wb.add_light()
    fill.name = "fill_light"
    fill.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    fill.pos = [-1.0, -1.0, 2.5]
    fill.dir = _unit([0.5, 0.4, -0.8])
    fill.diffuse = [0.25, 0.25, 0.27]
    fill.specular = [0.0, 0.0, 0.0]
    fill.castshadow = False


def _add_robot(spec: mujoco.MjSpec):
    """Attach the xArm7 + Inspire hand at `ROBOT_BASE_POS_WORLD`; returns (model, data) -> Robot at home."""
    from zerodex.sim.robot import add_robot

    T_world_base = np.eye(4)
    T_world_base[:3, 3] = ROBOT_BASE_POS_WORLD
    handle = add_robot(spec, T_world_base, prefix=ROBOT_PREFIX)

    def bind(model: mujoco.MjModel, data: mujoco.MjData):
        robot = handle.bind(model, data)
        robot.reset_home()
        return robot

    return bind


def _simplify_visual_meshes(spec: mujoco.MjSpec, prefix: str, cell_m: float) -> None:
    """Simplify the meshes of visual-only robot geoms (no contacts, no mass) by vertex clustering.

    The Inspire hand's visual meshes carry about 110k triangles, which cost llvmpipe about as much as
    the rest of the scene together, for a hand that covers a few thousand pixels. Clustering the
    vertices on a `cell_m` grid (2.5 mm: about one pixel at 1 m with the default cameras) keeps its
    look and cuts that cost by ten. Collision meshes and everything physical are left untouched.
    """
    for geom in spec.geoms:
        if not geom.name.startswith(prefix) or geom.type != mujoco.mjtGeom.mjGEOM_MESH:
            continue
        if geom.contype != 0 or geom.conaffinity != 0 or not (geom.mass == 0.0 or geom.density == 0.0):
            continue
        mesh = spec.mesh(geom.meshname)
        if mesh is None or not mesh.file:
            continue
        verts, faces = _clustered_mesh(mesh.file, tuple(float(x) for x in mesh.scale), cell_m)
        mesh.file = ""
        mesh.scale = [1.0, 1.0, 1.0]
        mesh.uservert = verts.reshape(-1).tolist()
        mesh.userface = faces.reshape(-1).tolist()


_CLUSTERED_MESHES: dict[tuple[str, tuple[float, ...], float], tuple[np.ndarray, np.ndarray]] = {}


def _clustered_mesh(path: str, scale: tuple[float, ...], cell_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) vertices and (F, 3) faces of the mesh file, scaled and simplified by vertex clustering."""
    key = (path, scale, cell_m)
    if key not in _CLUSTERED_MESHES:
        import trimesh

        loaded = trimesh.load(path, force="mesh", process=False)
        v = np.asarray(loaded.vertices, dtype=np.float64) * np.asarray(scale)
        f = np.asarray(loaded.faces, dtype=np.int64)
        cells = np.floor((v - v.min(axis=0)) / cell_m).astype(np.int64)
        _, cluster, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
        cluster = cluster.reshape(-1)
        centres = np.zeros((counts.size, 3))
        np.add.at(centres, cluster, v)
        centres /= counts[:, None]
        g = cluster[f]
        keep = (g[:, 0] != g[:, 1]) & (g[:, 1] != g[:, 2]) & (g[:, 0] != g[:, 2])
        g = g[keep]
        _, first = np.unique(np.sort(g, axis=1), axis=0, return_index=True)
        g = g[np.sort(first)]
        used = np.unique(g)
        remap = np.full(counts.size, -1, dtype=np.int64)
        remap[used] = np.arange(used.size)
        _CLUSTERED_MESHES[key] = (centres[used], remap[g])
    return _CLUSTERED_MESHES[key]


def _hide_duplicate_collision_geoms(model: mujoco.MjModel) -> None:
    """Move robot collision geoms that duplicate a visual mesh ('<...>_col' beside '<...>_vis') to
    geom group 3, which is not rendered: drawing both doubles the triangles and the colours clash."""
    names = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "": g for g in range(model.ngeom)}
    for name, g in names.items():
        duplicate = name.startswith(ROBOT_PREFIX) and name.endswith("_col") and name[:-4] + "_vis" in names
        if duplicate and model.geom_group[g] in DEFAULT_RENDERED_GROUPS:
            model.geom_group[g] = HIDDEN_GEOM_GROUP


def _stiffen_object_contacts(model: mujoco.MjModel, object_names: list[str]) -> None:
    """Contact time constant `CONTACT_TIMECONST_S` for the table and every library object's geoms.

    MuJoCo's default (0.02 s) lets a falling millimetre-sized piece of debris sink several
    millimetres into what it lands on, through a dustpan's 4 mm floor; 0.005 s (2.5 time steps
    of 2 ms, the stable minimum is 2) keeps resting penetration and impacts well under 1 mm.
    Robot geoms keep their own parameters (MuJoCo mixes the two sides of a contact).
    """
    objects = set(object_names)
    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        head = name.partition("/")[0]
        if head in objects or head == "table":
            model.geom_solref[g] = [CONTACT_TIMECONST_S, 1.0]


def _set_hand_friction(model: mujoco.MjModel) -> None:
    """`HAND_CONDIM`, `HAND_FRICTION` and the collision bits on every colliding geom of the robot's hand."""
    from zerodex.robot.mounting import HAND_PREFIX

    head = ROBOT_PREFIX + HAND_PREFIX
    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        if name.startswith(head) and (model.geom_contype[g] or model.geom_conaffinity[g]):
            model.geom_condim[g] = HAND_CONDIM
            model.geom_friction[g] = HAND_FRICTION
            model.geom_contype[g] = HAND_CONTYPE
            model.geom_conaffinity[g] = HAND_CONAFFINITY


def _label_geoms(model: mujoco.MjModel, object_names: list[str]) -> tuple[tuple[tuple[str, str], ...], np.ndarray]:
    """Label table (object, part) and per-geom label ids from the geom names.

    Object geoms are named '<object>/<part>/<i>'; robot geoms start with 'robot/'; table geoms
    with 'table/'; anything else (the floor) is its own object with part ''.
    """
    labels: list[tuple[str, str]] = [BACKGROUND_LABEL]
    index: dict[tuple[str, str], int] = {BACKGROUND_LABEL: 0}
    geom_label = np.zeros(model.ngeom, dtype=np.int32)
    objects = set(object_names)
    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        head, _, rest = name.partition("/")
        if head in objects and rest:
            label = (head, rest.split("/")[0])
        elif name.startswith("robot/") or _body_name(model, g).startswith("robot/"):
            label = ("robot", "hand" if "hand" in _body_name(model, g).lower() else "arm")
        elif head == "table":
            label = ("table", "top" if rest == "top" else "leg")
        elif head == "room":
            label = ("room", "wall")
        else:
            label = (name or f"geom#{g}", "")
        if label not in index:
            index[label] = len(labels)
            labels.append(label)
        geom_label[g] = index[label]
    return tuple(labels), geom_label


def _body_name(model: mujoco.MjModel, gid: int) -> str:
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, int(model.geom_bodyid[gid])) or ""


def _unit(v: list[float]) -> list[float]:
    a = np.asarray(v, dtype=np.float64)
    return (a / np.linalg.norm(a)).tolist()
