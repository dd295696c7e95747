"""What the grasp stage takes from grounding, and what motion takes from the grasp stage.

`grasp_problem` turns the grounded object (a known mesh at its estimated pose) and its voted
affordance region into the grasp generator's input in the object frame; when the region is
missing (a VLM that gave no boxes) it falls back to the mesh around the grounded grasp point, and
says so. `ArmPrior` judges a palm pose in the world before any finger is closed: a palm that would face up
from under the object, or sit below the table, is dropped, and among the rest the ones the arm
takes easily (approaching from above, fingers pointing away from the base) rank first.
The prior also drops a palm whose wrist the arm cannot bring there at all, at the grasp or at
any waypoint of the object trajectory the grasp would carry (`reach_excess_m`): a bound on the
shoulder-to-wrist distance, measured on the planning model, costs microseconds where IK costs
milliseconds and a failed episode. It drops, too, a grasp whose hand (open at the grasp pose, as it
arrives, or closed, as it lifts) or wrist would run into another known object standing beside the
grasped one (`ArmPrior.neighbour_hit`): a mug's handle turned towards a bottle in a cluttered scene.
`ranked_candidates` orders grasps for motion selection.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Any

import numpy as np
import trimesh

from zerodex.execution.errors import ExecutionError
from zerodex.known_objects import KnownObject, connected_pieces, hull_halfspaces

#: Radius (m) of the fallback region around the grounded grasp point.
FALLBACK_REGION_RADIUS_M = 0.04
#: Surface samples of the fallback region and of a region given as a few mesh vertices.
REGION_SAMPLES = 2000
#: The wrist as a capsule fixed to the palm (palm frame, metres), for the arm prior's table check:
#: it starts at joint 7's anchor, runs back along joint 7's axis (the palm's -x) past link 6's
#: bearing, with link 7's largest radius about that axis. Measured on the planning model's
#: collision hulls (tests/execution/test_grasp_input.py re-measures them): link 7 spans 0.028 m
#: behind the anchor with radius 0.052 m; link 6's bearing reaches 0.10 m behind it with radius
#: 0.038 m (link 6's elbow, up to 0.12 m off the axis, turns with joint 7 and is left to motion).
WRIST_ANCHOR_PALM_M = (-0.065, 0.003, -0.02)
WRIST_LENGTH_M = 0.10
WRIST_RADIUS_M = 0.052
#: The arm's reach, measured on the planning model (tests/execution/test_grasp_input.py re-measures
#: it and checks it against IK). Joints 1 and 2 meet at the shoulder, `SHOULDER_BASE_M` in the
#: base frame, and joint 3's axis passes through it, so the distance from the shoulder to joint 6's
#: anchor (where joints 5 and 6 meet) depends on the elbow (joint 4) alone and lies within
#: `SHOULDER_WRIST_RANGE_M` over its limits. Seen from the palm, joint 6's anchor runs on a circle
#: about joint 7's axis (the palm's x): centre `WRIST_CENTRE_PALM_M`, radius `WRIST_CIRCLE_RADIUS_M`.
#: A palm pose is out of reach when no point of that circle lies within the range (the joint 6
#: limit and collisions left to IK): the bound holds for every reachable pose, and is tight for the
#: stretched arm. REACH_MARGIN_M is IK's position tolerance (a pose missed by under 5 mm is reached).
SHOULDER_BASE_M = (0.0, 0.0, 0.267)
SHOULDER_WRIST_RANGE_M = (0.0858, 0.6488)
WRIST_CENTRE_PALM_M = (-0.162, 0.003, -0.02)
WRIST_CIRCLE_RADIUS_M = 0.076
REACH_MARGIN_M = 0.005
#: How near (m) a hand point may come to another known object's convex hull (`ArmPrior.neighbour_hit`;
#: the points sample the link meshes `HAND_POINTS_PER_LINK` to a link, a few millimetres apart), and
#: the samples along the wrist capsule's axis (each stands for a ball of `WRIST_RADIUS_M`).
NEIGHBOUR_MARGIN_M = 0.005
HAND_POINTS_PER_LINK = 24
WRIST_AXIS_SAMPLES = 5
#: Palm back-offs (m) along the approach at which `ArmPrior.approach_hit` checks the open hand: the
#: motion layer's straight approach is 0.10 m long (`motion.approach.APPROACH_DISTANCE_M`).
APPROACH_CHECK_BACKS_M = (0.025, 0.05, 0.075, 0.10)
#: Every this many of the hand's sample points is checked along the approach (the grasp pose
#: itself is checked with all of them by `ArmPrior.neighbour_hit`).
APPROACH_POINT_STRIDE = 2


@dataclass(frozen=True, eq=False)
class GraspProblem:
    """The grasp generator's input: the object as convex pieces, the region (K, 3) points and
    (K, 3) outward unit normals in the object frame, and where the region came from
    (`affordance_region`, `grasp_point_neighbourhood` or `whole_object`)."""

    object: Any
    region_points_obj: np.ndarray
    region_normals_obj: np.ndarray
    region_source: str


#: The object's top, a fallback region (`top_region`): the surface whose outward normal points up
#: (n . world up >= TOP_NORMAL_MIN) within TOP_BAND_M under the object's highest point: the rim of a
#: mug, a cup or a pot, the lid of a can, the top face of a box, sampled with TOP_SAMPLES points.
TOP_BAND_M = 0.005
TOP_NORMAL_MIN = 0.8
TOP_SAMPLES = 400
#: A part of the object counts as one the region lies on when it holds this share of the region's points.
REGION_PART_SHARE = 0.1
#: Two parts are alike when they have as many vertices and their oriented extents agree this closely (m).
PART_EXTENT_TOLERANCE_M = 0.003


def grasp_object_from_known(obj: KnownObject, density_kg_m3: float | None = None) -> Any:
    """A `grasp.GraspObject` of a known object: its mesh's connected pieces (each collides as its hull)."""
    from zerodex.grasp.scene import GraspObject

    parts = connected_pieces(obj.mesh_obj)
    kwargs = {} if density_kg_m3 is None else {"density_kg_m3": density_kg_m3}
    return GraspObject(obj.name, tuple(parts), **kwargs)


#: Fewest points a region needs to be grasped on (the generators' cylinder fit needs 6): a vote that
#: kept fewer (five vertices of a box's corner) falls back to the grasp point's neighbourhood.
MIN_REGION_POINTS = 10


def grasp_problem(grounding: Any, obj: KnownObject, seed: int = 0, dense: bool = True) -> GraspProblem:
    """The grasp input for `obj` from a `GroundingResult` (its affordance region when it has at least
    `MIN_REGION_POINTS` points, else its grasp point's neighbourhood, else the whole object).
    dense: take the vote's surface samples when it has them, else its joined vertices."""
    T_obj_world = np.linalg.inv(obj.T_world_obj)
    mesh = obj.mesh_obj
    region = None
    if grounding.affordance is not None and grounding.affordance.region is not None \
            and grounding.affordance.object_name == obj.name:
        region = grounding.affordance.region
    samples = None if region is None or not dense else getattr(region, "samples_world", None)
    if samples is not None and len(samples) >= MIN_REGION_POINTS:  # the dense vote's surface samples, with normals
        pts_obj = _to_obj(T_obj_world, np.asarray(samples, dtype=np.float64))
        normals_obj = np.asarray(region.sample_normals_world, dtype=np.float64) @ T_obj_world[:3, :3].T
        source = "affordance_region"
    elif region is not None and len(region.points_world) >= MIN_REGION_POINTS:  # a vertex-only vote
        pts_obj, normals_obj = _surface_near(mesh, _to_obj(T_obj_world, np.asarray(region.points_world, dtype=np.float64)))
        source = "affordance_region"
    else:
        kp = grounding.keypoint("GRASP")
        if kp is not None and kp.point_world is not None:
            centre_obj = _to_obj(T_obj_world, np.asarray(kp.point_world, dtype=np.float64)[None])[0]
            pts_obj, normals_obj = _samples(mesh, seed)
            keep = np.linalg.norm(pts_obj - centre_obj, axis=1) <= FALLBACK_REGION_RADIUS_M
            if keep.sum() >= MIN_REGION_POINTS:
                pts_obj, normals_obj, source = pts_obj[keep], normals_obj[keep], "grasp_point_neighbourhood"
            else:
                source = "whole_object"
        else:
            pts_obj, normals_obj = _samples(mesh, seed)
            source = "whole_object"
    normals_obj = normals_obj / np.maximum(np.linalg.norm(normals_obj, axis=1, keepdims=True), 1e-12)
    return GraspProblem(grasp_object_from_known(obj), pts_obj, normals_obj, source)


def wider_problems(problem: GraspProblem, obj: KnownObject, seed: int = 0) -> list[GraspProblem]:
    """Regions to fall back on, in order, when `problem`'s region gives no grasp the arm can take:
    the object's other parts shaped like the parts the region lies on (`similar_parts`: a pot's
    other handle, a kettle's handle when the vote took half of it), then the object's top
    (`top`: `top_region`, a grasp from above on a mug's rim when its handle gives none), then the
    whole object (`whole_object`). Empty for a problem on the whole object already."""
    if problem.region_source == "whole_object":
        return []
    out = []
    others = _parts_like_region(obj.mesh_obj, problem.region_points_obj)
    if others:
        pts, normals = _surface_near(obj.mesh_obj, np.asarray(trimesh.util.concatenate(others).vertices))
        normals = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
        out.append(GraspProblem(problem.object, pts, normals, "similar_parts"))
    top = top_region(obj, seed)
    if top is not None:
        out.append(GraspProblem(problem.object, *top, "top"))
    pts, normals = _samples(obj.mesh_obj, seed)
    normals = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    out.append(GraspProblem(problem.object, pts, normals, "whole_object"))
    return out


def top_region(obj: KnownObject, seed: int = 0) -> tuple[np.ndarray, np.ndarray] | None:
    """The object's top as a grasp region in its frame: (K, 3) points and (K, 3) outward unit normals
    sampled on the faces that face up (world up at the object's estimated pose, n . up >=
    `TOP_NORMAL_MIN`) and lie within `TOP_BAND_M` under its highest point; None when fewer than
    `MIN_REGION_POINTS` samples do (an object whose top is a ridge or a point)."""
    mesh = obj.mesh_obj
    up_obj = np.asarray(obj.T_world_obj, dtype=np.float64)[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    heights = np.asarray(mesh.vertices) @ up_obj
    top = float(heights.max())
    faces = np.flatnonzero((np.asarray(mesh.face_normals) @ up_obj >= TOP_NORMAL_MIN)
                           & (heights[np.asarray(mesh.faces)].max(axis=1) >= top - TOP_BAND_M))
    if len(faces) == 0:
        return None
    sub = mesh.submesh([faces], append=True)
    points, face = trimesh.sample.sample_surface(sub, TOP_SAMPLES, seed=seed)
    points = np.asarray(points)
    normals = np.asarray(sub.face_normals[face])
    keep = points @ up_obj >= top - TOP_BAND_M
    if keep.sum() < MIN_REGION_POINTS:
        return None
    return points[keep], normals[keep]


def _parts_like_region(mesh: trimesh.Trimesh, region_obj: np.ndarray) -> list[trimesh.Trimesh]:
    """The mesh's connected parts that the region does not lie on but that are shaped like one it
    lies on (as many vertices, oriented extents within `PART_EXTENT_TOLERANCE_M`)."""
    region = np.asarray(region_obj, dtype=np.float64)
    labels = trimesh.graph.connected_component_labels(mesh.face_adjacency, node_count=len(mesh.faces))
    count = int(labels.max()) + 1 if len(labels) else 0
    if count < 2 or len(region) == 0:
        return []
    _, _, face = trimesh.proximity.closest_point(mesh, region)
    share = np.bincount(labels[face], minlength=count) / len(region)
    parts = [mesh.submesh([np.flatnonzero(labels == i)], append=True) for i in range(count)]
    on = [i for i in range(count) if share[i] >= REGION_PART_SHARE]
    shape = [(len(p.vertices), np.sort(p.bounding_box_oriented.primitive.extents)) for p in parts]
    return [parts[j] for j in range(count) if j not in on
            and any(shape[j][0] == shape[i][0] and np.all(np.abs(shape[j][1] - shape[i][1]) <= PART_EXTENT_TOLERANCE_M)
                    for i in on)]


@dataclass(frozen=True, eq=False)
class ArmPrior:
    """What the arm can take, judged on the palm pose alone (no IK; motion decides for real).

    T_world_obj (4, 4) the object's estimated pose; T_world_base (4, 4) the arm's base;
    table_top_z_m the table's height; max_approach_up: the largest upward component of the
    approach axis (palm +z) allowed (0.34: 20 degrees above horizontal); max_fingers_up: the
    same for the finger axis (palm +x; the wrist above the fingers is the arm's easy side);
    palm_table_clearance_m: the palm origin's least height above the table; wrist_clearance_m:
    the wrist capsule's (`WRIST_*`) least height above the table (motion's support clearance);
    weight: the prior's weight against the grasp's own score in `ranked_candidates`;
    T_world_obj_traj: (N, 4, 4) the object trajectory the grasp will carry (None: the grasp pose
    alone is checked for reach); check_reach: False leaves the reach test out (the ablation);
    support_top_z_m: the top of the fixed object the object rests on when that is not the table
    (a stove under a wok), what the grasp's support plane is (None: the table);
    neighbours: (name, (F, 4) half-spaces [n, d] of its world convex hull, n . p <= d inside) of the
    other known objects the hand must not run into at the grasp (`neighbour_hit`);
    neighbour_bounds: (2, 3) world lowest and highest corner of each of those hulls, in the same
    order (empty: not known, every hull is tested), so that `approach_hit` skips the far ones.
    """

    T_world_obj: np.ndarray
    T_world_base: np.ndarray
    table_top_z_m: float
    max_approach_up: float = 0.34
    max_fingers_up: float = 0.5
    palm_table_clearance_m: float = 0.01
    wrist_clearance_m: float = 0.005
    weight: float = 2.0
    T_world_obj_traj: np.ndarray | None = None
    check_reach: bool = True
    support_top_z_m: float | None = None
    neighbours: tuple[tuple[str, np.ndarray], ...] = ()
    neighbour_bounds: tuple[np.ndarray, ...] = ()
    _hand_points: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def support_plane(self) -> Any:
        """The top of what the object rests on (`support_top_z_m`: a stove under a wok; None: the
        table) as the grasp generator's `SupportPlane`, in the object's frame (the hand keeps
        `grasp.DEFAULT_SUPPORT_CLEARANCE_M` from it)."""
        from zerodex.grasp.support import SupportPlane

        top = self.table_top_z_m if self.support_top_z_m is None else self.support_top_z_m
        return SupportPlane.from_world(self.T_world_obj, top)

    def palm_world(self, T_obj_palm: np.ndarray) -> np.ndarray:
        return self.T_world_obj @ np.asarray(T_obj_palm, dtype=np.float64)

    def allows(self, T_obj_palm: np.ndarray) -> bool:
        """False for a palm pose the arm cannot take at this object: approaching from below,
        fingers pointing up, the palm under the table top, the wrist in the table, or the wrist
        out of the arm's reach at the grasp or anywhere along the carried trajectory."""
        T = self.palm_world(T_obj_palm)
        ok = bool(T[2, 2] <= self.max_approach_up and T[2, 0] <= self.max_fingers_up
                  and T[2, 3] >= self.table_top_z_m + self.palm_table_clearance_m
                  and self.wrist_lowest_z_m(T_obj_palm) >= self.table_top_z_m + self.wrist_clearance_m)
        return ok and (not self.check_reach or self.reach_excess_m(T_obj_palm) <= REACH_MARGIN_M)

    def neighbour_hit(self, T_obj_palm: np.ndarray, hands_rad: Any) -> str | None:
        """The first of `neighbours` that the hand, at the palm pose `T_obj_palm` with any of the
        hand commands `hands_rad` ((6,) each: the open hand it arrives with, the closed one it lifts
        with), comes within `NEIGHBOUR_MARGIN_M` of, or the wrist capsule runs into; None when clear."""
        if not self.neighbours:
            return None
        T = self.palm_world(T_obj_palm)
        start, end = _wrist_axis_world(T)
        wrist = start[None] + np.linspace(0.0, 1.0, WRIST_AXIS_SAMPLES)[:, None] * (end - start)[None]
        hands = [hand_points_world(T, q) for q in hands_rad if q is not None]
        for name, planes in self.neighbours:
            if _near_hull(wrist, planes, WRIST_RADIUS_M + NEIGHBOUR_MARGIN_M):
                return name
            if any(_near_hull(points, planes, NEIGHBOUR_MARGIN_M) for points in hands):
                return name
        return None

    def approach_hit(self, T_obj_palm: np.ndarray, q_open_rad: np.ndarray, direction_palm: np.ndarray) -> str | None:
        """The first of `neighbours` that the open hand (`q_open_rad`, with the wrist capsule) comes
        within `NEIGHBOUR_MARGIN_M` of on its straight approach to the palm pose `T_obj_palm` along
        `direction_palm` (palm frame: the palm travels +direction into the grasp), checked at the
        palm backed off by `APPROACH_CHECK_BACKS_M` with every `APPROACH_POINT_STRIDE`th hand
        point; None when clear (the grasp pose itself is `neighbour_hit`'s)."""
        if not self.neighbours:
            return None
        T = self.palm_world(T_obj_palm)
        d = np.asarray(direction_palm, dtype=np.float64)
        back_world = -(T[:3, :3] @ (d / max(float(np.linalg.norm(d)), 1e-12)))
        start, end = _wrist_axis_world(T)
        wrist = start[None] + np.linspace(0.0, 1.0, WRIST_AXIS_SAMPLES)[:, None] * (end - start)[None]
        key = (T.tobytes(), np.asarray(q_open_rad, dtype=np.float64).tobytes())
        hand = self._hand_points.get(key)
        if hand is None:  # the filter asks once per direction for the same grasp
            self._hand_points.clear()
            hand = self._hand_points[key] = hand_points_world(T, q_open_rad)[::APPROACH_POINT_STRIDE]
        shifts = np.asarray(APPROACH_CHECK_BACKS_M)[:, None] * back_world[None]  # (B, 3)
        hand_path = (hand[None] + shifts[:, None]).reshape(-1, 3)
        wrist_path = (wrist[None] + shifts[:, None]).reshape(-1, 3)
        # the box of the swept hand and wrist (the wrist's balls grown by the margin), grown by the
        # margin again: a hull whose bounds miss it is not met
        grow = WRIST_RADIUS_M + NEIGHBOUR_MARGIN_M
        lo = np.minimum(hand_path.min(axis=0), wrist_path.min(axis=0) - grow) - NEIGHBOUR_MARGIN_M
        hi = np.maximum(hand_path.max(axis=0), wrist_path.max(axis=0) + grow) + NEIGHBOUR_MARGIN_M
        for i, (name, planes) in enumerate(self.neighbours):
            if i < len(self.neighbour_bounds) and (np.any(self.neighbour_bounds[i][0] > hi)
                                                   or np.any(self.neighbour_bounds[i][1] < lo)):
                continue
            if _near_hull(wrist_path, planes, WRIST_RADIUS_M + NEIGHBOUR_MARGIN_M) or \
                    _near_hull(hand_path, planes, NEIGHBOUR_MARGIN_M):
                return name
        return None

    def approach_free(self, T_obj_palm: np.ndarray, q_open_rad: np.ndarray, direction_palm: np.ndarray) -> bool:
        """`approach_hit` is None: the grasp generator's `approach_filter`."""
        return self.approach_hit(T_obj_palm, q_open_rad, direction_palm) is None

    def reach_excess_m(self, T_obj_palm: np.ndarray) -> float:
        """How far (m) the wrist lies beyond the arm's reach (`SHOULDER_WRIST_RANGE_M`) at the
        worst of the grasp pose and the trajectory's waypoints; <= 0 within reach."""
        poses = self.T_world_obj[None] if self.T_world_obj_traj is None else \
            np.concatenate([self.T_world_obj[None], np.asarray(self.T_world_obj_traj, dtype=np.float64)])
        return float(reach_excess_m(poses @ np.asarray(T_obj_palm, dtype=np.float64), self.T_world_base).max())

    def wrist_lowest_z_m(self, T_obj_palm: np.ndarray) -> float:
        """The lowest world height (m) of the wrist capsule for a palm at `T_obj_palm`."""
        start, end = _wrist_axis_world(self.palm_world(T_obj_palm))
        back = (end - start) / WRIST_LENGTH_M
        return float(min(start[2], end[2]) - WRIST_RADIUS_M * np.sqrt(max(0.0, 1.0 - back[2] ** 2)))

    def score(self, T_obj_palm: np.ndarray) -> float:
        """In [-2, 2]: approaching downwards (+1 straight down), plus half the alignment of the
        fingers' horizontal heading with the direction from the base to the object, plus half that
        of the approach axis' horizontal part (a palm facing away from the base: reached from the
        robot's side)."""
        T = self.palm_world(T_obj_palm)
        away = T[:2, 3] - self.T_world_base[:2, 3]
        away = away / max(float(np.linalg.norm(away)), 1e-9)
        fingers = T[:2, 0] / max(float(np.linalg.norm(T[:2, 0])), 1e-9)
        approach = T[:2, 2]  # not normalised: a steep approach's horizontal part counts little
        return float(-T[2, 2] + 0.5 * fingers @ away + 0.5 * approach @ away)


def _wrist_axis_world(T_world_palm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The wrist capsule's axis in the world, (3,) start and (3,) end: from joint 7's anchor
    (`WRIST_ANCHOR_PALM_M`) back along joint 7's axis (the palm's -x, from the hand towards the
    arm) for `WRIST_LENGTH_M`."""
    start = T_world_palm[:3, :3] @ np.asarray(WRIST_ANCHOR_PALM_M) + T_world_palm[:3, 3]
    return start, start - WRIST_LENGTH_M * T_world_palm[:3, 0]


def reach_excess_m(T_world_palm: np.ndarray, T_world_base: np.ndarray) -> np.ndarray:
    """(N,) for (N, 4, 4) palm poses: how far (m) the nearest point of joint 6's circle lies
    beyond the shoulder's reach, or the farthest inside its least distance (0 or less: within)."""
    T = np.asarray(T_world_palm, dtype=np.float64).reshape(-1, 4, 4)
    shoulder = np.asarray(T_world_base, dtype=np.float64)[:3, :3] @ np.asarray(SHOULDER_BASE_M) + np.asarray(T_world_base)[:3, 3]
    centre = T[:, :3, :3] @ np.asarray(WRIST_CENTRE_PALM_M) + T[:, :3, 3]
    axis = T[:, :3, 0]  # joint 7's axis, the circle's normal
    v = shoulder - centre
    along = np.einsum("ij,ij->i", v, axis)
    across = np.linalg.norm(v - along[:, None] * axis, axis=1)
    nearest = np.hypot(along, across - WRIST_CIRCLE_RADIUS_M)
    farthest = np.hypot(along, across + WRIST_CIRCLE_RADIUS_M)
    lo, hi = SHOULDER_WRIST_RANGE_M
    return np.maximum(nearest - hi, lo - farthest)


#: Grasp methods that are power grasps (wraps and the optimizer's grasps): held more firmly than
#: their validated squeeze when `ranked_candidates` is given a `power_hold_scale`. The pinches of thin
#: and flat objects (`pinch`, `edge_pinch`) keep their squeeze: harder, they push a light wrapper out
#: of the hand (throw_away_trash tuning seeds 103 and 104, docs/grasp.md).
POWER_GRASP_METHODS = frozenset({"template", "optimize"})


def ranked_candidates(generation: Any, limit: int, prior: ArmPrior | None = None,
                      label_suffix: str = "", power_hold_scale: float = 1.0) -> list[tuple[Any, Any]]:
    """(motion candidate, grasp) pairs from a grasp `GenerationResult`, best first, at most `limit`:
    grasps that failed validation are left out, and so are unvalidated ones whose `gate` term says
    they miss the protocol's touch rule (the thumb and two fingers on the object), which validation
    would fail at once (the optimizer's descents that drift off the object end so); the rest rank
    by their score plus the prior's weighted score (validated passes keep a lead of 1000), once
    those whose hand or wrist would run into a neighbouring object are left out (the prior's
    `neighbour_hit`), those whose open hand's approach would run into one (`approach_hit`) after
    all the others. Labels are "<object>/<method>/<rank><label_suffix>". A power grasp's
    (`POWER_GRASP_METHODS`) closed-hand command is its squeeze margin times `power_hold_scale`
    (`motion.hold_command`); the grasp itself, validated at its squeeze, is unchanged."""
    from zerodex.motion import candidate_from_grasp

    if limit < 1:
        raise ExecutionError(f"ranked_candidates: limit must be >= 1, got {limit}")

    def rank(g: Any) -> float:
        lead = 1000.0 if g.validation is not None and g.validation.passed else 0.0
        return lead + g.score + (prior.weight * prior.score(g.T_obj_palm) if prior is not None else 0.0)

    usable = [g for g in generation.grasps if (g.validation.passed if g.validation is not None else _may_pass(g))
              and (prior is None or prior.neighbour_hit(g.T_obj_palm, (g.q_pregrasp_rad, g.q_squeeze_rad)) is None)]
    blocked = {id(g) for g in usable if prior is not None and
               prior.approach_hit(g.T_obj_palm, g.q_pregrasp_rad, g.approach_palm) is not None}
    ordered = sorted(usable, key=lambda g: (id(g) in blocked, -rank(g)))[:limit]
    out = []
    for i, g in enumerate(ordered):
        c = candidate_from_grasp(g, label=f"{g.object_name}/{g.method}/{i}{label_suffix}",
                                 hold_scale=power_hold_scale if g.method in POWER_GRASP_METHODS else 1.0)
        out.append((replace(c, score=rank(g)), g))
    return out


def _may_pass(grasp: Any) -> bool:
    """False for an unvalidated grasp whose score's `gate` term is present and 0 (touch rule missed)."""
    energies = getattr(grasp, "energies", None) or {}
    return "gate" not in energies or energies["gate"] > 0


def arm_prior(obj: KnownObject, known: Any, T_world_base: np.ndarray, T_world_obj_traj: np.ndarray | None = None,
              check_reach: bool = True) -> ArmPrior:
    """The `ArmPrior` for `obj` among the known objects (the table's top from the one named 'table',
    else the lowest point of `obj`); `T_world_obj_traj` the trajectory the grasp will carry."""
    from zerodex.execution.support import riders_of, support_under

    tables = [o for o in known if o.name == "table"]
    top = float(tables[0].mesh_world().vertices[:, 2].max()) if tables else float(obj.mesh_world().vertices[:, 2].min())
    traj = None if T_world_obj_traj is None else np.asarray(T_world_obj_traj, dtype=np.float64)
    under = support_under(obj.name, list(known))
    support_top = None if under is None or under.name == "table" else float(under.mesh_world().vertices[:, 2].max())
    # the grasped object's support (the table, a stove) is the support plane's; what rides in it is carried with it
    skip = {obj.name, "table"} | ({under.name} if under is not None else set()) | set(riders_of(obj.name, list(known)))
    others = [(o.name, o.mesh_world()) for o in known if o.name not in skip and o.category != "table"]
    neighbours = tuple((name, hull_halfspaces(mesh)) for name, mesh in others)
    bounds = tuple(np.asarray(mesh.bounds, dtype=np.float64) for _, mesh in others)
    return ArmPrior(obj.T_world_obj, np.asarray(T_world_base, dtype=np.float64), top, T_world_obj_traj=traj,
                    check_reach=check_reach, support_top_z_m=support_top, neighbours=neighbours,
                    neighbour_bounds=bounds)


def _near_hull(points: np.ndarray, planes: np.ndarray, margin_m: float) -> bool:
    """Whether any of the (P, 3) points lies within `margin_m` of (or inside) the convex hull given
    by its half-spaces (the hull grown by the margin along its face normals: a slight overestimate
    at its edges and corners)."""
    return bool(np.any(np.all(points @ planes[:, :3].T - planes[:, 3] <= margin_m, axis=1)))


@lru_cache(maxsize=1)
def _hand_link_samples() -> tuple[tuple[int, np.ndarray], ...]:
    """(body id, (k, 3) points in the body's frame) of each hand link: `HAND_POINTS_PER_LINK`
    farthest-point samples of its collision mesh's vertices."""
    from zerodex.geometry.surface_sampling import farthest_point_indices

    hand = _hand_model()
    rng = np.random.default_rng(0)
    out = []
    for body, mesh in sorted(hand.link_meshes.items()):
        v = np.asarray(mesh.vertices, dtype=np.float64)
        out.append((int(body), v[farthest_point_indices(v, min(HAND_POINTS_PER_LINK, len(v)), rng)]))
    return tuple(out)


def hand_points_world(T_world_palm: np.ndarray, q6_rad: np.ndarray) -> np.ndarray:
    """(P, 3) sample points of the hand's link meshes in the world, for a palm pose and a hand command."""
    hand = _hand_model()
    d = hand.set_pose(T_world_palm, np.asarray(q6_rad, dtype=np.float64))
    return np.concatenate([pts @ d.xmat[b].reshape(3, 3).T + d.xpos[b] for b, pts in _hand_link_samples()])


@lru_cache(maxsize=1)
def _hand_model() -> Any:
    from zerodex.grasp import HandModel

    return HandModel.load()


def grasp_scene(problem: GraspProblem) -> Any:
    """The grasp stage's physics scene for the problem's object (the hand model is loaded once per process)."""
    from zerodex.grasp import GraspScene

    return GraspScene(problem.object, hand=_hand_model())


def known_object_scene(obj: KnownObject) -> Any:
    """The grasp stage's physics scene for a known object, no region needed (the edge pinch)."""
    from zerodex.grasp import GraspScene

    return GraspScene(grasp_object_from_known(obj), hand=_hand_model())


def _to_obj(T_obj_world: np.ndarray, points_world: np.ndarray) -> np.ndarray:
    return points_world @ T_obj_world[:3, :3].T + T_obj_world[:3, 3]


def _surface_near(mesh: trimesh.Trimesh, points_obj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    closest, _, face = trimesh.proximity.closest_point(mesh, points_obj)
    return np.asarray(closest), np.asarray(mesh.face_normals[face])


def _samples(mesh: trimesh.Trimesh, seed: int) -> tuple[np.ndarray, np.ndarray]:
    points, face = trimesh.sample.sample_surface(mesh, REGION_SAMPLES, seed=seed)
    return np.asarray(points), np.asarray(mesh.face_normals[face])
