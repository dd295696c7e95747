"""A simulated scene of a scenario: `make_scene(name, seed)` draws the objects and their placement,
composes and settles the world, and gives rendering, ground truth, captures and success checks.

    scene = make_scene("throw_away_trash", seed=3)
    views = scene.render()            # camera -> SimView (rgb, depth_m, labels)
    truth = scene.ground_truth()      # poses, part centres, meshes, visible fractions, targets
    capture = scene.capture()         # the same files a real rig writes (zerodex.capture)
    scene.evaluate()["success"]

The same (scenario, seed, n_cameras, image size) gives the same objects, placement, settled state
and images on the same machine.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from zerodex.capture import Capture
from zerodex.geometry.rig import Rig
from zerodex.geometry.se3 import transform_points
from zerodex.sim.cameras import DEFAULT_HEIGHT, DEFAULT_WIDTH, default_rig
from zerodex.sim.errors import SimError
from zerodex.sim.ground_truth import (
    DISTRACTOR_GROUP,
    GroundTruth,
    PoseHistory,
    PoseRecorder,
    ViewTruth,
    evaluate_success,
    expand_names,
    object_truths,
    view_truth,
)
from zerodex.sim.objects.model import SlideHold
from zerodex.sim.objects.pieces import quat_wxyz_about_z
from zerodex.sim.scenarios import Scenario, get_scenario
from zerodex.sim.scenarios.spec import ObjectEntry
from zerodex.sim.world import (
    MAX_PENETRATION_M,
    ROBOT_BASE_POS_WORLD,
    TABLE_HALF_SIZE_XY_M,
    TABLE_TOP_Z_M,
    PlacedObject,
    SettleReport,
    World,
    build_world,
)

#: Clearance between the footprints of two objects placed on the table, metres.
PLACEMENT_GAP_M = 0.015
#: Keep-out half size around the robot base (square, metres) and the margin to the table edge.
ROBOT_KEEPOUT_HALF_M = 0.13
TABLE_EDGE_MARGIN_M = 0.03
#: Height objects are dropped from above their resting height before settling.
DROP_HEIGHT_M = 0.002
#: Attempts at a placement per object, and at a whole layout that settles cleanly.
PLACEMENT_TRIES = 300
LAYOUT_TRIES = 6


@dataclass(frozen=True, eq=False)
class SimView:
    """One camera's render. rgb (H, W, 3) uint8; depth_m (H, W) float32 (0 = no hit);
    labels (H, W) int32 index into `SimScene.labels` ((object, part); 0 background), or None;
    shadows / reflections: whether they were rendered (a capture records them, so it can be rebuilt)."""

    camera: str
    rgb: np.ndarray
    depth_m: np.ndarray | None
    labels: np.ndarray | None
    geom_ids: np.ndarray | None
    shadows: bool = False
    reflections: bool = False


@dataclass(frozen=True)
class LayoutObject:
    """One drawn object: its entry group, category and where it was put (world, metres/radians)."""

    name: str
    group: str
    category: str
    x_m: float
    y_m: float
    yaw_rad: float


class SimScene:
    """A settled scene of one scenario and seed. Use `make_scene` to build one.

    Attributes: scenario, seed, world (model, data, robot), rig, instances (entry group -> object
    names), layout (LayoutObject per object), settle_report.
    """

    def __init__(
        self,
        scenario: Scenario,
        seed: int,
        world: World,
        instances: dict[str, list[str]],
        layout: tuple[LayoutObject, ...],
        settle_report: SettleReport,
    ) -> None:
        self.scenario = scenario
        self.seed = int(seed)
        self.world = world
        self.instances = instances
        self.layout = layout
        self.settle_report = settle_report
        self._groups = {name: group for group, names in instances.items() for name in names}
        self._initial_qpos = world.data.qpos.copy()
        self._initial_ctrl = world.data.ctrl.copy()

    # ----------------------------------------------------------------- properties
    @property
    def name(self) -> str:
        return self.scenario.name

    @property
    def rig(self) -> Rig:
        return self.world.rig

    @property
    def model(self) -> mujoco.MjModel:
        return self.world.model

    @property
    def data(self) -> mujoco.MjData:
        return self.world.data

    @property
    def robot(self):
        """The bound `zerodex.sim.robot.Robot` (None in a scene built without the robot)."""
        return self.world.robot

    @property
    def instruction(self) -> str:
        return self.scenario.instruction

    @property
    def labels(self) -> tuple[tuple[str, str], ...]:
        """Segmentation label table: id -> (object, part); 0 is the background."""
        return self.world.labels

    @property
    def roles(self) -> dict[str, tuple[str, ...]]:
        """Role -> object names (a group role expands to all its instances)."""
        return {role: tuple(expand_names([g], self.instances)) for role, g in self.scenario.spec.roles.items()}

    # ----------------------------------------------------------------- state
    def reset(self) -> None:
        """Back to the settled initial state (positions, zero velocities, servo targets)."""
        d = self.world.data
        mujoco.mj_resetData(self.world.model, d)
        d.qpos[:] = self._initial_qpos
        d.ctrl[:] = self._initial_ctrl
        mujoco.mj_forward(self.world.model, d)

    def step(self, n: int = 1) -> None:
        """Advance physics by `n` time steps (controls as set on `data` / the robot)."""
        mujoco.mj_step(self.world.model, self.world.data, nstep=int(n))

    # ----------------------------------------------------------------- outputs
    def render(
        self,
        cameras: list[str] | None = None,
        depth: bool = True,
        segmentation: bool = True,
        shadows: bool = False,
        reflections: bool = False,
    ) -> dict[str, SimView]:
        """Render the rig's cameras (all by default) at the rig's image size."""
        names = list(cameras) if cameras is not None else list(self.rig.names)
        mujoco.mj_forward(self.world.model, self.world.data)
        lut = np.concatenate([[0], self.world.geom_label]).astype(np.int32)
        out = {}
        for name in names:
            cam = self.rig[name]  # each camera at its own size (one cached renderer per size)
            renderer = self.world.renderer(cam.width, cam.height, shadows=shadows, reflections=reflections)
            v = renderer.render(self.world.data, name, rgb=True, depth=depth, segmentation=segmentation)
            labels = lut[v.geom_ids + 1] if v.geom_ids is not None else None
            out[name] = SimView(name, v.rgb, v.depth_m, labels, v.geom_ids, bool(shadows), bool(reflections))
        return out

    def ground_truth(self, views: dict[str, SimView] | None = None) -> GroundTruth:
        """Poses, part centres, meshes, visible fractions (from `views`' segmentation, rendered if
        not given), roles and evaluation targets at the current state."""
        if views is None or any(v.geom_ids is None for v in views.values()):
            views = self.render(depth=False, segmentation=True)
        objects = object_truths(self.world, self._groups)
        view_truths: dict[str, ViewTruth] = {
            name: view_truth(self.world, self.rig[name], v.geom_ids) for name, v in views.items()
        }
        return GroundTruth(
            scenario=self.name,
            seed=self.seed,
            instruction=self.instruction,
            objects=objects,
            roles=self.roles,
            targets_world=self.targets_world(objects),
            labels=self.labels,
            views=view_truths,
        )

    def targets_world(self, objects=None) -> dict[str, np.ndarray]:
        """Evaluation targets: target name -> (3,) world point (mean of the named parts' centres)."""
        objects = objects or object_truths(self.world, self._groups)
        out = {}
        for tname, t in self.scenario.spec.targets.items():
            names = expand_names(t.objects, self.instances)
            out[tname] = np.mean([objects[n].part_centers_world[t.part] for n in names], axis=0)
        return out

    def evaluate(self, history: PoseHistory | None = None) -> dict[str, Any]:
        """Success check of the scenario (`evaluate_success`): the state conditions on the current
        state, the history conditions on `history` (unmet without one).
        {'success': bool, 'conditions': [...], 'scenario': name}."""
        result = evaluate_success(self.scenario.spec, self.world, history, self.instances)
        result["scenario"] = self.name
        return result

    def success(self, history: PoseHistory | None = None) -> bool:
        """Whether the scenario's success conditions hold now (`evaluate(history)['success']`)."""
        return bool(self.evaluate(history)["success"])

    def arrange_solved(self, settle_s: float = 1.0) -> PoseHistory | None:
        """Teleport objects into a state that meets every success condition (an oracle for tests and
        demos, not a policy): items dropped into their container or onto their support, spread
        along it; a pourer held tilted over its receiver (not settled: it would fall); a held
        object pushed down its slide by the depth asked plus 5 mm. History conditions (food tossed
        out of a wok and back) are met by physics: the items get an upward speed in their
        container's frame, fly and land, and the poses of that flight are returned as the
        `PoseHistory` to evaluate with (None when no condition needs one)."""
        hold: list[str] = []
        tossed: list[tuple[list[str], str, Any]] = []
        for cond in self.scenario.spec.success:
            names = expand_names(cond.objects, self.instances)
            container = expand_names([cond.region_of], self.instances)[0] if cond.region_of else None
            if cond.kind == "pouring":
                _arrange_pouring(self.world, names[0], container, cond)
                hold.append(names[0])
            elif cond.kind == "moved_down":
                for n in names:
                    _push_down_slide(self.world, n, cond.min_depth_m + 0.005)
            elif cond.kind == "left_and_returned":
                tossed.append((names, container, cond))
            else:
                _arrange_in_region(self.world, names, container, cond.part, cond.point_part)
        if not hold:
            self.world.settle(max_time_s=settle_s, min_time_s=min(settle_s, 0.5))
        history = None
        for names, container, cond in tossed:
            history = _toss_straight_up(self.world, names, container, cond)
        mujoco.mj_forward(self.world.model, self.world.data)
        return history

    def capture(self, views: dict[str, SimView] | None = None, depth: bool = True) -> Capture:
        """The scene as a `Capture`: rig, images, depth, instruction, and scene.json ground truth."""
        if views is None:
            views = self.render(depth=depth, segmentation=True)
        truth = self.ground_truth(views)
        scene_doc = {
            "format": "zerodex-sim-scene",
            "version": 1,
            "n_cameras": len(self.rig),
            "shadows": any(v.shadows for v in views.values()),
            "reflections": any(v.reflections for v in views.values()),
            "settle": dataclasses.asdict(self.settle_report),
            "layout": [dataclasses.asdict(o) for o in self.layout],
            **truth.to_dict(),
            "evaluation": self.evaluate(),
        }
        return Capture(
            rig=self.rig,
            images={n: v.rgb for n, v in views.items()},
            depth={n: v.depth_m for n, v in views.items() if v.depth_m is not None} if depth else {},
            instruction=self.instruction,
            scene=_jsonable(scene_doc),
            source=f"<sim {self.name} seed {self.seed}>",
        )

    def close(self) -> None:
        self.world.close()


def make_scene(
    scenario: str,
    seed: int,
    n_cameras: int = 5,
    width: int = DEFAULT_WIDTH,
    height: int = DEFAULT_HEIGHT,
    include_robot: bool = True,
    rig: Rig | None = None,
) -> SimScene:
    """Draw, compose and settle scenario `scenario` with `seed`; SimError when it cannot settle.

    The default rig has `n_cameras` (1 to 6) cameras at `width` x `height`; pass `rig` to use
    another (its cameras must be MuJoCo-renderable: square pixels, centred principal point).
    """
    scn = get_scenario(scenario)
    rig = rig if rig is not None else default_rig(n_cameras=n_cameras, width=width, height=height)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), _stable_hash(scn.name)]))
    last_error = ""
    for _ in range(LAYOUT_TRIES):
        try:
            placed, instances, layout = _sample_layout(scn, rng)
        except _NoFreeSpot as exc:
            last_error = str(exc)
            continue
        world = build_world(placed, rig, include_robot=include_robot)
        report = world.settle()
        problem = _settle_problem(world, report)
        if problem is None:
            return SimScene(scn, seed, world, instances, layout, report)
        last_error = problem
        world.close()
    raise SimError(f"scenario '{scn.name}' seed {seed}: no layout settled cleanly in {LAYOUT_TRIES} tries ({last_error})")


# ---------------------------------------------------------------------------- layout
class _NoFreeSpot(SimError):
    """A role object found no free spot on the table: the whole layout is drawn again."""


def _sample_layout(scn: Scenario, rng: np.random.Generator):
    from zerodex.sim.objects import build_object, sample_params

    spec = scn.spec
    to_place: list[tuple[Any, str, ObjectEntry | None]] = []
    instances: dict[str, list[str]] = {}
    for entry in spec.objects:
        lo, hi = entry.count_range
        n = int(rng.integers(lo, hi + 1))
        names = [entry.name] if entry.count == 1 else [f"{entry.name}_{i}" for i in range(n)]
        instances[entry.name] = names
        for name in names:
            category = entry.categories[int(rng.integers(len(entry.categories)))]
            params = sample_params(category, rng)
            if entry.params:
                try:
                    params = dataclasses.replace(params, **entry.params)
                except TypeError as exc:
                    raise SimError(f"scenario '{spec.name}': object '{entry.name}': bad params {entry.params}: {exc}") from None
            obj = build_object(category, name, params=params, rng=rng, rgba=entry.rgba)
            to_place.append((obj, entry.name, entry))
    d = spec.distractors
    n_distractors = int(rng.integers(d.count[0], d.count[1] + 1)) if d.categories else 0
    instances[DISTRACTOR_GROUP] = []
    for i in range(n_distractors):
        category = d.categories[int(rng.integers(len(d.categories)))]
        obj = build_object(category, f"{DISTRACTOR_GROUP}_{i}", rng=rng)
        to_place.append((obj, DISTRACTOR_GROUP, None))

    footprints: list[tuple[str, np.ndarray]] = [("", _robot_keepout())]
    placed: list[PlacedObject] = []
    layout: list[LayoutObject] = []
    planned: dict[str, tuple[float, float, float, float, Any, bool]] = {}  # name -> x, y, yaw, z, obj, fixed
    parent_of: dict[str, str] = {}
    for obj, group, entry in to_place:
        x_rng = entry.x_m if entry is not None else d.x_m
        y_rng = entry.y_m if entry is not None else d.y_m
        yaw_rng = np.radians(entry.yaw_deg) if entry is not None else (-np.pi, np.pi)
        local = _footprint_obj(obj)
        parent = entry.inside if entry is not None else None
        ancestors = set()
        while parent is not None:
            ancestors.add(parent)
            parent = parent_of.get(parent)
        for _ in range(PLACEMENT_TRIES):
            x, y = rng.uniform(*x_rng), rng.uniform(*y_rng)
            yaw = rng.uniform(*yaw_rng)
            if ancestors:
                x, y, yaw = _in_parent(planned[entry.inside], entry.inside_part, x, y, yaw)
            poly = _place_polygon(local, x, y, yaw)
            if _on_table(poly) and not any(
                _overlap(poly, f, PLACEMENT_GAP_M) for owner, f in footprints if owner not in ancestors
            ):
                break
        else:
            if group == DISTRACTOR_GROUP:
                continue  # a distractor that finds no free spot is left out
            raise _NoFreeSpot(f"no free spot for '{obj.name}' after {PLACEMENT_TRIES} tries")
        footprints.append((obj.name, poly))
        if group == DISTRACTOR_GROUP:
            instances[DISTRACTOR_GROUP].append(obj.name)
        fixed = entry.fixed if entry is not None and entry.fixed is not None else obj.fixed_by_default
        held = entry is not None and entry.hold is not None and not fixed
        base_z = TABLE_TOP_Z_M
        if ancestors:
            parent_of[obj.name] = entry.inside
            base_z = _floor_z_in_parent(planned[entry.inside], entry.inside_part) + entry.z_m
            if held and not planned[entry.inside][5]:
                raise SimError(f"object '{obj.name}' is held in '{entry.inside}', which is not fixed: fix it to the table")
        if held:
            h = entry.hold
            obj = obj.with_hold(SlideHold(h.frictionloss_n, h.travel_down_m, h.travel_up_m, h.armature_kg))
        z = base_z + obj.rest_height_m + (0.0 if fixed or held else DROP_HEIGHT_M)
        quat = quat_wxyz_about_z(float(yaw))
        placed.append(PlacedObject(obj, (float(x), float(y), float(z)), quat, free=not fixed))
        planned[obj.name] = (float(x), float(y), float(yaw), float(z), obj, bool(fixed))
        layout.append(LayoutObject(obj.name, group, obj.category, float(x), float(y), float(yaw)))
    return placed, instances, tuple(layout)


def _in_parent(parent, part: str, dx: float, dy: float, dyaw: float) -> tuple[float, float, float]:
    """World (x, y, yaw) of an object put at offset (dx, dy) from the centre of `part`'s region of
    a planned parent object, turned by dyaw from the parent's yaw."""
    px, py, pyaw, _, pobj, _ = parent
    cx, cy, _ = pobj.region(part).center_obj
    c, s = np.cos(pyaw), np.sin(pyaw)
    lx, ly = cx + dx, cy + dy
    return px + c * lx - s * ly, py + s * lx + c * ly, pyaw + dyaw


def _floor_z_in_parent(parent, part: str) -> float:
    """World z of the floor of a planned parent's region: an opening's cavity floor (its box
    reaches 2 mm below it, as the library builds them), a support's top surface."""
    _, _, _, pz, pobj, _ = parent
    region = pobj.region(part)
    floor = region.box_min_obj[2] + 0.002 if part == "opening" else region.center_obj[2]
    return pz + float(floor)


def _arrange_in_region(world: World, names: list[str], container: str, part: str, point_part: str | None = None) -> None:
    """Set the items into the container's `part` region side by side, each one's footprint centred
    on its spot (or the centre of its `point_part`, when the condition judges that point)."""
    cont = world.objects[container]
    region = cont.region(part)
    lo, hi = np.asarray(region.box_min_obj), np.asarray(region.box_max_obj)
    T_c = world.T_world_obj(container)
    axis = 0 if hi[0] - lo[0] >= hi[1] - lo[1] else 1
    cross = 1 - axis
    floor_z = max(lo[2], float(region.center_obj[2])) if part == "support" else lo[2]
    # orient each item (laid down if too tall and slender; turned so its narrow side is along the
    # region's long axis), then pack the items side by side along that axis, stacking if they do not fit
    items = []
    for name in names:
        obj = world.objects[name]
        b = obj.bounds_obj()
        extent = b[1] - b[0]
        R_local = np.eye(3)
        if part != "support" and extent[2] > 0.8 * (hi[2] - floor_z) and extent[2] >= extent[:2].max():
            R_local = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # a bottle lies down
        corners = np.array([[x, y, z] for x in b[:, 0] for y in b[:, 1] for z in b[:, 2]]) @ R_local.T
        ext = corners.max(axis=0) - corners.min(axis=0)
        if ext[cross] > ext[axis] and ext[cross] > hi[cross] - lo[cross]:
            pass  # keep: turned, it would not fit across
        elif ext[axis] > ext[cross]:
            R_local = _rot_z(np.pi / 2) @ R_local
            corners = corners @ _rot_z(np.pi / 2).T
        if point_part is None:
            anchor = (corners[:, :2].max(axis=0) + corners[:, :2].min(axis=0)) / 2
        else:
            anchor = (R_local @ obj.part_center_obj(point_part))[:2]
        items.append((name, R_local, corners, anchor))
    widths = [float(c[:, axis].max() - c[:, axis].min()) for _, _, c, _ in items]
    gap = 0.01
    total = sum(widths) + gap * (len(items) - 1)
    length = float(hi[axis] - lo[axis])
    centre_axis = float(region.center_obj[axis])
    if total <= length:
        starts = centre_axis - total / 2 + np.concatenate([[0.0], np.cumsum(np.array(widths[:-1]) + gap)])
        spots = starts + np.array(widths) / 2
    else:
        spots = lo[axis] + length * (np.arange(len(items)) + 0.5) / len(items)
    placed: list[tuple[np.ndarray, float]] = []  # footprint (4, 2) and top z, container frame
    for (name, R_local, corners, anchor), spot in zip(items, spots):
        p = np.array(region.center_obj, dtype=float)
        p[axis] = spot
        p[:2] -= anchor  # the footprint's centre (or the judged part's) on the spot
        lo_xy, hi_xy = corners[:, :2].min(axis=0) + p[:2], corners[:, :2].max(axis=0) + p[:2]
        poly = np.array([[lo_xy[0], lo_xy[1]], [hi_xy[0], lo_xy[1]], [hi_xy[0], hi_xy[1]], [lo_xy[0], hi_xy[1]]])
        base = max([floor_z] + [top for fp, top in placed if _overlap(poly, fp, 0.0)]) + 0.005
        p[2] = base - corners[:, 2].min()
        placed.append((poly, base + float(corners[:, 2].max() - corners[:, 2].min())))
        T = np.eye(4)
        T[:3, :3] = T_c[:3, :3] @ R_local
        T[:3, 3] = T_c[:3, :3] @ p + T_c[:3, 3]
        world.set_object_pose(name, T)


def _arrange_pouring(world: World, pourer: str, receiver: str, cond) -> None:
    obj = world.objects[pourer]
    tilt = np.radians(cond.min_tilt_deg + 15.0)
    T_c = world.T_world_obj(receiver)
    region = world.objects[receiver].region(cond.part)
    target_c = np.array([region.center_obj[0], region.center_obj[1], region.box_max_obj[2] + 0.06])
    target_w = T_c[:3, :3] @ target_c + T_c[:3, 3]
    tip_obj = obj.part_center_obj(cond.tip_part)
    heading = np.arctan2(tip_obj[1], tip_obj[0])  # turn the tip's side down about the pourer's own axis
    Rz = _rot_z(heading)
    Ry = np.array([[np.cos(tilt), 0, np.sin(tilt)], [0, 1, 0], [-np.sin(tilt), 0, np.cos(tilt)]])
    R = Rz @ Ry @ Rz.T
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = target_w - R @ tip_obj
    world.set_object_pose(pourer, T)


def _push_down_slide(world: World, name: str, depth_m: float) -> None:
    """Set a friction-held object's slide joint `depth_m` down (clipped to its travel)."""
    m = world.model
    jnt = m.body_jntadr[world.object_body_ids[name]]
    if jnt < 0 or m.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_SLIDE:
        raise SimError(f"object '{name}' has no slide joint: it cannot be pushed down")
    lo = float(m.jnt_range[jnt][0])
    world.data.qpos[m.jnt_qposadr[jnt]] = max(-depth_m, lo)
    world.data.qvel[m.jnt_dofadr[jnt]] = 0.0
    mujoco.mj_forward(m, world.data)


def _toss_straight_up(world: World, names: list[str], container: str, cond, flight_s: float = 1.5) -> PoseHistory:
    """Launch `names` straight up along their container's z axis fast enough to rise
    cond.min_rise_m + 3 cm above its rim, then record every object's pose while they fly and land."""
    m, d = world.model, world.data
    T_c = world.T_world_obj(container)
    rim_z = float(world.objects[container].region(cond.part).box_max_obj[2])
    up = T_c[:3, 2]
    for n in names:
        c = transform_points(world.T_world_obj(n), world.objects[n].bounds_obj().mean(axis=0))
        height = rim_z + cond.min_rise_m + 0.03 - float((c - T_c[:3, 3]) @ up)
        speed = float(np.sqrt(2.0 * 9.81 * max(height, 0.0)))
        jnt = m.body_jntadr[world.object_body_ids[n]]
        v = m.jnt_dofadr[jnt]
        d.qvel[v : v + 3] = speed * up
        d.qvel[v + 3 : v + 6] = 0.0
    recorder = PoseRecorder(world)
    dt = float(m.opt.timestep)
    t = 0.0
    recorder.sample(t)
    for _ in range(round(flight_s / (5 * dt))):
        mujoco.mj_step(m, d, nstep=5)
        t += 5 * dt
        recorder.sample(t)
    return recorder.history()


def _rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _settle_problem(world: World, report: SettleReport) -> str | None:
    if not report.at_rest:
        return (f"not at rest after {report.sim_time_s:.1f} s (max speed {report.max_linear_speed_m_s:.3g} m/s, "
                f"max turn rate {report.max_angular_speed_rad_s:.3g} rad/s)")
    if report.max_penetration_m > MAX_PENETRATION_M:
        return f"interpenetration {report.max_penetration_m * 1e3:.2f} mm between {report.worst_contact}"
    for name in world.objects:
        T = world.T_world_obj(name)
        if T[2, 3] < TABLE_TOP_Z_M - 0.05:
            return f"'{name}' fell off the table"
    return None


def _footprint_obj(obj) -> np.ndarray:
    """(4, 2) corners of the object's xy bounding rectangle in its own frame."""
    b = obj.bounds_obj()
    (x0, y0), (x1, y1) = b[0, :2], b[1, :2]
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])


def _place_polygon(local: np.ndarray, x: float, y: float, yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return local @ np.array([[c, s], [-s, c]]) + [x, y]


def _robot_keepout() -> np.ndarray:
    bx, by = ROBOT_BASE_POS_WORLD[:2]
    h = ROBOT_KEEPOUT_HALF_M
    return np.array([[bx - h, by - h], [bx + h, by - h], [bx + h, by + h], [bx - h, by + h]])


def _on_table(poly: np.ndarray) -> bool:
    hx, hy = TABLE_HALF_SIZE_XY_M
    m = TABLE_EDGE_MARGIN_M
    return bool(np.all(np.abs(poly[:, 0]) <= hx - m) and np.all(np.abs(poly[:, 1]) <= hy - m))


def _overlap(a: np.ndarray, b: np.ndarray, gap: float) -> bool:
    """Separating-axis test of two convex polygons (K, 2), each grown by gap / 2."""
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        for e in edges:
            n = np.array([-e[1], e[0]])
            norm = np.linalg.norm(n)
            if norm < 1e-12:
                continue
            n /= norm
            pa, pb = a @ n, b @ n
            if pa.max() + gap / 2 < pb.min() - gap / 2 or pb.max() + gap / 2 < pa.min() - gap / 2:
                return False
    return True


def _stable_hash(text: str) -> int:
    h = 2166136261
    for ch in text.encode("utf-8"):
        h = ((h ^ ch) * 16777619) & 0xFFFFFFFF
    return h


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if np.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    return obj
