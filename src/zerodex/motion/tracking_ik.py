"""Tracking IK: a joint trajectory whose palm follows a sequence of poses, or why there is none.

`track_palm_poses(model, T_world_palm_traj, dt_s, q_seed_rad, mode)` runs warm-started
differential IK with mink (a frame task on the palm site, a light posture task towards the seed,
the joint position limits) waypoint by waypoint. The result is feasible when every waypoint is
reached within `TrackingTolerances` (5 mm, 3 degrees by default), no joint limit or collision is
violated (re-checked with the planning model's collision query, between waypoints too), and,
for a binding segment, the joint steps stay within the velocity limits at the given rate.

Early rejection: the first, middle and last waypoints are solved alone (from the seed) before the
rest, so an unreachable end is found in three solves instead of a hundred.

Branches: a cold solve that misses restarts from other configurations (`_Solver._restarts`); a
chain that fails past its first waypoint is tracked again from the first waypoint's other
solutions (the same restarts), since the branch the first waypoint lands on decides whether an
elbow or a wrist meets its limit later.

A waypoint that is not reached is classified by solving it again: reached without the joint
limits -> `joint_limit`; missed by under 5 cm with the palm Jacobian nearly rank deficient ->
`singular`; else `unreachable`. A solve stops early once it stalls (under 1 % progress in 10
iterations), so an unreachable pose costs tens of iterations, not the cap.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import mink
import numpy as np

from zerodex.motion.errors import MotionError
from zerodex.motion.infeasible import Infeasible
from zerodex.motion.robot_model import ROBOT_PREFIX, CollisionMode, PlanningModel
from zerodex.robot import PALM_SITE


@dataclass(frozen=True)
class TrackingTolerances:
    """How close a waypoint must be reached, and the IK's effort per waypoint.

    position_m, orientation_rad     largest palm position / orientation error of a reached waypoint
    max_joint_step_rad              largest joint change between two waypoints of a free segment
                                    (a bigger one means the IK switched branches)
    collision_step_rad              joint-space resolution of the collision check between waypoints
                                    (coarse: a plan re-checks its timed trajectory densely)
    iterations, seed_iterations     IK iterations per warm-started waypoint / per cold solve
    singular_sigma                  smallest singular value of the palm Jacobian that is not singular
    """

    position_m: float = 0.005
    orientation_rad: float = math.radians(3.0)
    max_joint_step_rad: float = 0.5
    collision_step_rad: float = 0.05
    iterations: int = 20
    seed_iterations: int = 300
    singular_sigma: float = 0.02

    def __post_init__(self) -> None:
        if min(self.position_m, self.orientation_rad, self.max_joint_step_rad, self.collision_step_rad) <= 0:
            raise MotionError("tracking tolerances must be positive")
        if self.iterations < 1 or self.seed_iterations < 1:
            raise MotionError("tracking tolerances: iteration counts must be at least 1")


@dataclass(frozen=True)
class JointTrajectory:
    """A tracked joint trajectory sampled at the targets' rate.

    t_s (T,), q_rad (T, 7) arm angles, position_error_m (T,), orientation_error_rad (T,).
    """

    t_s: np.ndarray
    q_rad: np.ndarray
    position_error_m: np.ndarray
    orientation_error_rad: np.ndarray

    def __post_init__(self) -> None:
        q = np.asarray(self.q_rad, dtype=np.float64)
        n = len(q)
        if q.ndim != 2 or q.shape[1] != 7 or n == 0:
            raise MotionError(f"joint trajectory: q_rad must be (T, 7) with T >= 1, got {q.shape}")
        for name in ("t_s", "position_error_m", "orientation_error_rad"):
            v = np.asarray(getattr(self, name), dtype=np.float64)
            if v.shape != (n,):
                raise MotionError(f"joint trajectory: {name} must have shape ({n},), got {v.shape}")
            object.__setattr__(self, name, v)
        object.__setattr__(self, "q_rad", q)


def track_palm_poses(
    model: PlanningModel,
    T_world_palm_traj: np.ndarray,
    dt_s: float,
    q_seed_rad: np.ndarray,
    mode: CollisionMode | None = None,
    binding: bool | tuple[int, int] = False,
    tolerances: TrackingTolerances = TrackingTolerances(),
    early_rejection: bool = True,
    start_at_seed: bool = False,
) -> JointTrajectory | Infeasible:
    """Track (T, 4, 4) palm poses sampled every `dt_s` seconds, starting the IK at `q_seed_rad` (7,).

    `binding`: the segment's timing is the skill's; joint steps faster than the velocity limits
    make it `too_fast` (a free segment is re-timed later, so only its path must exist). A
    (start, stop) pair makes only the steps between samples start..stop-1 binding.
    `start_at_seed`: the first pose is already reached at `q_seed_rad` and the trajectory must
    start there (an approach that ends where the grasp's carry begins): no cold solve, no other
    solution for a colliding first waypoint and no other branch (no early rejection either: the
    first waypoint is known); failing from there is failing.
    Returns the trajectory, or the first failure (the early-rejection waypoints come first).
    """
    targets = _check_poses(T_world_palm_traj)
    if not dt_s > 0:
        raise MotionError(f"tracking: dt_s must be positive, got {dt_s}")
    q_seed = _check_q(model, q_seed_rad, "q_seed_rad")
    mode = model.default_mode() if mode is None else mode
    solver = _solver_for(model)
    n = len(targets)
    if binding is True:
        bind_lo, bind_hi = 0, n
    elif binding is False or binding is None:
        bind_lo, bind_hi = 0, 0
    else:
        bind_lo, bind_hi = (int(v) for v in binding)

    if start_at_seed:
        pos_err, rot_err = pose_errors(model.T_world_palm(q_seed), targets[0])
        return _chain(model, solver, targets, dt_s, q_seed, (q_seed.copy(), pos_err, rot_err), mode, tolerances,
                      bind_lo, bind_hi)
    start_at: tuple[np.ndarray, float, float] | None = None
    if early_rejection and n > 2:
        for k in sorted({0, n // 2, n - 1}):
            solved, failure = _cold_solve_free(model, solver, targets[k], q_seed, k, mode, tolerances)
            if failure is not None:
                return failure
            if k == 0:
                start_at = solved  # the chain starts where the check ended
    elif n >= 1:
        start_at, _ = _cold_solve_free(model, solver, targets[0], q_seed, 0, mode, tolerances)

    first = _chain(model, solver, targets, dt_s, q_seed, start_at, mode, tolerances, bind_lo, bind_hi)
    if not isinstance(first, Infeasible) or first.waypoint in (None, 0) or first.kind not in BRANCH_RETRY_REASONS:
        return first
    # The chain got stuck on the way from the branch its first waypoint chose: track again from the
    # first waypoint's other solutions (the cold solve's restarts), first success wins.
    tried: list[np.ndarray] = []
    for start in solver._restarts(targets[0], q_seed):
        q0, pos_err, rot_err = solver._cold_once(targets[0], start, tolerances)
        if not (pos_err <= tolerances.position_m and rot_err <= tolerances.orientation_rad):
            continue
        if any(float(np.max(np.abs(q0 - t))) < BRANCH_DISTINCT_RAD for t in tried):
            continue
        tried.append(q0)
        again = _chain(model, solver, targets, dt_s, q_seed, (q0, pos_err, rot_err), mode, tolerances, bind_lo, bind_hi)
        if not isinstance(again, Infeasible):
            solver.branch_retries_used += 1
            return again
    return first


def _cold_solve_free(model: PlanningModel, solver: "_Solver", T_target: np.ndarray, q_seed: np.ndarray, k: int,
                     mode: CollisionMode, tol: TrackingTolerances) -> tuple[tuple[np.ndarray, float, float], Infeasible | None]:
    """Cold-solve waypoint `k`: (q, position error, orientation error) and its failure (None when
    reached). A solution that collides is replaced by a collision-free one of the arm's other
    solutions for the pose when there is one (`_collision_free_solution`)."""
    q, pos_err, rot_err = solver.cold_solve(T_target, q_seed, tol)
    failure = _waypoint_failure(model, solver, T_target, q_seed, q, pos_err, rot_err, k, mode, tol)
    if failure is not None and failure.kind == "collision":
        other = _collision_free_solution(model, solver, T_target, q_seed, mode, tol)
        if other is not None:
            return other, None
    return (q, pos_err, rot_err), failure


def _collision_free_solution(model: PlanningModel, solver: "_Solver", T_target: np.ndarray, q_seed: np.ndarray,
                             mode: CollisionMode, tol: TrackingTolerances) -> tuple[np.ndarray, float, float] | None:
    """A configuration reaching `T_target` within the limits and free of collision, from the cold
    solve's restarts and `COLLISION_RESTARTS` more draws (the 7-joint arm reaches most palm poses
    with its elbow anywhere on a circle: a forearm on the kettle at one elbow angle clears it at
    another), or None. The solution found and the restarts are tried in that order."""
    for start in solver._restarts(T_target, q_seed) + solver.collision_starts:
        q, pos_err, rot_err = solver._cold_once(T_target, start, tol)
        if pos_err <= tol.position_m and rot_err <= tol.orientation_rad and model.limits.first_violation(q) is None \
                and model.first_collision(q, mode) is None:
            solver.collision_restarts_used += 1
            return q, pos_err, rot_err
    return None


COLLISION_RESTARTS = 8
"""Extra starts (fixed draws inside the joint limits) when the solution for a waypoint collides."""


BRANCH_RETRY_REASONS = ("unreachable", "singular", "joint_limit", "too_fast", "collision")
"""Failures past the first waypoint that another branch of the first waypoint may avoid (an elbow
that ends on a joint limit, a wrist that must spin too fast, a forearm that sweeps the table)."""
BRANCH_DISTINCT_RAD = 0.1
"""First-waypoint solutions closer than this (largest joint difference) are the same branch."""


def _chain(model: PlanningModel, solver: "_Solver", targets: np.ndarray, dt_s: float, q_seed: np.ndarray,
           first: tuple[np.ndarray, float, float] | None, mode: CollisionMode, tolerances: TrackingTolerances,
           bind_lo: int, bind_hi: int) -> JointTrajectory | Infeasible:
    """Warm-started tracking of every waypoint; the first from a cold solve at `q_seed`, or `first`
    (q, position error, orientation error) when given."""
    n = len(targets)
    qs = np.zeros((n, 7))
    pos_errs = np.zeros(n)
    rot_errs = np.zeros(n)
    q_prev = q_seed
    q_before = None
    lo, hi = model.limits.lower_rad, model.limits.upper_rad
    for k in range(n):
        iters = tolerances.seed_iterations if k == 0 else tolerances.iterations
        # Warm start at the constant-velocity prediction: one QP step then usually suffices.
        start = q_prev if q_before is None else np.minimum(np.maximum(2 * q_prev - q_before, lo), hi)
        if k == 0:
            q, pos_err, rot_err = first if first is not None else solver.cold_solve(targets[k], start, tolerances)
        else:
            fast = solver.fast_solve(targets[k], start, FAST_STEPS, tolerances)
            q, pos_err, rot_err = fast if fast is not None else solver.solve(targets[k], start, iters, tolerances)
        if not (pos_err <= tolerances.position_m and rot_err <= tolerances.orientation_rad) and k > 0:
            # A warm start that lags (fast target) gets the full effort before it is rejected.
            q, pos_err, rot_err = solver.solve(targets[k], q, tolerances.seed_iterations, tolerances)
        failure = _waypoint_failure(model, solver, targets[k], q_prev, q, pos_err, rot_err, k, mode, tolerances)
        if failure is not None:
            return failure
        if k > 0:
            step = np.abs(q - q_prev)
            if bind_lo < k < bind_hi and np.any(step / dt_s > model.limits.velocity_rad_s * (1 + 1e-9)):
                j = int(np.argmax(step / dt_s / model.limits.velocity_rad_s))
                return Infeasible(
                    "too_fast", k,
                    detail=f"joint{j + 1} needs {step[j] / dt_s:.2f} rad/s (limit {model.limits.velocity_rad_s[j]:.2f})",
                )
            if float(np.max(step)) > tolerances.max_joint_step_rad:
                return Infeasible("singular", k, detail=f"joint step {float(np.max(step)):.2f} rad: the IK switched branches")
            hit = _first_collision_between(model, q_prev, q, mode, tolerances.collision_step_rad)
            if hit is not None:
                return Infeasible(hit, k, detail="between waypoints")
        qs[k], pos_errs[k], rot_errs[k] = q, pos_err, rot_err
        q_before, q_prev = q_prev if k > 0 else None, q
    return JointTrajectory(np.arange(n) * dt_s, qs, pos_errs, rot_errs)


def solve_palm_pose(
    model: PlanningModel,
    T_world_palm: np.ndarray,
    q_seed_rad: np.ndarray,
    mode: CollisionMode | None = None,
    tolerances: TrackingTolerances = TrackingTolerances(),
) -> np.ndarray | Infeasible:
    """One pose: the (7,) arm configuration reaching it (collision-free under `mode`), or why not."""
    result = track_palm_poses(
        model, np.asarray(T_world_palm)[None], 1.0, q_seed_rad, mode, tolerances=tolerances, early_rejection=False
    )
    return result if isinstance(result, Infeasible) else result.q_rad[0]


def pose_errors(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """Position (m) and rotation angle (rad) between two 4x4 poses."""
    dp = float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3]))
    cos = (np.trace(T_a[:3, :3].T @ T_b[:3, :3]) - 1.0) / 2.0
    return dp, float(math.acos(max(-1.0, min(1.0, cos))))


FAST_STEPS = 4
"""Damped least-squares steps a warm-started waypoint gets before mink's QP takes over."""
FAST_SHARE = 0.05
"""The fast steps stop within this share of the tolerances (tighter than the QP's fifth: a
path that zigzags inside the tolerances makes the re-timed trajectory jerky)."""
COLD_FAST_STEPS = 40
"""Damped least-squares steps a cold solve (first, middle, last waypoint) gets before mink's QP."""
COLD_RANDOM_RESTARTS = 2
"""Fixed random starts a cold solve tries after its informed restarts (`_Solver._restarts`)."""
SINGULAR_NEAR_MISS_M = 0.05
"""A waypoint missed by more than this is `unreachable` whatever the Jacobian (a fully stretched
arm, reaching for a point beyond its reach, is singular as well)."""
STALL_WINDOW = 10
"""Iterations over which a solve must keep improving (an unreachable pose stalls at a residual)."""
STALL_METRES_PER_RAD = 0.1
"""Weight of the rotation error against the position error when judging a stall (m per rad)."""


class _Solver:
    """mink's configuration and tasks for one planning model, reused across calls."""

    def __init__(self, model: PlanningModel):
        self.pm = model
        m = model.model
        self.configuration = mink.Configuration(m)
        self.frame = mink.FrameTask(
            ROBOT_PREFIX + PALM_SITE, "site", position_cost=1.0, orientation_cost=0.5, lm_damping=1e-3
        )
        self.posture = mink.PostureTask(m, cost=1e-3)
        self.with_limits = [mink.ConfigurationLimit(m)]
        self.q_full = self.configuration.q.copy()
        self.ik_dt = 1.0
        # The fast step's buffers: the palm Jacobian (6, nv), the residual weights (mink's costs).
        self._jac = np.zeros((6, m.nv))
        self._weights = np.array([1.0, 1.0, 1.0, 0.5, 0.5, 0.5])
        self._quat_cur, self._quat_tgt, self._rot_err = np.zeros(4), np.zeros(4), np.zeros(3)
        self.fast_steps = self.qp_steps = 0
        self.restarts_used = 0
        self.branch_retries_used = 0
        rng = np.random.default_rng(0)
        lo, hi = model.limits.lower_rad, model.limits.upper_rad
        self._random_starts = [rng.uniform(np.maximum(lo, -math.pi), np.minimum(hi, math.pi))
                               for _ in range(COLD_RANDOM_RESTARTS)]
        self.collision_starts = [rng.uniform(np.maximum(lo, -math.pi), np.minimum(hi, math.pi))
                                 for _ in range(COLLISION_RESTARTS)]
        self.collision_restarts_used = 0

    def cold_solve(
        self, T_target: np.ndarray, q_start: np.ndarray, tol: TrackingTolerances,
    ) -> tuple[np.ndarray, float, float]:
        """A solve from far away: damped least squares first (COLD_FAST_STEPS), mink's QP with
        `tol.seed_iterations` when that does not converge; when the pose is still missed, the same
        from each of `_restarts` until one reaches it (else the closest miss)."""
        best = self._cold_once(T_target, q_start, tol)
        if best[1] <= tol.position_m and best[2] <= tol.orientation_rad:
            return best
        for q_restart in self._restarts(T_target, q_start):
            q, pos_err, rot_err = self._cold_once(T_target, q_restart, tol)
            if pos_err <= tol.position_m and rot_err <= tol.orientation_rad:
                self.restarts_used += 1
                return q, pos_err, rot_err
            if pos_err + STALL_METRES_PER_RAD * rot_err < best[1] + STALL_METRES_PER_RAD * best[2]:
                best = (q, pos_err, rot_err)
        return best

    def _cold_once(self, T_target: np.ndarray, q_start: np.ndarray, tol: TrackingTolerances) -> tuple[np.ndarray, float, float]:
        fast = self.fast_solve(T_target, q_start, COLD_FAST_STEPS, tol)
        return fast if fast is not None else self.solve(T_target, q_start, tol.seed_iterations, tol)

    def _restarts(self, T_target: np.ndarray, q_start: np.ndarray) -> list[np.ndarray]:
        """Other starts for a cold solve that missed (a local minimum of the damped steps): the start
        with joint 1 turned to face the target, the same with the wrist (joint 7) turned half a
        revolution, and `COLD_RANDOM_RESTARTS` fixed draws inside the joint limits."""
        lo, hi = self.pm.limits.lower_rad, self.pm.limits.upper_rad
        base = self.pm.T_world_base
        rel = base[:3, :3].T @ (T_target[:3, 3] - base[:3, 3])
        facing = np.array(q_start, dtype=np.float64)
        facing[0] = np.clip(math.atan2(rel[1], rel[0]), lo[0], hi[0])
        flipped = facing.copy()
        flipped[6] = flipped[6] - math.pi if flipped[6] - math.pi >= lo[6] else flipped[6] + math.pi
        flipped[6] = np.clip(flipped[6], lo[6], hi[6])
        return [facing, flipped, *self._random_starts]

    def fast_solve(
        self, T_target: np.ndarray, q_start: np.ndarray, iterations: int, tol: TrackingTolerances,
    ) -> tuple[np.ndarray, float, float] | None:
        """Damped least-squares steps on the same frame task (position cost 1, orientation 0.5,
        the same Levenberg-Marquardt damping), each clipped into the joint limits, for a
        warm-started waypoint; None when it does not get within FAST_SHARE of the tolerances in
        `iterations` steps (the caller then runs mink's QP)."""
        import mujoco

        pm = self.pm
        m, data = pm.model, self.configuration.data
        adr, dof, sid = pm.arm_qpos_adr, pm.arm_dof_adr, pm.palm_site_id
        lo, hi = pm.limits.lower_rad, pm.limits.upper_rad
        q = np.minimum(np.maximum(np.asarray(q_start, dtype=np.float64), lo), hi)
        mujoco.mju_mat2Quat(self._quat_tgt, np.ascontiguousarray(T_target[:3, :3]).reshape(9))
        p_tgt = T_target[:3, 3]
        w = self._weights
        err = np.zeros(6)
        for _ in range(iterations + 1):
            data.qpos[adr] = q  # only the arm moves the palm
            mujoco.mj_kinematics(m, data)
            err[:3] = p_tgt - data.site_xpos[sid]
            mujoco.mju_mat2Quat(self._quat_cur, data.site_xmat[sid])
            mujoco.mju_subQuat(self._rot_err, self._quat_tgt, self._quat_cur)  # in the palm frame
            err[3:] = data.site_xmat[sid].reshape(3, 3) @ self._rot_err
            pos_err = math.sqrt(float(err[:3] @ err[:3]))
            rot_err = math.sqrt(float(err[3:] @ err[3:]))
            if pos_err <= FAST_SHARE * tol.position_m and rot_err <= FAST_SHARE * tol.orientation_rad:
                return q, pos_err, rot_err
            mujoco.mj_comPos(m, data)
            mujoco.mj_jacSite(m, data, self._jac[:3], self._jac[3:], sid)
            J = self._jac[:, dof] * w[:, None]
            e = err * w
            damping = 1e-3 * float(e @ e) + 1e-9
            A = J.T @ J
            A.flat[::len(dof) + 1] += damping
            dq = np.linalg.solve(A, J.T @ e)
            q = np.minimum(np.maximum(q + dq, lo), hi)
            self.fast_steps += 1
        return None

    def solve(
        self, T_target: np.ndarray, q_start: np.ndarray, iterations: int, tol: TrackingTolerances,
        use_limits: bool = True,
    ) -> tuple[np.ndarray, float, float]:
        adr = self.pm.arm_qpos_adr
        q_full = self.q_full.copy()
        q_full[adr] = q_start
        self.configuration.update(q_full)
        self.frame.set_target(mink.SE3.from_matrix(T_target))
        self.posture.set_target(q_full)
        limits = self.with_limits if use_limits else []
        pos_err = rot_err = math.inf
        history: list[float] = []
        for i in range(iterations):
            pos_err, rot_err = self._errors(T_target)
            if pos_err <= 0.2 * tol.position_m and rot_err <= 0.2 * tol.orientation_rad:
                break
            # Stalled: the combined error fell by under 1 % over the last STALL_WINDOW iterations.
            history.append(pos_err + STALL_METRES_PER_RAD * rot_err)
            if i >= STALL_WINDOW and history[-1] > 0.99 * history[-1 - STALL_WINDOW]:
                break
            v = mink.solve_ik(self.configuration, [self.frame, self.posture], self.ik_dt, "daqp", 1e-6, limits=limits)
            self.configuration.integrate_inplace(v, self.ik_dt)
        pos_err, rot_err = self._errors(T_target)
        return self.configuration.q[adr].copy(), pos_err, rot_err

    def jacobian_sigma_min(self) -> float:
        J = self.configuration.get_frame_jacobian(ROBOT_PREFIX + PALM_SITE, "site")[:, self.pm.arm_dof_adr]
        return float(np.linalg.svd(J, compute_uv=False)[-1])

    def _errors(self, T_target: np.ndarray) -> tuple[float, float]:
        data = self.configuration.data
        sid = self.pm.palm_site_id
        dp = data.site_xpos[sid] - T_target[:3, 3]
        R = data.site_xmat[sid]
        Rt = T_target[:3, :3]
        cos = 0.5 * (R[0] * Rt[0, 0] + R[1] * Rt[0, 1] + R[2] * Rt[0, 2] + R[3] * Rt[1, 0] + R[4] * Rt[1, 1]
                     + R[5] * Rt[1, 2] + R[6] * Rt[2, 0] + R[7] * Rt[2, 1] + R[8] * Rt[2, 2] - 1.0)
        return math.sqrt(float(dp @ dp)), math.acos(max(-1.0, min(1.0, cos)))


_SOLVERS: "weakref.WeakKeyDictionary[PlanningModel, _Solver]" = weakref.WeakKeyDictionary()


def _solver_for(model: PlanningModel) -> _Solver:
    solver = _SOLVERS.get(model)
    if solver is None:
        solver = _SOLVERS[model] = _Solver(model)
    return solver


def _waypoint_failure(
    model: PlanningModel, solver: _Solver, T_target: np.ndarray, q_start: np.ndarray, q: np.ndarray,
    pos_err: float, rot_err: float, k: int, mode: CollisionMode, tol: TrackingTolerances,
) -> Infeasible | None:
    if not (pos_err <= tol.position_m and rot_err <= tol.orientation_rad):
        detail = f"palm error {pos_err * 1000:.1f} mm, {math.degrees(rot_err):.1f} deg"
        _, p_free, r_free = solver.solve(T_target, q_start, tol.seed_iterations, tol, use_limits=False)
        if p_free <= tol.position_m and r_free <= tol.orientation_rad:
            return Infeasible("joint_limit", k, detail=detail + "; reached without the joint limits")
        # A stretched arm is singular too; only a near miss at a singular configuration is `singular`.
        if pos_err <= SINGULAR_NEAR_MISS_M and solver.jacobian_sigma_min() < tol.singular_sigma:
            return Infeasible("singular", k, detail=detail + "; the palm Jacobian is rank deficient")
        return Infeasible("unreachable", k, detail=detail)
    j = model.limits.first_violation(q)
    if j is not None:
        return Infeasible("joint_limit", k, detail=f"joint{j + 1} = {q[j]:.3f} rad")
    hit = model.first_collision(q, mode)
    if hit is not None:
        return Infeasible(hit.reason, k, detail=f"distance {hit.distance_m * 1000:.1f} mm")
    return None


def _first_collision_between(
    model: PlanningModel, q_a: np.ndarray, q_b: np.ndarray, mode: CollisionMode, step_rad: float
) -> str | None:
    """Reason of the first collision strictly between two configurations (ends excluded)."""
    steps = int(math.ceil(float(np.max(np.abs(q_b - q_a))) / step_rad))
    for i in range(1, steps):
        hit = model.first_collision(q_a + (q_b - q_a) * (i / steps), mode)
        if hit is not None:
            return hit.reason
    return None


def _check_poses(T: np.ndarray) -> np.ndarray:
    T = np.asarray(T, dtype=np.float64)
    if T.ndim != 3 or T.shape[1:] != (4, 4) or len(T) == 0:
        raise MotionError(f"tracking: expected (T, 4, 4) poses with T >= 1, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise MotionError("tracking: poses must be finite")
    return T


def _check_q(model: PlanningModel, q: np.ndarray, what: str) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    if q.shape != (7,) or not np.all(np.isfinite(q)):
        raise MotionError(f"{what}: expected 7 finite joint angles (rad), got {np.asarray(q).tolist()}")
    return q.copy()
