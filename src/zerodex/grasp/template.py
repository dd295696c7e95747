"""The cylindrical template sampler: wrap the hand around a handle-like affordance region.

`fit_cylinder` fits a cylinder to the region (axis, radius, extent, a quality score that decides
whether the region is handle-like). `sample_template_grasps` places the palm on surface points q
near the region's centre, at q + d n (n the outward normal there, d in `TemplateSettings.offsets_m`),
the palm's approach axis (+z) along -n, its lateral axis (+y) along the cylinder axis turned by K
angles about n (and the mirrored wrap, the same turned by 180 degrees), the thumb at a few
opposition angles; closes each finger until contact (`closing.close_fingers`), squeezes by a small
margin, and validates the best candidates (`validation.validate_grasp`).
"""

from __future__ import annotations

import time
from typing import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial import cKDTree

from zerodex.grasp.closing import ClosingSettings, close_fingers
from zerodex.grasp.errors import GraspError
from zerodex.grasp.grasp import Grasp, GraspContact
from zerodex.geometry.surface_sampling import farthest_point_indices
from zerodex.grasp.hand_model import FINGER_NAMES, command_from_normalized
from zerodex.grasp.quality import epsilon_metric
from zerodex.grasp.scene import GraspScene
from zerodex.grasp.support import SupportPlane
from zerodex.grasp.validation import ValidationProtocol, validate_grasp

#: Radii (m) the RH56 can wrap: below, the fingers meet before touching; above, they cannot reach round.
HANDLE_RADIUS_RANGE_M = (0.008, 0.06)
#: A region shorter than this along its axis (m) is no handle for a four-finger wrap.
MIN_HANDLE_EXTENT_M = 0.015
#: Quality above which a region counts as handle-like.
HANDLE_QUALITY = 0.5
#: The radial residual (as a fraction of the radius) at which the quality's fit factor reaches 0.
RESIDUAL_SCALE = 0.25
AZIMUTH_BINS = 12


@dataclass(frozen=True)
class CylinderFit:
    """A cylinder fitted to region points (object frame).

    axis_obj (3,) unit; centre_obj (3,) on the axis, at the middle of the region's extent;
    radius_m; extent_m along the axis; residual_m: RMS of |distance to axis| - radius;
    coverage: fraction of `AZIMUTH_BINS` azimuth sectors holding region points;
    quality in 0..1 (fit x radius in range x extent); handle_like: quality >= HANDLE_QUALITY.
    """

    axis_obj: np.ndarray
    centre_obj: np.ndarray
    radius_m: float
    extent_m: float
    residual_m: float
    coverage: float
    quality: float
    handle_like: bool

    def radial_obj(self, p_obj: np.ndarray) -> np.ndarray:
        """(N, 3) unit directions from the axis to `p_obj` (perpendicular to the axis)."""
        rel = np.atleast_2d(p_obj) - self.centre_obj
        rel = rel - np.outer(rel @ self.axis_obj, self.axis_obj)
        return rel / np.maximum(np.linalg.norm(rel, axis=1, keepdims=True), 1e-12)


def fit_cylinder(points_obj: np.ndarray, normals_obj: np.ndarray | None = None) -> CylinderFit:
    """Fit a cylinder to (N, 3) region points, with their (N, 3) outward normals when known.

    Axis: with normals, the direction least present among them (the smallest principal direction of
    the normals, which are perpendicular to a cylinder's axis); without, the points' first principal
    direction (PCA). Radius and axis position: an algebraic circle fit of the points projected along
    the axis. Quality: max(0, 1 - residual / (RESIDUAL_SCALE x radius)), times 0 when the radius is
    outside HANDLE_RADIUS_RANGE_M or the extent below MIN_HANDLE_EXTENT_M.
    """
    p = _points(points_obj, "region points")
    if len(p) < 6:
        raise GraspError(f"cylinder fit: need at least 6 region points, got {len(p)}")
    if normals_obj is not None:
        n = _points(normals_obj, "region normals")
        if n.shape != p.shape:
            raise GraspError(f"cylinder fit: {len(n)} normals for {len(p)} points")
        n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        w, V = np.linalg.eigh(n.T @ n)
        axis = V[:, 0]
    else:
        centred = p - p.mean(axis=0)
        w, V = np.linalg.eigh(centred.T @ centred)
        axis = V[:, 2]
    u = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    xy = np.stack([p @ u, p @ v], axis=1)
    A = np.column_stack([2 * xy, np.ones(len(p))])
    sol, *_ = np.linalg.lstsq(A, (xy ** 2).sum(axis=1), rcond=None)
    c2 = sol[:2]
    radius = float(np.sqrt(max(sol[2] + c2 @ c2, 1e-12)))
    r_pts = np.linalg.norm(xy - c2, axis=1)
    residual = float(np.sqrt(np.mean((r_pts - radius) ** 2)))
    t = p @ axis
    extent = float(t.max() - t.min())
    centre = c2[0] * u + c2[1] * v + 0.5 * (t.max() + t.min()) * axis
    az = np.arctan2(xy[:, 1] - c2[1], xy[:, 0] - c2[0])
    coverage = len(np.unique(np.floor((az + np.pi) / (2 * np.pi) * AZIMUTH_BINS))) / AZIMUTH_BINS
    fit = max(0.0, 1.0 - residual / (RESIDUAL_SCALE * radius))
    ok = HANDLE_RADIUS_RANGE_M[0] <= radius <= HANDLE_RADIUS_RANGE_M[1] and extent >= MIN_HANDLE_EXTENT_M
    quality = fit if ok else 0.0
    return CylinderFit(axis, centre, radius, extent, residual, coverage, quality, quality >= HANDLE_QUALITY)


#: A convex piece is a handle candidate when it holds at least this many region points and this
#: fraction of them (`handle_piece`).
PIECE_MIN_POINTS = 10
PIECE_MIN_FRACTION = 0.15
#: Surface samples of a piece's hull for its cylinder fit, and the |normal . axis| above which a
#: sample counts as an end cap (left out of the second fit).
PIECE_SAMPLES = 400
CAP_NORMAL_DOT = 0.5
#: A handle-like region whose cylinder is this many times wider than the handle-like piece under it
#: is an assembly of bars (a loop), not one handle: the piece is wrapped.
PIECE_RADIUS_RATIO = 1.5


@dataclass(frozen=True)
class HandlePiece:
    """A handle-like convex piece of the object under the region (`handle_piece`): which piece,
    the cylinder fitted to its hull's side surface, and which region points lie on it."""

    index: int
    fit: CylinderFit
    mask: np.ndarray


def handle_piece(hulls_obj: tuple, points_obj: np.ndarray, normals_obj: np.ndarray | None = None,
                 seed: int = 0) -> HandlePiece | None:
    """The handle-like convex piece under a region that as a whole is no cylinder (a pot's loop
    handle: two arms and a bar; a kettle's handle: a grip and two arms), or None.

    Each region point goes to the hull whose surface is nearest; every hull holding at least
    `PIECE_MIN_POINTS` points and `PIECE_MIN_FRACTION` of them is fitted (`fit_cylinder` on
    `PIECE_SAMPLES` area-weighted samples of the hull's surface, then again without the end caps);
    of the handle-like fits, the piece with the most region points wins. The fit uses the piece's
    whole known surface, not only the region points on it, so a region that covers one side of a
    bar still finds the bar's axis and radius."""
    import trimesh

    p = _points(points_obj, "region points")
    if len(hulls_obj) < 2 or len(p) < PIECE_MIN_POINTS:
        return None
    distance = np.stack([np.abs(trimesh.proximity.signed_distance(h, p)) for h in hulls_obj], axis=1)
    owner = distance.argmin(axis=1)
    counts = np.bincount(owner, minlength=len(hulls_obj))
    best: HandlePiece | None = None
    for k in np.argsort(-counts):
        if counts[k] < max(PIECE_MIN_POINTS, PIECE_MIN_FRACTION * len(p)):
            break
        hull = hulls_obj[k]
        samples, face = trimesh.sample.sample_surface(hull, PIECE_SAMPLES, seed=seed)
        normals = np.asarray(hull.face_normals[face])
        fit = fit_cylinder(np.asarray(samples), normals)
        side = np.abs(normals @ fit.axis_obj) < CAP_NORMAL_DOT
        if side.sum() >= 6:
            fit = fit_cylinder(np.asarray(samples)[side], normals[side])
        if fit.handle_like:
            best = HandlePiece(int(k), fit, owner == k)
            break
    return best


@dataclass(frozen=True)
class TemplateSettings:
    """The template's sampling grid and budget.

    surface_points: how many q near the region's centre (spread by farthest-point sampling among the
    region points within `central_band_m` of the centre along the axis); offsets_m: palm stand-off
    d; rotations_deg: turns of the lateral axis about n (each also mirrored, +180 degrees);
    thin_rotations_deg: the turns on a thin handle (handle-like, radius <= THIN_HANDLE_RADIUS_M);
    thumb_rotations_01: thumb opposition at the pregrasp (normalized); max_validations: how many
    candidates, best first, go through the physics validation (0: none). seat_palm: besides the fixed
    offsets, one more pose per surface point and turn with the palm seated on the object: backed off
    along n from d = 0 until the open hand clears the object by `seat_gap_m` (label "dseat").
    """

    surface_points: int = 6
    central_band_m: float = 0.02
    offsets_m: tuple[float, ...] = (0.0, 0.01, 0.02, 0.03)
    rotations_deg: tuple[float, ...] = (0.0, 30.0, 60.0, 90.0, 120.0, 150.0)
    thin_rotations_deg: tuple[float, ...] = (-15.0, 0.0, 15.0)
    mirrored: bool = True
    thumb_rotations_01: tuple[float, ...] = (0.3, 0.6, 1.0)
    max_pregrasp_penetration_m: float = 0.001
    seat_palm: bool = True
    seat_gap_m: float = 0.0005
    max_validations: int = 8
    closing: ClosingSettings = ClosingSettings()
    protocol: ValidationProtocol = ValidationProtocol()
    seed: int = 0


@dataclass(frozen=True)
class TemplateResult:
    """The sampler's output: the fit, the grasps (closed candidates, best first; the first
    `max_validations` carry their validation), and counts and times (s) of each stage
    (support_rejected: candidates whose open hand came closer to the support than its clearance;
    they count in `pregrasp_rejected` too)."""

    fit: CylinderFit
    grasps: tuple[Grasp, ...]
    poses_tried: int
    pregrasp_rejected: int
    generate_s: float
    validate_s: float
    support_rejected: int = 0

    @property
    def validated(self) -> tuple[Grasp, ...]:
        return tuple(g for g in self.grasps if g.validated)


def template_poses(fit: CylinderFit, points_obj: np.ndarray, normals_obj: np.ndarray | None,
                   settings: TemplateSettings = TemplateSettings()) -> list[tuple[np.ndarray, str]]:
    """Palm poses `T_obj_palm` of the template, each with a label ("q0 d10mm r30 m"), before the thumb
    choice. n is the cylinder's radial direction when the region is handle-like, else the point's normal."""
    p = _points(points_obj, "region points")
    t = (p - fit.centre_obj) @ fit.axis_obj
    band = np.flatnonzero(np.abs(t) <= settings.central_band_m)
    if len(band) == 0:
        band = np.argsort(np.abs(t))[:1]
    rng = np.random.default_rng(settings.seed)
    chosen = band[farthest_point_indices(p[band], min(settings.surface_points, len(band)), rng)]
    poses = []
    for i, j in enumerate(chosen):
        q = p[j]
        if fit.handle_like or normals_obj is None:
            n = fit.radial_obj(q)[0]
        else:
            n = np.asarray(normals_obj[j], dtype=np.float64)
            n = n / np.linalg.norm(n)
        z = -n
        y0 = fit.axis_obj - (fit.axis_obj @ z) * z
        if np.linalg.norm(y0) < 1e-6:  # normal along the axis (an end cap): any lateral direction
            y0 = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
        y0 /= np.linalg.norm(y0)
        x0 = np.cross(y0, z)
        rotations = settings.rotations_deg
        if fit.handle_like and fit.radius_m <= THIN_HANDLE_RADIUS_M:
            rotations = settings.thin_rotations_deg
        angles = list(rotations) + ([a + 180.0 for a in rotations] if settings.mirrored else [])
        for d in (*settings.offsets_m, *(("seat",) if settings.seat_palm else ())):
            for a in angles:
                c, s = np.cos(np.radians(a)), np.sin(np.radians(a))
                x = c * x0 - s * y0
                y = np.cross(z, x)
                T = np.eye(4)
                T[:3, 0], T[:3, 1], T[:3, 2] = x, y, z
                if d == "seat":  # placed at q; the sampler backs it off until the open hand clears the object
                    T[:3, 3] = q
                    poses.append((T, f"q{i} dseat r{a % 360:.0f}"))
                else:
                    T[:3, 3] = q + d * n
                    poses.append((T, f"q{i} d{d * 1000:.0f}mm r{a % 360:.0f}"))
    return poses


def sample_template_grasps(scene: GraspScene, points_obj: np.ndarray, normals_obj: np.ndarray | None = None,
                           settings: TemplateSettings = TemplateSettings(),
                           pose_filter: Callable[[np.ndarray], bool] | None = None,
                           support: SupportPlane | None = None, pieces: bool = True) -> TemplateResult:
    """Template grasps of `scene`'s object on the region (object frame), best first.

    Score of a closed candidate (`_score`): 2 when the thumb touches, plus the number of other fingers
    touching, plus the palm's seat (1 touching, falling linearly to 0 at 1 cm away), plus the thumb's
    opposition (0..1: minus the dot product of the object's normal at the thumb's contact with the
    mean normal at the other fingers' contacts), plus the balance (1 - the length of the mean of all
    contact normals, palm included: a wrap's normals cancel), plus the force-closure term (2 when the
    contacts are in force closure with mu 0.6, plus 10 x their epsilon metric, `quality.epsilon_metric`;
    computed only when the thumb and two other fingers touch), plus the region term (`region_term`: 2
    times the share of the contacts within 1 cm of the region's points), minus the penetration in cm;
    ties keep the sampling order. The terms are kept in `Grasp.energies`.

    pose_filter: called with each palm pose `T_obj_palm` before its fingers are closed; a pose it
    answers False for is skipped (the task pipeline drops poses the arm cannot take, such as a palm
    facing up from under the table). Skipped poses count in `pregrasp_rejected`.

    support: the surface under the object (the table); a candidate whose open hand at the
    pregrasp comes closer to it than its clearance is dropped (counted in `support_rejected` and
    `pregrasp_rejected`), and the fingers close onto it as onto a table top (`close_fingers`): one
    that reaches it before the object stops there, not touching.

    pieces: when the region as a whole is not handle-like, or its cylinder is wider than a thin
    handle while the handle-like convex piece under it (`handle_piece`) is a thin handle and more
    than `PIECE_RADIUS_RATIO` times narrower (a pot's loop handle fitted as one wide cylinder; not a
    crumpled ball whose pieces are as thick as itself), wrap that piece instead, on the region
    points lying on it.
    """
    t0 = time.perf_counter()
    region_tree = cKDTree(np.asarray(points_obj, dtype=np.float64))  # the whole region, even when a piece is wrapped
    fit = fit_cylinder(points_obj, normals_obj)
    if pieces and (not fit.handle_like or fit.radius_m > THIN_HANDLE_RADIUS_M):
        piece = handle_piece(scene.object.hulls_obj, points_obj, normals_obj, settings.seed)
        if piece is not None and (not fit.handle_like or (piece.fit.radius_m <= THIN_HANDLE_RADIUS_M
                                                          and fit.radius_m > PIECE_RADIUS_RATIO * piece.fit.radius_m)):
            fit = piece.fit
            points_obj = np.asarray(points_obj)[piece.mask]
            normals_obj = None if normals_obj is None else np.asarray(normals_obj)[piece.mask]
    vertices = np.concatenate([h.vertices for h in scene.object.hulls_obj])
    centre, size = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0)), scene.object.size_m
    candidates: list[Grasp] = []
    rejected = 0
    support_rejected = 0
    tried = 0
    for T, label in template_poses(fit, points_obj, normals_obj, settings):
        if "dseat" in label:
            T, back = _seat(scene, T, settings.seat_gap_m)
            if any(abs(-back - d) < SEAT_DUPLICATE_M for d in settings.offsets_m):
                continue  # the same pose as a fixed offset's
            label = label.replace("dseat", f"dseat{back * 1000:.1f}mm")
        if pose_filter is not None and not pose_filter(T):
            tried += len(settings.thumb_rotations_01)
            rejected += len(settings.thumb_rotations_01)
            continue
        for thumb in settings.thumb_rotations_01:
            tried += 1
            q_pre = command_from_normalized(np.array([0.0, 0.0, 0.0, 0.0, 0.0, thumb]))
            scene.set_grasp(T, q_pre)
            if min(scene.distances(distmax=0.01).values()) < -settings.max_pregrasp_penetration_m:
                rejected += 1
                continue
            if support is not None and not scene.hand_clears(support):
                rejected += 1
                support_rejected += 1
                continue
            closed = close_fingers(scene, T, q_pre, settings.closing, support)
            dist = scene.distances(distmax=0.01)
            contacts = tuple(_contacts(scene, dist))
            touching = [f for f in FINGER_NAMES if dist[f] <= settings.protocol.touch_tolerance_m]
            penetration = max(0.0, -min(dist.values()))
            terms = _score_terms(touching, dist["palm"], contacts, penetration, centre, size, settings.protocol)
            terms["region"] = region_term(region_tree, contacts)
            if fit.handle_like and fit.radius_m <= THIN_HANDLE_RADIUS_M:
                terms["wrap_axis"] = WRAP_AXIS_WEIGHT * abs(float(T[:3, 1] @ fit.axis_obj)) ** 8
            candidates.append(Grasp(scene.object.name, T, q_pre, closed.q_grasp_rad, closed.q_squeeze_rad, contacts,
                                    "template", float(sum(terms.values())), terms, None, f"{label} t{thumb:.1f}"))
    order = sorted(range(len(candidates)), key=lambda i: -candidates[i].score)
    ranked = [candidates[i] for i in order]
    t1 = time.perf_counter()
    out = []
    for i, g in enumerate(ranked):
        if i < settings.max_validations:
            g = g.with_validation(validate_grasp(scene, g.T_obj_palm, g.q_grasp_rad, g.q_squeeze_rad, settings.protocol))
        out.append(g)
    t2 = time.perf_counter()
    return TemplateResult(fit, tuple(out), tried, rejected, t1 - t0, t2 - t1, support_rejected)


PALM_SEAT_RANGE_M = 0.01
"""The palm's seat term falls from 1 (touching) to 0 at this distance from the object."""
SEAT_TRAVEL_M = 0.03
"""How far the seated pose may move from the surface point along the approach axis, either way (m)."""
SEAT_DUPLICATE_M = 0.0005
"""A seated pose this close to a fixed offset's pose is that pose again, and is not tried twice."""


#: Weight of the force-closure indicator and of the epsilon metric in the score.
FORCE_CLOSURE_BONUS = 2.0
EPSILON_WEIGHT = 10.0
#: Score of a candidate that meets the protocol's touch rule (the thumb and two other fingers within the
#: touch tolerance, no link deeper than the penetration limit): larger than every other term together
#: and than the task pipeline's arm prior (at most 2 x 1.5 either way), so such candidates rank first.
PROTOCOL_GATE = 20.0
#: A handle-like region of at most this radius (m) is a thin handle: its grasps are ranked by how well
#: the palm's lateral axis lies along the handle (`wrap_axis` = WRAP_AXIS_WEIGHT x |y_palm . axis|),
#: the power wrap whose four fingers and opposed thumb circle the handle (8th power: 30 degrees off
#: keeps a third). A diagonal wrap of a thin handle lets it spin about its own axis under the
#: protocol's torques (measured on the tuning hammers); a thin handle's turns are
#: `TemplateSettings.thin_rotations_deg` instead of `rotations_deg`.
THIN_HANDLE_RADIUS_M = 0.02
WRAP_AXIS_WEIGHT = 6.0
IN_REGION_M = 0.01
"""A contact this close to a region point lies in the region (the distance the grasp benchmark's
contact_in_region_frac uses too)."""
REGION_WEIGHT = 2.0
"""Weight of the region term: this times the share of a candidate's contacts in the region, so that
of two otherwise equal grasps the one touching the affordance region more ranks first (the one
weight tried, measured on the grasp library's tuning seeds 1 and 2 and the task tuning seeds,
docs/grasp.md)."""


def share_in_region(region_tree: cKDTree, contacts) -> float:
    """Share of `contacts` within IN_REGION_M of a point of the region's kd-tree (0 without contacts)."""
    if not contacts:
        return 0.0
    d, _ = region_tree.query(np.array([c.p_obj for c in contacts]))
    return float(np.mean(d <= IN_REGION_M))


def region_term(region_tree: cKDTree, contacts: tuple[GraspContact, ...]) -> float:
    """REGION_WEIGHT times the share of `contacts` in the region (`share_in_region`)."""
    return REGION_WEIGHT * share_in_region(region_tree, contacts)


def _score_terms(touching: list[str], palm_distance_m: float, contacts: tuple[GraspContact, ...], penetration_m: float,
                 centre_obj: np.ndarray, size_m: float,
                 protocol: ValidationProtocol = ValidationProtocol()) -> dict[str, float]:
    """The named terms of a candidate's score (their sum; kept in `Grasp.energies`). `gate` is
    PROTOCOL_GATE when the candidate meets the protocol's touch and penetration rules (a hard filter
    in effect: no other term can lift a candidate that fails them above one that meets them)."""
    n_others = sum(f != "thumb" for f in touching)
    meets = "thumb" in touching and n_others >= protocol.min_fingers_touching and penetration_m <= protocol.max_penetration_m
    terms = {"gate": PROTOCOL_GATE if meets else 0.0}
    terms["touch"] = (2.0 if "thumb" in touching else 0.0) + n_others
    terms["palm_seat"] = float(np.clip(1.0 - max(palm_distance_m, 0.0) / PALM_SEAT_RANGE_M, 0.0, 1.0))
    normals = {c.finger: np.asarray(c.n_obj) for c in contacts}
    others = [normals[f] for f in FINGER_NAMES if f != "thumb" and f in normals]
    terms["opposition"] = 0.0
    if "thumb" in normals and others:
        mean = np.mean(others, axis=0)
        if np.linalg.norm(mean) > 1e-9:
            terms["opposition"] = float(np.clip(-normals["thumb"] @ (mean / np.linalg.norm(mean)), 0.0, 1.0))
    # balance: the contact normals of a closed wrap cancel; a one-sided grip's do not
    terms["balance"] = 1.0 - float(np.linalg.norm(np.mean(list(normals.values()), axis=0))) if normals else 0.0
    eps = 0.0
    if "thumb" in touching and len(others) >= 2:  # the protocol's touch rule: others fail before any load
        eps = epsilon_metric(np.array([c.p_obj for c in contacts]), np.array([c.n_obj for c in contacts]), centre_obj,
                             size_m)
    terms["force_closure"] = FORCE_CLOSURE_BONUS * (eps > 0.0) + EPSILON_WEIGHT * eps
    terms["penetration"] = -100.0 * penetration_m
    return terms


def _seat(scene: GraspScene, T_obj_palm: np.ndarray, gap_m: float) -> tuple[np.ndarray, float]:
    """Move the palm along its approach axis from `T_obj_palm` (at the surface point) until the open
    hand's closest link is `gap_m` off the object: backed off (-z) when it starts inside, moved in (+z)
    when it starts clear (a concave region: a handle's inside), by at most `SEAT_TRAVEL_M`; two secant
    steps on the measured distance. Returns the pose and how far it was backed off (m, negative = in)."""
    q_open = command_from_normalized(np.zeros(6))
    back = 0.0
    for _ in range(2):
        T = T_obj_palm.copy()
        T[:3, 3] -= back * T_obj_palm[:3, 2]
        scene.set_grasp(T, q_open)
        back = float(np.clip(back + gap_m - min(scene.distances(distmax=0.05).values()), -SEAT_TRAVEL_M, SEAT_TRAVEL_M))
    T = T_obj_palm.copy()
    T[:3, 3] -= back * T_obj_palm[:3, 2]
    return T, back


def _contacts(scene: GraspScene, dist: dict[str, float]) -> list[GraspContact]:
    """The closest point pair of each finger (and the palm) within 2 mm of the object, on the object."""
    out = []
    fromto = np.zeros(6)
    for finger, gs in scene.finger_geoms.items():
        if dist[finger] > 0.002:
            continue
        best, best_ft = np.inf, None
        for g in gs:
            for o in scene.object_geoms:
                dd = mujoco.mj_geomDistance(scene.model, scene.data, int(g), int(o), 0.01, fromto)
                if dd < best:
                    best, best_ft = dd, fromto.copy()
        p_obj = best_ft[3:]
        n = best_ft[:3] - best_ft[3:]
        n = n / np.linalg.norm(n) if best > 1e-6 else -(n / max(np.linalg.norm(n), 1e-12))
        out.append(GraspContact(finger, tuple(p_obj), tuple(n), float(best)))
    return out


def _points(a: np.ndarray, what: str) -> np.ndarray:
    p = np.asarray(a, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or not np.all(np.isfinite(p)):
        raise GraspError(f"{what}: expected finite (N, 3) values, got shape {p.shape}")
    return p
