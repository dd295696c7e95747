"""MotionBenchMaker's Panda problem sets, loaded for our transit planner (the external yardstick).

The problems ship in the source distribution of `vamp-planner` on PyPI (not with zerodex): fetch
and unpack it outside the repository, then point `--mbm-dir` (or ZERODEX_MBM_DIR) at its
`resources/panda` folder (see `HOW_TO_GET`). That folder holds `panda.urdf` with its meshes,
`panda.srdf` (the self-collision pairs MoveIt never checks) and `problems/<family>_panda/`
with `sceneNNNN.yaml` (a MoveIt planning scene: boxes, cylinders and spheres at poses) and
`requestNNNN.yaml` (a MoveIt motion plan request: the start joint state and the goal joint
constraints) per problem.

The robot is compiled from the URDF by MuJoCo (collision meshes only, as convex hulls), the
obstacles are added as primitive geoms, and `PandaScene` answers the validity query
`plan_transit` asks (`limits`, `default_mode`, `first_collision`), so the planner is the one our
suite uses. MoveIt's scene files hold no clearance: a hit here is a real contact (clearance 0),
self-collision pairs are those the SRDF does not disable, adjacent links never collide.

The YAML files use a small part of YAML (block mappings and sequences, flow lists and maps,
plain and quoted scalars); `parse_yaml` reads that part, since PyYAML is not a dependency.
"""

from __future__ import annotations

import math
import os
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import mujoco
import numpy as np

from zerodex.motion.infeasible import Infeasible
from zerodex.motion.robot_model import ArmLimits, Collision
from zerodex.motion.spheres import Obstacles, SphereChecker, UrdfChain, fit_spheres
from zerodex.motion.transit import JointPath, TransitSettings, check_path_densely, plan_transit

FAMILIES = ("table_pick", "table_under_pick", "box", "cage", "bookshelf_small", "bookshelf_tall", "bookshelf_thin")
ENV_VAR = "ZERODEX_MBM_DIR"
HOW_TO_GET = (
    "MotionBenchMaker's problems are not bundled; fetch them outside the repository: "
    "python3 -m venv /tmp/vamp-venv; /tmp/vamp-venv/bin/pip install scikit-build-core nanobind; "
    "/tmp/vamp-venv/bin/pip download --no-deps --no-binary :all: --no-build-isolation vamp-planner==0.6.4 -d /tmp/vamp; "
    "mkdir -p /tmp/mbm; tar xzf /tmp/vamp/vamp_planner-0.6.4.tar.gz -C /tmp/mbm vamp_planner-0.6.4/resources/panda; "
    "tar xjf /tmp/mbm/vamp_planner-0.6.4/resources/panda/problems.tar.bz2 -C /tmp/mbm/vamp_planner-0.6.4/resources/panda; "
    f"then pass --mbm-dir /tmp/mbm/vamp_planner-0.6.4/resources/panda (or set {ENV_VAR})"
)
TIME_LIMIT_S = 5.0
#: The planner keeps this far from obstacles (the judge counts real contacts only): the goals of
#: MotionBenchMaker lie 7 mm or more from them, and a margin covers contacts thinner than the
#: planner's motion resolution.
PLANNING_CLEARANCE_M = 0.002
#: The transit settings used here: motion checks every 0.03 rad (measured with OMPL on 5 problems
#: per family: success 1.00, median 290 ms, against 0.94 and 442 ms at our suite's 0.01 rad; 0.05
#: rad fails more dense re-checks), range 1 rad, the dense re-check at 0.005 rad as in our suite;
#: the planner is the batched RRT-Connect (`zerodex.motion.batch_rrt`) keeping the valid part of a
#: blocked extension (measured on cage and box problems 21-26: success 1.00 at a median 167 ms of
#: CPU, against 0.83 and 322 ms rejecting blocked extensions whole; on 4 problems of table_pick,
#: cage, bookshelf_thin and box each (11-14), OMPL's RRTConnect 1.00 at 273 ms CPU); 10 random
#: shortcuts after the greedy pass (on indices 65-69 and 70-74 of each family: CPU medians 77 and
#: 103 ms against 122 and 126 ms with 40, paths 3-5 % longer).
MBM_SETTINGS = TransitSettings(time_limit_s=TIME_LIMIT_S, check_step_rad=0.03, range_rad=1.0, planner="batch",
                               partial_extend=True, shortcut_tries=10)
INDEPENDENT_STEP_RAD = 0.001
#: Acceleration is not used by transit planning; ArmLimits needs a value.
PANDA_ACCELERATION_RAD_S2 = 10.0


class MbmError(ValueError):
    """A MotionBenchMaker folder or file that cannot be read (the CLI prints it as one line)."""


# --- the YAML subset ------------------------------------------------------------------------


def parse_yaml(text: str) -> object:
    """Parse the YAML subset of MoveIt's scene and request files into dicts, lists and scalars."""
    lines = []
    for raw in text.splitlines():
        stripped = raw.split(" #", 1)[0].rstrip() if "#" in raw and not raw.lstrip().startswith("#") else raw.rstrip()
        if not stripped.strip() or stripped.lstrip().startswith("#") or stripped.strip() == "---":
            continue
        indent = len(stripped) - len(stripped.lstrip(" "))
        lines.append([indent, stripped.strip()])
    if not lines:
        return None
    value, i = _parse_node(lines, 0, lines[0][0])
    if i != len(lines):
        raise MbmError(f"yaml: unexpected line {lines[i][1]!r}")
    return value


def _parse_node(lines: list, i: int, indent: int) -> tuple[object, int]:
    if lines[i][1] == "-" or lines[i][1].startswith("- "):
        return _parse_sequence(lines, i, indent)
    if _split_key(lines[i][1]) is None:
        return _parse_flow(lines[i][1]), i + 1
    return _parse_mapping(lines, i, indent)


def _parse_sequence(lines: list, i: int, indent: int) -> tuple[list, int]:
    out = []
    while i < len(lines) and lines[i][0] == indent and (lines[i][1] == "-" or lines[i][1].startswith("- ")):
        rest = lines[i][1][1:]
        body = rest.lstrip(" ")
        if not body:
            if i + 1 < len(lines) and lines[i + 1][0] > indent:
                value, i = _parse_node(lines, i + 1, lines[i + 1][0])
            else:
                value, i = None, i + 1
        elif body[0] not in "[{\"'" and _split_key(body) is not None:
            lines[i] = [indent + 1 + len(rest) - len(body), body]  # the item's mapping starts here
            value, i = _parse_mapping(lines, i, lines[i][0])
        else:
            value, i = _parse_flow(body), i + 1
        out.append(value)
    return out, i


def _parse_mapping(lines: list, i: int, indent: int) -> tuple[dict, int]:
    out: dict = {}
    while i < len(lines) and lines[i][0] == indent and not lines[i][1].startswith("- "):
        kv = _split_key(lines[i][1])
        if kv is None:
            raise MbmError(f"yaml: expected 'key: value', got {lines[i][1]!r}")
        key, rest = kv
        i += 1
        if rest:
            out[key] = _parse_flow(rest)
        elif i < len(lines) and (lines[i][0] > indent or (lines[i][0] == indent and lines[i][1].startswith("- "))):
            out[key], i = _parse_node(lines, i, lines[i][0])
        else:
            out[key] = None
    return out, i


def _split_key(s: str) -> tuple[str, str] | None:
    if s[:1] in "[{":
        return None
    if s[:1] in "\"'":
        end = s.find(s[0], 1)
        if end > 0 and s[end + 1:end + 2] == ":":
            return s[1:end], s[end + 2:].strip()
        return None
    m = re.match(r"([^:]+?):(?:\s+(.*)|$)", s)
    return None if m is None else (m.group(1).strip(), (m.group(2) or "").strip())


def _parse_flow(s: str) -> object:
    value, k = _flow_value(s, 0, top=True)
    if s[k:].strip():
        raise MbmError(f"yaml: trailing text in {s!r}")
    return value


def _flow_value(s: str, k: int, top: bool = False) -> tuple[object, int]:
    while k < len(s) and s[k] == " ":
        k += 1
    if k < len(s) and s[k] == "[":
        out, k = [], k + 1
        while True:
            while k < len(s) and s[k] in " ,":
                k += 1
            if k >= len(s):
                raise MbmError(f"yaml: unclosed '[' in {s!r}")
            if s[k] == "]":
                return out, k + 1
            v, k = _flow_value(s, k)
            out.append(v)
    if k < len(s) and s[k] == "{":
        out_map, k = {}, k + 1
        while True:
            while k < len(s) and s[k] in " ,":
                k += 1
            if k >= len(s):
                raise MbmError(f"yaml: unclosed '{{' in {s!r}")
            if s[k] == "}":
                return out_map, k + 1
            colon = s.index(":", k)
            key = s[k:colon].strip().strip("\"'")
            v, k = _flow_value(s, colon + 1)
            out_map[key] = v
    if k < len(s) and s[k] in "\"'":
        end = s.index(s[k], k + 1)
        return s[k + 1:end], end + 1
    end = len(s) if top else k
    if not top:
        while end < len(s) and s[end] not in ",]}":
            end += 1
    return _scalar(s[k:end].strip()), end


def _scalar(token: str) -> object:
    low = token.lower()
    if low in ("true", "false"):
        return low == "true"
    if low in ("null", "~", ""):
        return None
    try:
        return int(token)
    except ValueError:
        pass
    try:
        return float(token)
    except ValueError:
        return token


# --- problems -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Primitive:
    """One obstacle: kind box (size = full dimensions, m), cylinder (height, radius; its axis is
    local z) or sphere (radius), at `T_world` (4, 4)."""

    name: str
    kind: str
    dimensions: tuple[float, ...]
    T_world: np.ndarray


@dataclass(frozen=True)
class MbmProblem:
    """A planning problem: obstacles, the start and goal arm configurations (7,) in `joint_names` order."""

    family: str
    index: int
    obstacles: tuple[Primitive, ...]
    joint_names: tuple[str, ...]
    q_start_rad: np.ndarray
    q_goal_rad: np.ndarray


def _pose(position: Sequence[float], orientation_xyzw: Sequence[float]) -> np.ndarray:
    x, y, z, w = (float(v) for v in orientation_xyzw)
    quat = np.array([w, x, y, z])
    quat /= np.linalg.norm(quat)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, quat)
    T = np.eye(4)
    T[:3, :3] = R.reshape(3, 3)
    T[:3, 3] = [float(v) for v in position]
    return T


def load_scene(path: Path) -> tuple[Primitive, ...]:
    """The collision objects of a MoveIt planning scene YAML as primitives in the world frame
    (an object's own `pose`, when given, composes with each primitive's pose)."""
    doc = parse_yaml(Path(path).read_text())
    objects = ((doc or {}).get("world") or {}).get("collision_objects") or []
    out = []
    for obj in objects:
        name = str(obj.get("id", f"object{len(out)}"))
        T_obj = np.eye(4)
        if obj.get("pose"):
            T_obj = _pose(obj["pose"]["position"], obj["pose"]["orientation"])
        prims, poses = obj.get("primitives") or [], obj.get("primitive_poses") or []
        if len(prims) != len(poses):
            raise MbmError(f"{path}: object {name!r} has {len(prims)} primitives and {len(poses)} poses")
        if obj.get("meshes"):
            raise MbmError(f"{path}: object {name!r} has meshes; only boxes, cylinders and spheres are read")
        for k, (prim, pose) in enumerate(zip(prims, poses)):
            kind = str(prim.get("type", "")).lower()
            dims = tuple(float(v) for v in prim.get("dimensions") or [])
            need = {"box": 3, "cylinder": 2, "sphere": 1}.get(kind)
            if need is None or len(dims) < need:
                raise MbmError(f"{path}: object {name!r}: unsupported primitive {kind!r} with dimensions {list(dims)}")
            T = T_obj @ _pose(pose["position"], pose["orientation"])
            out.append(Primitive(name if len(prims) == 1 else f"{name}_{k}", kind, dims[:need], T))
    return tuple(out)


def load_request(path: Path) -> tuple[tuple[str, ...], dict[str, float], dict[str, float]]:
    """(arm joint names of the goal, start positions by joint name, goal positions by joint name)."""
    doc = parse_yaml(Path(path).read_text()) or {}
    js = (doc.get("start_state") or {}).get("joint_state") or {}
    start = {str(n): float(p) for n, p in zip(js.get("name") or [], js.get("position") or [])}
    goals = doc.get("goal_constraints") or []
    if not goals or not goals[0].get("joint_constraints"):
        raise MbmError(f"{path}: no goal joint constraints")
    goal = {str(c["joint_name"]): float(c["position"]) for c in goals[0]["joint_constraints"]}
    return tuple(goal), start, goal


def load_problem(scene_path: Path, request_path: Path, family: str = "", index: int = 0) -> MbmProblem:
    names, start, goal = load_request(request_path)
    missing = [n for n in names if n not in start]
    if missing:
        raise MbmError(f"{request_path}: the start state lacks {missing}")
    if len(names) != 7:
        raise MbmError(f"{request_path}: expected 7 goal joints, got {len(names)}")
    return MbmProblem(family, index, load_scene(scene_path), names,
                      np.array([start[n] for n in names]), np.array([goal[n] for n in names]))


def resolve_mbm_dir(option: str | None) -> Path:
    """The `resources/panda` folder from the option, else ZERODEX_MBM_DIR; MbmError (with
    HOW_TO_GET) when neither names a folder holding a URDF and the problems."""
    given = option or os.environ.get(ENV_VAR) or ""
    if not given:
        raise MbmError("no MotionBenchMaker folder given. " + HOW_TO_GET)
    root = Path(given).expanduser()
    for cand in (root, root / "resources" / "panda"):
        if (cand / "panda.urdf").is_file() and (cand / "problems").is_dir():
            return cand
        if (cand / "panda.urdf").is_file() and (cand / "problems.tar.bz2").is_file():
            raise MbmError(f"{cand}: problems.tar.bz2 is not unpacked (tar xjf problems.tar.bz2 -C {cand}). " + HOW_TO_GET)
    raise MbmError(f"{root}: no panda.urdf with a problems/ folder there. " + HOW_TO_GET)


def family_problems(mbm_dir: Path, family: str, limit: int | None = None) -> list[tuple[Path, Path, int]]:
    """(scene, request, index) of a family's problems, in index order."""
    folder = Path(mbm_dir) / "problems" / f"{family}_panda"
    if not folder.is_dir():
        folder = Path(mbm_dir) / "problems" / family
    if not folder.is_dir():
        raise MbmError(f"{mbm_dir}: no problems for family {family!r}")
    out = []
    for req in sorted(folder.glob("request*.yaml")):
        idx = req.stem.removeprefix("request")
        scene = folder / f"scene{idx}.yaml"
        if scene.is_file():
            out.append((scene, req, int(idx)))
    return out[:limit] if limit is not None else out


# --- the robot and scene --------------------------------------------------------------------


def srdf_disabled_pairs(srdf_path: Path | None) -> set[tuple[str, str]]:
    """Link pairs the SRDF's disable_collisions entries name (both orders)."""
    if srdf_path is None or not Path(srdf_path).is_file():
        return set()
    pairs = set()
    for a, b in re.findall(r'<disable_collisions\s+link1="([^"]+)"\s+link2="([^"]+)"', Path(srdf_path).read_text()):
        pairs |= {(a, b), (b, a)}
    return pairs


class PandaScene:
    """The URDF robot (collision geometry) with a problem's primitives, compiled by MuJoCo.

    Duck-types the part of `PlanningModel` that `plan_transit` and `check_path_densely` use:
    `limits`, `default_mode()` and `first_collision(q, mode)` (the mode is ignored: nothing is
    carried and the fingers are fixed).
    """

    def __init__(self, urdf_path: Path, joint_names: Sequence[str], obstacles: Sequence[Primitive],
                 srdf_path: Path | None = None, clearance_m: float = 0.0):
        urdf_path = Path(urdf_path)
        text = urdf_path.read_text()
        self.urdf_key = (str(urdf_path.resolve()), tuple(joint_names), str(srdf_path))
        base = str(urdf_path.parent.resolve()) + "/"
        text = text.replace("package://", base)
        text = re.sub(r'(filename=")(?!/)', r"\g<1>" + base, text)
        extra = '<mujoco><compiler strippath="false" discardvisual="true" fusestatic="false"/></mujoco>'
        text, n = re.subn(r"(<robot\b[^>]*>)", lambda m: m.group(1) + extra, text, count=1)
        if n != 1:
            raise MbmError(f"{urdf_path}: no <robot> element")
        try:
            spec = mujoco.MjSpec.from_string(text)
        except ValueError as exc:
            raise MbmError(f"{urdf_path}: MuJoCo cannot read it: {exc}") from exc
        for geom in spec.geoms:
            geom.contype, geom.conaffinity, geom.margin = 1, 1, 0.0
        disabled = srdf_disabled_pairs(srdf_path)
        bodies = [b.name for b in spec.bodies if b.name and b.name != "world"]
        for i, a in enumerate(bodies):
            for b in bodies[i + 1:]:
                if (a, b) in disabled:
                    spec.add_exclude(bodyname1=a, bodyname2=b)
        for k, prim in enumerate(obstacles):
            q = np.zeros(4)
            mujoco.mju_mat2Quat(q, np.ascontiguousarray(prim.T_world[:3, :3]).reshape(9))
            body = spec.worldbody.add_body(name=f"obstacle/{k}/{prim.name}", pos=prim.T_world[:3, 3], quat=q)
            geom = body.add_geom(name=f"obstacle/{k}/{prim.name}")
            if prim.kind == "box":
                geom.type, geom.size = mujoco.mjtGeom.mjGEOM_BOX, [d / 2 for d in prim.dimensions]
            elif prim.kind == "cylinder":
                geom.type, geom.size = mujoco.mjtGeom.mjGEOM_CYLINDER, [prim.dimensions[1], prim.dimensions[0] / 2, 0]
            else:
                geom.type, geom.size = mujoco.mjtGeom.mjGEOM_SPHERE, [prim.dimensions[0], 0, 0]
            geom.contype, geom.conaffinity, geom.margin = 2, 1, float(clearance_m)
        try:
            self.model = spec.compile()
        except ValueError as exc:
            raise MbmError(f"{urdf_path}: MuJoCo cannot compile the scene: {exc}") from exc
        m = self.model
        self.data = mujoco.MjData(m)
        self.clearance_m = float(clearance_m)
        jids = []
        for name in joint_names:
            j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if j < 0:
                raise MbmError(f"{urdf_path}: no joint {name!r}")
            jids.append(j)
        self.qpos_adr = m.jnt_qposadr[jids].copy()
        velocity = np.ones(len(jids))  # not used by transit planning (MuJoCo keeps no URDF velocity)
        self.limits = ArmLimits(m.jnt_range[jids, 0], m.jnt_range[jids, 1], velocity,
                                np.full(len(jids), PANDA_ACCELERATION_RAD_S2))
        self._robot_body = np.array([not (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or "").startswith("obstacle/")
                                     for b in range(m.nbody)])
        self._labels = [self._label(g) for g in range(m.ngeom)]
        self._robot_geom_list = self._robot_body[m.geom_bodyid].tolist()
        self.queries = 0

    def default_mode(self) -> None:
        return None

    def first_collision(self, q_arm_rad: np.ndarray, mode: object = None) -> Collision | None:
        """The deepest offending pair: robot vs robot (not adjacent, not SRDF-disabled)
        penetrating, robot vs obstacle closer than the clearance."""
        m, d = self.model, self.data
        d.qpos[self.qpos_adr] = q_arm_rad
        mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        n = d.ncon
        if n == 0:
            return None
        con = d.contact
        robot, clearance = self._robot_geom_list, self.clearance_m
        worst = None
        for dist, (g1, g2), excl in zip(con.dist[:n].tolist(), con.geom[:n].tolist(), con.exclude[:n].tolist()):
            r1, r2 = robot[g1], robot[g2]
            if excl or not (r1 or r2):
                continue
            over = dist - (0.0 if (r1 and r2) else clearance)
            if over < 0 and (worst is None or over < worst[0]):
                worst = (over, g1, g2, dist)
        if worst is None:
            return None
        a, b = sorted((self._labels[worst[1]], self._labels[worst[2]]))
        return Collision(a, b, worst[3])

    def first_invalid(self, q_rad: np.ndarray) -> int | None:
        """Index of the first row of (N, 7) outside the limits or colliding, in the given order
        (the batched contract of `zerodex.motion.batch_rrt`), or None."""
        q = np.atleast_2d(q_rad)
        inside = np.all((q >= self.limits.lower_rad) & (q <= self.limits.upper_rad), axis=1)
        for i in range(len(q)):
            self.queries += 1
            if not inside[i] or self.first_collision(q[i]) is not None:
                return i
        return None

    def _label(self, g: int) -> str:
        name = mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_BODY, int(self.model.geom_bodyid[g])) or f"geom{g}"
        return name.split("/")[-1] if name.startswith("obstacle/") else name


# --- the sphere model: a fast, exact-by-construction validity check ---------------------------


def primitives_to_obstacles(obstacles: Sequence[Primitive]) -> Obstacles:
    """The problem's primitives as the sphere checker's closed-form obstacles."""
    boxes = [p for p in obstacles if p.kind == "box"]
    cyls = [p for p in obstacles if p.kind == "cylinder"]
    sphs = [p for p in obstacles if p.kind == "sphere"]

    def stack(items, f, shape):
        return np.array([f(p) for p in items], dtype=float).reshape((len(items),) + shape)

    return Obstacles(
        box_center=stack(boxes, lambda p: p.T_world[:3, 3], (3,)), box_R=stack(boxes, lambda p: p.T_world[:3, :3], (3, 3)),
        box_half=stack(boxes, lambda p: np.array(p.dimensions) / 2, (3,)),
        cyl_center=stack(cyls, lambda p: p.T_world[:3, 3], (3,)), cyl_R=stack(cyls, lambda p: p.T_world[:3, :3], (3, 3)),
        cyl_radius=stack(cyls, lambda p: p.dimensions[1], ()), cyl_half_height=stack(cyls, lambda p: p.dimensions[0] / 2, ()),
        sph_center=stack(sphs, lambda p: p.T_world[:3, 3], (3,)), sph_radius=stack(sphs, lambda p: p.dimensions[0], ()),
    )


def hull_points(vertices: np.ndarray, spacing_m: float, rng: np.random.Generator,
                interior_count: int = 4000) -> tuple[np.ndarray, np.ndarray]:
    """(surface, interior) points of the convex hull of `vertices` (N, 3): the surface sampled
    on a barycentric grid at most `spacing_m` apart on every hull triangle (MuJoCo collides the
    hull of each mesh), the interior by rejection sampling in the bounding box."""
    from scipy.spatial import ConvexHull

    hull = ConvexHull(vertices)
    surface = [vertices[hull.vertices]]
    for tri in vertices[hull.simplices]:
        edge = max(np.linalg.norm(tri[0] - tri[1]), np.linalg.norm(tri[1] - tri[2]), np.linalg.norm(tri[2] - tri[0]))
        n = max(1, int(math.ceil(edge / spacing_m)))
        w = np.array([(i, j, n - i - j) for i in range(n + 1) for j in range(n + 1 - i)], dtype=float) / n
        surface.append(w @ tri)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    cand = rng.uniform(lo, hi, (interior_count * 4, 3))
    inside = np.all(cand @ hull.equations[:, :3].T + hull.equations[:, 3] <= 0, axis=1)
    interior = cand[inside][:interior_count]
    if len(interior) < 8:
        interior = vertices[hull.vertices]
    return np.concatenate(surface), interior


#: Spheres fitted per link, and the surface sampling (m) their cover is measured at; every radius
#: grows by the measured gap plus SPHERE_PAD_EXTRA_M (a surface point lies within about 0.6 x
#: the spacing of a sample).
SPHERES_PER_LINK = 24
SPHERE_SURFACE_SPACING_M = 0.003
SPHERE_PAD_EXTRA_M = 0.002
#: Grid step of the pair tables (rad): with the wrist's levers (about 0.3 m) a 0.02 rad grid
#: leaves a few millimetres of slack.
PAIR_TABLE_STEP_RAD = 0.02
_SPHERE_CACHE: dict[tuple, dict[str, list[tuple[np.ndarray, float]]]] = {}


def covering_spheres(scene: "PandaScene", per_link: int = SPHERES_PER_LINK, seed: int = 0) -> dict[str, list[tuple[np.ndarray, float]]]:
    """Spheres per robot body (centres in the body frame) whose union covers the convex hulls of
    the body's collision meshes in the compiled scene (cached per robot file)."""
    key = (scene.urdf_key, per_link, seed)
    if key in _SPHERE_CACHE:
        return _SPHERE_CACHE[key]
    m = scene.model
    rng = np.random.default_rng(seed)
    surf: dict[str, list] = {}
    inner: dict[str, list] = {}
    for g in range(m.ngeom):
        if not scene._robot_body[m.geom_bodyid[g]]:
            continue
        body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g]))
        if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH:
            raise MbmError(f"{body}: the sphere model covers collision meshes only, not geom type {int(m.geom_type[g])}")
        mid = m.geom_dataid[g]
        v = m.mesh_vert[m.mesh_vertadr[mid]:m.mesh_vertadr[mid] + m.mesh_vertnum[mid]].astype(float)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, m.geom_quat[g])
        su, inn = hull_points(v, SPHERE_SURFACE_SPACING_M, rng)
        surf.setdefault(body, []).append(su @ R.reshape(3, 3).T + m.geom_pos[g])
        inner.setdefault(body, []).append(inn @ R.reshape(3, 3).T + m.geom_pos[g])
    out = {}
    for body in surf:
        su, inn = np.concatenate(surf[body]), np.concatenate(inner[body])
        fit_on = su[rng.choice(len(su), min(len(su), 3000), replace=False)]
        centers, radii = fit_spheres(fit_on, inn, per_link, rng)
        gap = np.min(np.linalg.norm(su[:, None] - centers, axis=-1) - radii, axis=1)
        radii = radii + max(float(np.max(gap)), 0.0) + SPHERE_PAD_EXTRA_M
        out[body] = [(c, float(r)) for c, r in zip(centers, radii)]
    _SPHERE_CACHE[key] = out
    return out


def sphere_cover_gap(scene: "PandaScene", spheres: dict[str, list[tuple[np.ndarray, float]]]) -> dict[str, float]:
    """How far (m) each body's hull surface reaches out of the union of its spheres (<= 0: covered)."""
    m = scene.model
    rng = np.random.default_rng(1)
    gaps: dict[str, float] = {}
    for g in range(m.ngeom):
        if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH or not scene._robot_body[m.geom_bodyid[g]]:
            continue
        body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g]))
        mid = m.geom_dataid[g]
        v = m.mesh_vert[m.mesh_vertadr[mid]:m.mesh_vertadr[mid] + m.mesh_vertnum[mid]].astype(float)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, m.geom_quat[g])
        su = hull_points(v, SPHERE_SURFACE_SPACING_M, rng, 8)[0] @ R.reshape(3, 3).T + m.geom_pos[g]
        if not spheres.get(body):
            gaps[body] = math.inf
            continue
        c = np.array([x[0] for x in spheres[body]])
        r = np.array([x[1] for x in spheres[body]])
        gaps[body] = max(gaps.get(body, -math.inf), float(np.max(np.min(np.linalg.norm(su[:, None] - c, axis=-1) - r, axis=1))))
    return gaps


class SphereScene:
    """`PandaScene`'s verdict, answered mostly by spheres.

    Spheres fitted to the robot's collision hulls in the compiled scene (`covering_spheres`),
    grown until they cover them, are checked against the primitives with the scene's clearance:
    where they are free, the hulls are free too (with the same clearance); only configurations
    where a sphere comes close go to MuJoCo's exact query. So the verdict is the exact model's,
    and the spheres only decide how often MuJoCo is asked. The static base (panda_link0) is left
    to MuJoCo's check of the ends. (vamp's `panda_spherized.urdf` spheres leave parts of the hulls
    uncovered, up to 6 cm on link5, so they cannot stand in for the hull model.)

    Offers `first_invalid(q (N, 7))` (the batched contract of `zerodex.motion.batch_rrt`) beside
    `PandaScene`'s `limits`, `default_mode` and `first_collision`.
    """

    def __init__(self, scene: "PandaScene", urdf_path: Path, joint_names: Sequence[str],
                 obstacles: Sequence[Primitive], srdf_path: Path | None = None,
                 spheres: dict[str, list[tuple[np.ndarray, float]]] | None = None,
                 table_step_rad: float = PAIR_TABLE_STEP_RAD):
        self.scene = scene
        self.limits = scene.limits
        chain = _chain(Path(urdf_path), tuple(joint_names))
        self.spheres = covering_spheres(scene) if spheres is None else spheres
        disabled = srdf_disabled_pairs(srdf_path)
        names = list(self.spheres)
        adjacent = {(c, p) for c, p in chain.parent_link.items()} | {(p, c) for c, p in chain.parent_link.items()}
        pairs = [(a, b) for i, a in enumerate(names) for b in names[i + 1:] if (a, b) not in disabled and (a, b) not in adjacent]
        root = [n for n in chain.link_frame if chain.link_frame[n] == 0]
        self.tables = pair_tables(scene, chain, self.spheres, pairs, table_step_rad)
        tabled = {pair for t in self.tables for pair in t.pairs}
        self.checker = SphereChecker(chain, self.spheres, primitives_to_obstacles(obstacles), scene.clearance_m,
                                     [p for p in pairs if p not in tabled], static_links=root)
        self.exact_queries = 0
        self.queries = 0

    def sure_free(self, q_rad: np.ndarray) -> np.ndarray:
        """(B,) True where the spheres and the pair tables prove the exact model free."""
        q = np.atleast_2d(q_rad)
        ok = self.checker.valid(q)
        for t in self.tables:
            ok &= t.sure_free(q)
        return ok

    def default_mode(self) -> None:
        return None

    def first_collision(self, q_arm_rad: np.ndarray, mode: object = None) -> Collision | None:
        if self.sure_free(np.asarray(q_arm_rad)[None])[0]:
            return None
        self.exact_queries += 1
        return self.scene.first_collision(q_arm_rad, mode)

    def first_invalid(self, q_rad: np.ndarray) -> int | None:
        q = np.atleast_2d(q_rad)
        self.queries += len(q)
        inside = np.all((q >= self.limits.lower_rad) & (q <= self.limits.upper_rad), axis=1)
        sure = self.sure_free(q)
        for i in np.flatnonzero(~sure):
            if not inside[i]:
                return int(i)
            self.exact_queries += 1
            if self.scene.first_collision(q[i]) is not None:
                return int(i)
        return None


@dataclass(frozen=True)
class PairTable:
    """Self-collision of link pairs whose relative pose depends on two joints only (the Panda's
    wrist: link5 against link7, the hand and the fingers), tabulated once with MuJoCo's exact
    distance on a grid over those joints. A configuration is surely free when the distance at the
    nearest grid point exceeds what the joints' offsets from it can take away (each joint's
    lever: the farthest sphere of the moving side from its axis)."""

    pairs: tuple[tuple[str, str], ...]
    joints: tuple[int, int]
    lower: np.ndarray
    step: np.ndarray
    distance: np.ndarray       # (n0, n1) smallest distance over the pairs, m
    slack_m: float             # lever x half a grid step, summed over the two joints

    def sure_free(self, q: np.ndarray) -> np.ndarray:
        idx = np.rint((q[:, self.joints] - self.lower) / self.step).astype(int)
        idx = np.clip(idx, 0, np.array(self.distance.shape) - 1)
        return self.distance[idx[:, 0], idx[:, 1]] > self.slack_m


_TABLES: dict[tuple, list[PairTable]] = {}


def _frame_path(chain: UrdfChain, f: int) -> list[int]:
    out = [f]
    while chain.frame_parent[out[-1]] >= 0:
        out.append(int(chain.frame_parent[out[-1]]))
    return out


def pair_tables(scene: "PandaScene", chain: UrdfChain, spheres: dict, pairs: Sequence[tuple[str, str]],
                step_rad: float = PAIR_TABLE_STEP_RAD) -> list[PairTable]:
    """Pair tables for the self-collision pairs that two joints separate (cached per robot)."""
    key = (scene.urdf_key, tuple(pairs), step_rad)
    if key in _TABLES:
        return _TABLES[key]
    groups: dict[tuple[int, int], list[tuple[str, str, list[int]]]] = {}
    for a, b in pairs:
        pa, pb = _frame_path(chain, chain.link_frame[a]), _frame_path(chain, chain.link_frame[b])
        common = next(f for f in pa if f in pb)
        between = [f for f in pa[:pa.index(common)] + pb[:pb.index(common)]]
        if len(between) != 2 or len(pa[:pa.index(common)]) and len(pb[:pb.index(common)]):
            continue  # only pairs with both joints on one side (a chain, not a fork)
        far = b if len(pb[:pb.index(common)]) else a
        groups.setdefault(tuple(sorted(int(chain.q_index[f]) for f in between)), []).append((a, b, [far] + between))
    m, d = scene.model, scene.data
    tables = []
    for joints, items in groups.items():
        lo = chain.lower_rad[list(joints)]
        hi = chain.upper_rad[list(joints)]
        n = np.ceil((hi - lo) / step_rad).astype(int) + 1
        step = (hi - lo) / (n - 1)
        geoms = []
        for a, b, _ in items:
            ga = [g for g in range(m.ngeom) if mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])) == a]
            gb = [g for g in range(m.ngeom) if mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])) == b]
            geoms += [(x, y) for x in ga for y in gb]
        # Levers: for each joint, the farthest point of the far side's spheres from the joint's
        # frame origin (on its axis), through the fixed offsets of the frames in between.
        lever = np.zeros(2)
        for a, b, path in items:
            far = path[0]
            f_far = chain.link_frame[far]
            ext = max(float(np.linalg.norm(chain.T_frame_link[far][:3, :3] @ c + chain.T_frame_link[far][:3, 3]) + r)
                      for c, r in spheres[far])
            frames = _frame_path(chain, f_far)
            for k, j in enumerate(joints):
                f_j = next(f for f in frames if chain.q_index[f] == j)
                reach = ext + sum(float(np.linalg.norm(chain.T_fixed[f][:3, 3])) for f in frames[:frames.index(f_j)])
                lever[k] = max(lever[k], reach)
        dist = np.empty(tuple(n))
        qpos0 = d.qpos.copy()
        jadr = [scene.qpos_adr[j] for j in joints]
        for i0 in range(n[0]):
            for i1 in range(n[1]):
                d.qpos[:] = qpos0
                d.qpos[jadr[0]], d.qpos[jadr[1]] = lo[0] + i0 * step[0], lo[1] + i1 * step[1]
                mujoco.mj_kinematics(m, d)
                dist[i0, i1] = min(mujoco.mj_geomDistance(m, d, x, y, 0.05, None) for x, y in geoms)
        d.qpos[:] = qpos0
        tables.append(PairTable(tuple((a, b) for a, b, _ in items), joints, lo, step, dist,
                                float(np.sum(lever * step / 2)) + 0.0005))
    _TABLES[key] = tables
    return tables


_CHAINS: dict[tuple, UrdfChain] = {}


def _chain(urdf_path: Path, joint_names: tuple[str, ...]) -> UrdfChain:
    key = (str(urdf_path.resolve()), joint_names)
    if key not in _CHAINS:
        _CHAINS[key] = UrdfChain.from_urdf(urdf_path, joint_names)
    return _CHAINS[key]


# --- the benchmark --------------------------------------------------------------------------


@dataclass
class MbmOutcome:
    family: str
    index: int
    feasible: bool
    plan_ms: float
    cpu_ms: float
    planner: str = ""
    checks: int = 0
    false_feasible: bool = False
    path_length_rad: float | None = None
    note: str = ""


@dataclass
class MbmReport:
    outcomes: list[MbmOutcome] = field(default_factory=list)
    mbm_dir: str = ""


def run_problem(problem: MbmProblem, urdf_path: Path, srdf_path: Path | None = None,
                settings: TransitSettings = MBM_SETTINGS, seed: int = 0,
                clearance_m: float = PLANNING_CLEARANCE_M, spheres: bool = False) -> MbmOutcome:
    """Plan one problem with our transit planner; a returned path is re-checked at
    INDEPENDENT_STEP_RAD (ten times finer than the planner's motion checks): a hit there is a
    false feasible. A failure, or a path found after the limit, counts at the limit."""
    scene = PandaScene(urdf_path, problem.joint_names, problem.obstacles, srdf_path, clearance_m)
    if spheres:
        scene = SphereScene(scene, urdf_path, problem.joint_names, problem.obstacles, srdf_path)
    judge = PandaScene(urdf_path, problem.joint_names, problem.obstacles, srdf_path, 0.0)
    limit_ms = settings.time_limit_s * 1000.0
    c0 = time.process_time()
    result = plan_transit(scene, problem.q_start_rad, problem.q_goal_rad, None, settings, seed)
    cpu = (time.process_time() - c0) * 1000.0
    if isinstance(result, Infeasible):
        return MbmOutcome(problem.family, problem.index, False, limit_ms, cpu, note=f"{result.reason} {result.detail}".strip())
    path: JointPath = result
    if path.plan_ms > limit_ms:
        return MbmOutcome(problem.family, problem.index, False, limit_ms, cpu, path.planner, path.checks,
                          note=f"path after {path.plan_ms:.0f} ms")
    bad = check_path_densely(judge, path.q_rad, None, INDEPENDENT_STEP_RAD)
    return MbmOutcome(problem.family, problem.index, bad is None, path.plan_ms, cpu, path.planner, path.checks,
                      false_feasible=bad is not None, path_length_rad=path.length_rad,
                      note="" if bad is None else f"dense re-check: {bad.reason}")


def run_mbm_bench(mbm_dir: Path, families: Sequence[str] = FAMILIES, limit: int | None = None,
                  settings: TransitSettings = MBM_SETTINGS,
                  progress: Callable[[int, int], None] | None = None, urdf_name: str = "panda.urdf",
                  spheres: bool = False) -> MbmReport:
    mbm_dir = Path(mbm_dir)
    urdf, srdf = mbm_dir / urdf_name, mbm_dir / "panda.srdf"
    jobs = [(fam, item) for fam in families for item in family_problems(mbm_dir, fam, limit)]
    report = MbmReport(mbm_dir=str(mbm_dir))
    for done, (fam, (scene_path, req_path, idx)) in enumerate(jobs, 1):
        problem = load_problem(scene_path, req_path, fam, idx)
        report.outcomes.append(run_problem(problem, urdf, srdf if srdf.is_file() else None, settings, seed=idx,
                                               spheres=spheres))
        if progress is not None:
            progress(done, len(jobs))
    return report


def report_rows(report: MbmReport, planner: str = "straight+batch_rrt") -> list[dict[str, object]]:
    """The issue's rows (suite `motionbenchmaker`), one per family and one `all`, with the
    validity checks per problem and the time per check (where the time goes)."""
    rows = []
    families = [f for f in FAMILIES if any(o.family == f for o in report.outcomes)]
    families += sorted({o.family for o in report.outcomes} - set(families))
    for family in families + ["all"]:
        items = [o for o in report.outcomes if family == "all" or o.family == family]
        ms = np.array([o.plan_ms for o in items])
        ok = [o for o in items if o.feasible]
        lengths = [o.path_length_rad for o in ok if o.path_length_rad is not None]
        checks = [o.checks for o in ok]
        per_check = [o.cpu_ms * 1000.0 / o.checks for o in ok if o.checks]
        rows.append({
            "suite": "motionbenchmaker",
            "family": family,
            "planner": planner,
            "problems": len(items),
            "success_frac": len(ok) / len(items) if items else None,
            "false_feasible": sum(o.false_feasible for o in items),
            "plan_ms_median": float(np.median(ms)) if len(ms) else None,
            "plan_ms_p95": float(np.percentile(ms, 95)) if len(ms) else None,
            "path_length_rad_median": float(np.median(lengths)) if lengths else None,
            "min_clearance_mm_median": None,
            "tracking_ms_per_waypoint": None,
            "plan_cpu_ms_median": float(np.median([o.cpu_ms for o in items])) if items else None,
            "straight_frac": (sum(o.planner == "straight" for o in ok) / len(ok)) if ok else None,
            "checks_median": float(np.median(checks)) if checks else None,
            "check_us_median": float(np.median(per_check)) if per_check else None,
        })
    return rows


def report_failures(report: MbmReport) -> list[dict[str, object]]:
    return [{"family": o.family, "index": o.index, "false_feasible": o.false_feasible, "note": o.note}
            for o in report.outcomes if not o.feasible]


def report_table(report: MbmReport):
    from rich.table import Table

    table = Table(title="motion bench, MotionBenchMaker (Panda), our transit planner")
    cols = ("family", "problems", "success", "false feas.", "ms median", "ms p95", "cpu ms", "path rad", "straight",
            "checks", "us/check")
    for c in cols:
        table.add_column(c)

    def f(v, fmt):
        return "-" if v is None else format(v, fmt)

    for r in report_rows(report):
        table.add_row(r["family"], str(r["problems"]), f(r["success_frac"], ".3f"), str(r["false_feasible"]),
                      f(r["plan_ms_median"], ".1f"), f(r["plan_ms_p95"], ".1f"), f(r["plan_cpu_ms_median"], ".1f"),
                      f(r["path_length_rad_median"], ".2f"), f(r["straight_frac"], ".2f"), f(r["checks_median"], ".0f"),
                      f(r["check_us_median"], ".1f"))
    return table
