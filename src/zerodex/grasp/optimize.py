"""The affordance-aware grasp optimizer: B candidates at once, gradient descent on `energy.GraspEnergy`.

1. **Initialisation** around the region: B region points spread by farthest-point sampling; at each,
   n = the mean outward normal of the region points within `normal_radius_m` (unit); the palm's
   approach axis (+z) along -n tilted by up to `init_tilt_deg` in a random direction, turned
   uniformly about it, the palm origin at q + d n with d uniform in `init_offset_m` (outside the
   object); fingers at a uniform random opening in `init_close_01`, the thumb rotation uniform in
   `init_thumb_01` (normalized command).
2. **Descent**: x = (v, w, q6) per candidate; each iteration a trial step dx = -alpha P g (g the
   analytic gradient, P = diag(p_v I3, p_w I3, p_q I6) a fixed preconditioner for metres against
   radians), accepted when the energy falls by at least 1e-4 alpha g^T P g (Armijo); accepted:
   alpha x 1.5, else alpha x 0.5 and the candidate stays (a backtracking line search of one trial
   per iteration, so that every iteration is one batched evaluation). The pose is updated as
   p <- p + v, R <- exp([w]x) R.
3. **Closing**: the command is clipped to its limits; the pregrasp opens the five closing DoF by
   `pregrasp_open_rad` (the thumb rotation stays); a pregrasp with any link more than 1 mm inside
   the object (MuJoCo distance) is rejected; the rest are closed to contact and squeezed with
   `closing.close_fingers`, as the template's are.
4. **Ranking**: the template's score terms (touch, palm seat, opposition, balance, force closure,
   penetration; `template._score_terms`) plus, with the affordance on, `region` = 4 x the fraction of
   the closed grasp's contacts within 1 cm of a region point; the best `max_validations` go through
   `validate_grasp` (the fixed protocol).

Every grasp records the final energy terms (`E_<term>`, their weighted sum `E_total`), the score
terms, `contact_in_region_frac` and `penetration_m` (at the grasp, before the squeeze).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from zerodex.geometry.surface_sampling import farthest_point_indices
from zerodex.grasp.closing import ClosingSettings, close_fingers
from zerodex.grasp.energy import BatchedHand, EnergyWeights, GraspEnergy, ObjectSDF, exp_so3
from zerodex.grasp.errors import GraspError
from zerodex.grasp.grasp import Grasp
from zerodex.grasp.hand_model import FINGER_NAMES, HandModel, command_from_normalized, command_limits_rad
from zerodex.grasp.scene import GraspScene
from zerodex.grasp.support import SupportPlane
from zerodex.grasp.template import _contacts, _score_terms, share_in_region
from zerodex.grasp.validation import ValidationProtocol, validate_grasp

ARMIJO_C = 1e-4
#: Score of a grasp whose contacts all lie in the region (with the affordance on).
REGION_SCORE = 4.0


@dataclass(frozen=True)
class OptimizeSettings:
    """The optimizer's batch, schedule, initialisation and budget (see the module docstring).

    table_z_obj: the table plane's height in the object frame; "lowest" puts it at the object's
    lowest point (the object resting on its base, object frame z up, as library and known objects
    are); None: no table term.
    """

    batch_size: int = 64
    iterations: int = 60
    step_init: float = 0.002
    precondition: tuple[float, float, float] = (1.0, 30.0, 100.0)
    weights: EnergyWeights = EnergyWeights()
    use_affordance: bool = True
    init_offset_m: tuple[float, float] = (0.005, 0.025)
    init_tilt_deg: float = 20.0
    init_close_01: tuple[float, float] = (0.1, 0.4)
    init_thumb_01: tuple[float, float] = (0.3, 1.0)
    normal_radius_m: float = 0.015
    pregrasp_open_rad: float = 0.3
    max_pregrasp_penetration_m: float = 0.001
    table_z_obj: float | str | None = "lowest"
    sdf_cell_m: float = 0.003
    closing: ClosingSettings = ClosingSettings(coarse_steps=4, bisections=5)
    max_validations: int = 8
    protocol: ValidationProtocol = ValidationProtocol()
    seed: int = 0

    def __post_init__(self) -> None:
        if self.batch_size < 1 or self.iterations < 0:
            raise GraspError(f"optimize settings: batch_size >= 1 and iterations >= 0 needed, got "
                             f"{self.batch_size}, {self.iterations}")
        if not (self.step_init > 0 and min(self.precondition) > 0):
            raise GraspError(f"optimize settings: step_init and precondition must be positive, got "
                             f"{self.step_init}, {self.precondition}")
        if isinstance(self.table_z_obj, str) and self.table_z_obj != "lowest":
            raise GraspError(f"optimize settings: table_z_obj must be a height, 'lowest' or None, got {self.table_z_obj!r}")


@dataclass(frozen=True, eq=False)
class OptimizeResult:
    """The optimizer's output: grasps (closed candidates, best first, the first `max_validations`
    validated), counts, the energy of every candidate before and after the descent (B,), and times
    (s): generate_s = initialisation + descent + closing + ranking (before validation)."""

    grasps: tuple[Grasp, ...]
    candidates: int
    pregrasp_rejected: int
    energy_initial: np.ndarray
    energy_final: np.ndarray
    generate_s: float
    optimize_s: float
    close_s: float
    validate_s: float
    times: dict[str, float] = field(default_factory=dict)

    @property
    def candidates_per_s(self) -> float:
        return self.candidates / self.generate_s if self.generate_s > 0 else 0.0

    @property
    def validated(self) -> tuple[Grasp, ...]:
        return tuple(g for g in self.grasps if g.validated)


def initial_poses(region_points_obj: np.ndarray, region_normals_obj: np.ndarray, settings: OptimizeSettings,
                  rng: np.random.Generator, pose_filter: Callable[[np.ndarray], bool] | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(B, 4, 4) palm poses and (B, 6) commands around the region (step 1 of the module docstring).

    n at a point is the mean region normal within `normal_radius_m`, or the point's own normal where
    that mean cancels (a thin part's two faces: a wrapper's top and bottom). With `pose_filter`, each
    candidate's approach is drawn up to `INIT_TRIES` times until the filter allows it, from region
    points visited in farthest-point order (more of them than B); points whose draws are all refused
    (a wrapper's underside, a palm that would face up from the table) are skipped. When fewer than B
    poses are allowed the allowed ones are repeated with fresh turns (all refused: the unfiltered draws).
    """
    p = np.asarray(region_points_obj, dtype=np.float64)
    n = np.asarray(region_normals_obj, dtype=np.float64)
    B = settings.batch_size
    pool = farthest_point_indices(p, min(INIT_POOL * B, len(p)), rng)
    Ts, qs, fallback = [], [], []
    for j in pool:
        if len(Ts) >= B:
            break
        nj = _init_normal(p, n, j, settings.normal_radius_m)
        for _ in range(INIT_TRIES if pose_filter is not None else 1):
            T = _init_pose(p[j], nj, settings, rng)
            if pose_filter is None or pose_filter(T):
                Ts.append(T)
                break
        else:
            if len(fallback) < B:
                fallback.append(T)
        if pose_filter is None and len(Ts) >= min(B, len(p)):
            break
    if not Ts:
        Ts = fallback or [_init_pose(p[pool[0]], _init_normal(p, n, pool[0], settings.normal_radius_m), settings, rng)]
    k = len(Ts)
    while len(Ts) < B:  # repeat the allowed poses, each turned about its approach axis by a fresh angle
        T = Ts[len(Ts) % k].copy()
        a = rng.uniform(-np.pi / 6, np.pi / 6)
        T[:3, :3] = _rodrigues_np(T[:3, 2], a) @ T[:3, :3]
        if pose_filter is None or pose_filter(T):
            Ts.append(T)
        else:
            Ts.append(Ts[len(Ts) % k].copy())
    T = np.stack(Ts[:B])
    q = np.zeros((B, 6))
    for i in range(B):
        c = rng.uniform(*settings.init_close_01)
        q[i] = command_from_normalized(np.array([c, c, c, c, c, rng.uniform(*settings.init_thumb_01)]))
    return T, q


#: Region points visited for initial poses, as a multiple of the batch size (with a pose filter).
INIT_POOL = 4
#: Draws of tilt and turn per region point before the point is given up (with a pose filter).
INIT_TRIES = 6


def _init_normal(p: np.ndarray, n: np.ndarray, j: int, radius_m: float) -> np.ndarray:
    near = np.linalg.norm(p - p[j], axis=1) < radius_m
    s = n[near].sum(axis=0)
    if np.linalg.norm(s) > 0.5 * near.sum():
        return s / np.linalg.norm(s)
    return n[j] / np.linalg.norm(n[j])


def _init_pose(q: np.ndarray, nj: np.ndarray, settings: OptimizeSettings, rng: np.random.Generator) -> np.ndarray:
    z = -nj
    tilt = np.radians(settings.init_tilt_deg) * np.sqrt(rng.random())
    t_dir = _perpendicular(z, rng)
    z = np.cos(tilt) * z + np.sin(tilt) * t_dir
    x = _perpendicular(z, rng)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, y, z
    T[:3, 3] = q + rng.uniform(*settings.init_offset_m) * nj
    return T


def _rodrigues_np(axis: np.ndarray, angle: float) -> np.ndarray:
    return exp_so3((np.asarray(axis, dtype=np.float64) * angle)[None])[0]


def descend(energy: GraspEnergy, T0: np.ndarray, q0: np.ndarray, settings: OptimizeSettings) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Gradient descent with a per-candidate backtracking step (step 2). Returns the final poses,
    commands, and the energies before and after."""
    T, q = T0.copy(), q0.copy()
    ev = energy(T, q)
    e0 = ev.total.copy()
    B = len(T)
    alpha = np.full(B, settings.step_init)
    P = np.repeat(np.array(settings.precondition), [3, 3, 6])
    for _ in range(settings.iterations):
        g = ev.gradient
        dx = -alpha[:, None] * P * g
        T2, q2 = apply_step(T, q, dx)
        ev2 = energy(T2, q2)
        ok = ev2.total <= ev.total - ARMIJO_C * alpha * np.einsum("bi,bi->b", g * P, g)
        T[ok], q[ok] = T2[ok], q2[ok]
        alpha = np.where(ok, alpha * 1.5, alpha * 0.5)
        ev = _merge(ev, ev2, ok)
    return T, q, e0, ev.total


def apply_step(T: np.ndarray, q: np.ndarray, dx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """p <- p + v, R <- exp([w]x) R, q6 <- q6 + dq for (B, 12) steps dx = (v, w, dq)."""
    T2 = T.copy()
    T2[:, :3, 3] += dx[:, :3]
    T2[:, :3, :3] = exp_so3(dx[:, 3:6]) @ T[:, :3, :3]
    return T2, q + dx[:, 6:]


def _merge(a, b, take_b: np.ndarray):
    from zerodex.grasp.energy import Evaluation

    def pick(x, y):
        return np.where(take_b.reshape((-1,) + (1,) * (x.ndim - 1)), y, x)

    return Evaluation(pick(a.total, b.total), {k: pick(a.terms[k], b.terms[k]) for k in a.terms},
                      pick(a.gradient, b.gradient), pick(a.contacts, b.contacts), pick(a.contact_normals, b.contact_normals),
                      pick(a.contact_sdf, b.contact_sdf))


def optimize_grasps(scene: GraspScene, region_points_obj: np.ndarray, region_normals_obj: np.ndarray,
                    settings: OptimizeSettings = OptimizeSettings(),
                    pose_filter: Callable[[np.ndarray], bool] | None = None,
                    support: SupportPlane | None = None) -> OptimizeResult:
    """Affordance-aware grasps of `scene`'s object on the region ((N, 3) points, outward normals,
    object frame), best first. pose_filter: a palm pose `T_obj_palm` it answers False for is not
    started from (initialisation) and not closed after the descent (counted in `pregrasp_rejected`).
    support: the surface under the object; when given (and horizontal in the object frame within
    8 degrees) the table term's plane is its plane raised by its clearance, a candidate whose open
    hand comes closer to it than the clearance is dropped (`pregrasp_rejected`), and the fingers
    close onto it as onto a table top (`close_fingers`)."""
    t0 = time.perf_counter()
    p = np.asarray(region_points_obj, dtype=np.float64)
    n = np.asarray(region_normals_obj, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) == 0 or n.shape != p.shape or not (np.all(np.isfinite(p)) and np.all(np.isfinite(n))):
        raise GraspError(f"optimizer: region points and normals must be finite (N, 3) arrays, got {p.shape} and {n.shape}")
    n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    rng = np.random.default_rng(settings.seed)
    obj = scene.object
    table = settings.table_z_obj
    if table == "lowest":
        table = float(min(h.vertices[:, 2].min() for h in obj.hulls_obj))
    if support is not None and support.normal_obj[2] >= np.cos(np.radians(8.0)):
        table = support.offset_m / support.normal_obj[2] + support.clearance_m
    hand = _batched_hand(scene.hand)
    sdf = ObjectSDF.build(obj, cell_m=settings.sdf_cell_m)
    energy = GraspEnergy(hand, obj, p, n, settings.weights, settings.use_affordance, table, sdf)
    T0, q0 = initial_poses(p, n, settings, rng, pose_filter)
    t1 = time.perf_counter()
    T, q, e0, e1 = descend(energy, T0, q0, settings)
    lim = command_limits_rad()
    q = np.clip(q, lim[:, 0], lim[:, 1])
    final = energy(T, q, gradient=False)
    t2 = time.perf_counter()
    vertices = np.concatenate([h.vertices for h in obj.hulls_obj])
    centre, size = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0)), obj.size_m
    candidates: list[Grasp] = []
    rejected = 0
    for i in range(len(T)):
        if pose_filter is not None and not pose_filter(T[i]):
            rejected += 1
            continue
        q_pre = q[i].copy()
        q_pre[:5] = np.maximum(q_pre[:5] - settings.pregrasp_open_rad, lim[:5, 0])
        scene.set_grasp(T[i], q_pre)
        if min(scene.distances(distmax=0.01).values()) < -settings.max_pregrasp_penetration_m:
            rejected += 1
            continue
        if support is not None and not scene.hand_clears(support):
            rejected += 1
            continue
        closed = close_fingers(scene, T[i], q_pre, settings.closing, support)
        dist = scene.distances(distmax=0.01)
        contacts = tuple(_contacts(scene, dist))
        touching = [f for f in FINGER_NAMES if dist[f] <= settings.protocol.touch_tolerance_m]
        penetration = max(0.0, -min(dist.values()))
        terms = _score_terms(touching, dist["palm"], contacts, penetration, centre, size, settings.protocol)
        in_region = contact_in_region_frac(energy, contacts)
        if settings.use_affordance:
            terms["region"] = REGION_SCORE * in_region
        energies = dict(terms)
        energies.update({f"E_{k}": float(v[i]) for k, v in final.terms.items()})
        energies["E_total"] = float(final.total[i])
        energies["contact_in_region_frac"] = in_region
        energies["penetration_m"] = penetration
        candidates.append(Grasp(obj.name, T[i], q_pre, closed.q_grasp_rad, closed.q_squeeze_rad, contacts, "optimize",
                                float(sum(terms.values())), energies, None, f"opt{i}"))
    order = sorted(range(len(candidates)), key=lambda k: -candidates[k].score)
    ranked = [candidates[k] for k in order]
    t3 = time.perf_counter()
    out = []
    for k, g in enumerate(ranked):
        if k < settings.max_validations:
            g = g.with_validation(validate_grasp(scene, g.T_obj_palm, g.q_grasp_rad, g.q_squeeze_rad, settings.protocol))
        out.append(g)
    t4 = time.perf_counter()
    return OptimizeResult(tuple(out), len(candidates), rejected, e0, e1, t3 - t0, t2 - t1, t3 - t2, t4 - t3,
                          {"setup_s": t1 - t0, "optimize_s": t2 - t1, "close_s": t3 - t2, "validate_s": t4 - t3})


def contact_in_region_frac(energy: GraspEnergy, contacts) -> float:
    """Fraction of the contacts within `template.IN_REGION_M` of a region point (0 when there are none)."""
    return share_in_region(energy.tree, contacts)


_HANDS: dict[int, BatchedHand] = {}


def _batched_hand(hand: HandModel) -> BatchedHand:
    """One `BatchedHand` per hand model (its surface samples are drawn once)."""
    key = id(hand)
    if key not in _HANDS:
        _HANDS[key] = BatchedHand(hand)
    return _HANDS[key]


def _perpendicular(z: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A uniformly random unit vector perpendicular to unit z."""
    a = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(z, a)
    t = rng.uniform(0, 2 * np.pi)
    return np.cos(t) * a + np.sin(t) * b
