"""Physics check of a scripted demonstration: the tool moved along a demonstration's poses in the
scenario's settled scene (no robot), everything else moved by contact and friction only, then the
scenario's own success conditions evaluated on what happened.

This checks the demonstration (does the motion, done by a perfect grip, do the task?), not its
execution: execution is the robot's hand following a plan in physics (`sim.env.SimEnv`). Two ways
to move the tool:

    ideal       the tool's free joint set to the demonstration's pose and velocity at every physics
                step, as a rigid grip would hold it (the wok toss: the throw itself is the point);
    compliant   the tool is a free body pushed toward the demonstration's pose by a soft
                spring-damper on its centre of mass and orientation, plus the force and torque that
                make a free tool follow the poses (its mass times the poses' acceleration, gravity
                compensated). Where nothing touches it the tool follows the demonstration; at an
                impact it is stopped by the contact, and the drive then presses with at most its
                spring (COMPLIANT_STIFFNESS_N_M times how far the pose has run ahead) instead of
                the unbounded force of a rigid drive. A hammer strike moves the peg in this check by
                the hammer's own momentum, as a struck peg is moved: a rigidly driven hammer would
                push the peg down at any speed. The arm behind a real hammer adds its own inertia,
                so the check is on the weak side.

    scene = make_scene("hammer", 0, n_cameras=1, include_robot=False)
    result = check_demonstration(scene, "hammer", T_world_tool, rate_hz=50.0, drive="compliant")
    result.success, result.evaluation["conditions"], result.history

Uses simulator truth throughout: `bench/`, the CLI and tests call it; the pipeline never does.
`bench.demo_check` places a stored action in a scene (aligned to the scene's true points, as the
pipeline aligns it to lifted ones) and runs this.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from zerodex.sim.errors import SimError
from zerodex.sim.ground_truth import PoseHistory

#: The compliant drive's spring on the tool's centre of mass (N/m) and its damping ratio: with the
#: demonstration's pose 2.5 cm past an impact it presses with 5 N, a third of the hammer peg's
#: 15 N of dry friction, so only a strike's momentum drives the peg.
COMPLIANT_STIFFNESS_N_M = 200.0
COMPLIANT_DAMPING_RATIO = 1.0
#: The compliant drive's angular spring (N m/rad) and damping ratio; stiff enough that the tool's
#: attitude follows (a 0.5 kg hammer's inertia about its centre is a few 1e-3 kg m^2).
COMPLIANT_ANGULAR_STIFFNESS_NM_RAD = 4.0
COMPLIANT_ANGULAR_DAMPING_RATIO = 1.0
#: How long the scene runs on after the last pose (s), the tool held there, before it is judged.
SETTLE_S = 1.0
#: Every how many physics steps an object pose goes into the history.
RECORD_EVERY = 5
DRIVES = ("ideal", "compliant")


@dataclass(frozen=True)
class DemoCheck:
    """What happened: `success` and `evaluation` (the scenario's `evaluate` on the run's pose
    history), `history` (true poses of every object, the tool included), the drive used, and the
    largest distance (m) between the tool's centre of mass and where the poses put it (0 for the ideal
    drive; where the tool was stopped by a contact it is how far the poses ran on)."""

    scenario: str
    seed: int
    drive: str
    success: bool
    evaluation: dict[str, Any]
    history: PoseHistory
    max_lag_m: float

    def moved_down_m(self, name: str) -> float:
        """How far the object's origin went down from the first recorded pose to the last (m)."""
        T = self.history.T_world_obj[name]
        return float(T[0, 2, 3] - T[-1, 2, 3])


def check_demonstration(scene, tool: str, T_world_tool: np.ndarray, rate_hz: float, drive: str = "compliant",
                        settle_s: float = SETTLE_S) -> DemoCheck:
    """Drive `tool` along `T_world_tool` (N, 4, 4, sampled at `rate_hz`) in `scene` (a settled
    `SimScene`, best made without the robot) and evaluate the scenario. The tool is put at the first
    pose before the first step (it is a demonstration's start, not a path to it). The scene is
    stepped: make a fresh one for another check."""
    if drive not in DRIVES:
        raise SimError(f"demo check: drive must be one of {DRIVES}, got {drive!r}")
    world = scene.world
    if tool not in world.object_body_ids:
        raise SimError(f"demo check: scenario {scene.name!r} has no object {tool!r}")
    history, lag = drive_tool(world.model, world.data, world.object_body_ids, tool, T_world_tool, rate_hz, drive,
                              settle_s, world.T_world_obj)
    ev = scene.evaluate(history)
    return DemoCheck(scene.name, int(scene.seed), drive, bool(ev["success"]), ev, history, lag)


def drive_tool(model: mujoco.MjModel, data: mujoco.MjData, body_ids: dict[str, int], tool: str, T_world_tool: np.ndarray,
               rate_hz: float, drive: str, settle_s: float, T_world_obj) -> tuple[PoseHistory, float]:
    """Step the physics with the tool driven along the poses (see the module); returns the pose
    history of every object in `body_ids` and the largest centre-of-mass lag (m)."""
    T = np.asarray(T_world_tool, dtype=np.float64)
    if T.ndim != 3 or T.shape[1:] != (4, 4) or len(T) < 2 or not np.all(np.isfinite(T)):
        raise SimError(f"demo check: poses must be (N >= 2, 4, 4) finite, got shape {T.shape}")
    if not rate_hz > 0:
        raise SimError(f"demo check: rate_hz must be positive, got {rate_hz}")
    bid = body_ids[tool]
    jnt = int(model.body_jntadr[bid])
    if jnt < 0 or model.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_FREE:
        raise SimError(f"demo check: {tool!r} is not a free body")
    qa, va = int(model.jnt_qposadr[jnt]), int(model.jnt_dofadr[jnt])
    dt = float(model.opt.timestep)
    n_steps = int(math.floor((len(T) - 1) / float(rate_hz) / dt + settle_s / dt + 1e-9)) + 1
    ref = _Reference(T, rate_hz, np.array(model.body_ipos[bid]), np.arange(n_steps) * dt)
    mass = float(model.body_mass[bid])
    # the body's inertia in its own frame (principal axes turned by body_iquat)
    R_bi = np.zeros(9)
    mujoco.mju_quat2Mat(R_bi, model.body_iquat[bid])
    R_bi = R_bi.reshape(3, 3)
    I_body = R_bi @ np.diag(model.body_inertia[bid]) @ R_bi.T
    k = COMPLIANT_STIFFNESS_N_M
    c = 2.0 * COMPLIANT_DAMPING_RATIO * math.sqrt(k * mass)
    kr = COMPLIANT_ANGULAR_STIFFNESS_NM_RAD
    cr = 2.0 * COMPLIANT_ANGULAR_DAMPING_RATIO * math.sqrt(kr * float(np.max(model.body_inertia[bid])))
    g = np.array(model.opt.gravity)
    names = list(body_ids)
    _set_free(data, qa, va, ref.R[0], ref.origin[0], ref.v_origin[0], ref.omega[0])
    mujoco.mj_forward(model, data)
    hist_t: list[float] = []
    hist: dict[str, list[np.ndarray]] = {n: [] for n in names}
    lag = 0.0
    for step in range(n_steps):
        t = step * dt
        if drive == "ideal":
            _set_free(data, qa, va, ref.R[step], ref.origin[step], ref.v_origin[step], ref.omega[step])
        else:
            R_ref, p_ref, v_ref, w_ref = ref.R[step], ref.com[step], ref.v_com[step], ref.omega[step]
            a_ref, al_ref = ref.a_com[step], ref.alpha[step]
            R = data.xmat[bid].reshape(3, 3)
            p = np.array(data.xipos[bid])
            w = R @ data.qvel[va + 3:va + 6]
            v = data.qvel[va:va + 3] + np.cross(w, p - data.xpos[bid])
            e = p_ref - p
            lag = max(lag, float(np.linalg.norm(e)))
            force = mass * (a_ref - g) + k * e + c * (v_ref - v)
            I_world = R @ I_body @ R.T
            torque = I_world @ al_ref + kr * _rotvec(R_ref @ R.T) + cr * (w_ref - w)
            data.xfrc_applied[bid, :3] = force
            data.xfrc_applied[bid, 3:] = torque
        mujoco.mj_step(model, data)
        if step % RECORD_EVERY == 0:
            hist_t.append(t)
            for n in names:
                hist[n].append(T_world_obj(n))
    data.xfrc_applied[bid] = 0.0
    return PoseHistory(np.array(hist_t), {n: np.array(v) for n, v in hist.items()}), lag


class _Reference:
    """The poses as smooth functions of time, evaluated at every physics step before the run:
    positions (origin and centre of mass) by clamped cubic splines through the samples,
    orientations by slerp between them, angular velocity and acceleration by central differences;
    at rest at the last pose after the last sample."""

    def __init__(self, T: np.ndarray, rate_hz: float, com_body: np.ndarray, t_steps: np.ndarray) -> None:
        from scipy.interpolate import CubicSpline
        from scipy.spatial.transform import Rotation, Slerp

        t = np.arange(len(T)) / float(rate_hz)
        self.t_end = float(t[-1])
        tc = np.minimum(t_steps, self.t_end)
        moving = (t_steps < self.t_end)[:, None]
        origin = CubicSpline(t, T[:, :3, 3], bc_type="clamped")
        com = CubicSpline(t, T[:, :3, 3] + np.einsum("nij,j->ni", T[:, :3, :3], com_body), bc_type="clamped")
        slerp = Slerp(t, Rotation.from_matrix(T[:, :3, :3]))
        h = 1e-3
        rot = slerp(tc)
        self.R = rot.as_matrix()
        self.origin, self.com = origin(tc), com(tc)
        self.v_origin = np.where(moving, origin(tc, 1), 0.0)
        self.v_com = np.where(moving, com(tc, 1), 0.0)
        self.a_com = np.where(moving, com(tc, 2), 0.0)
        lo, hi = np.clip(tc - h, 0.0, self.t_end), np.clip(tc + h, 0.0, self.t_end)
        span = np.maximum(hi - lo, 1e-12)[:, None]
        w = (slerp(hi) * slerp(lo).inv()).as_rotvec() / span
        self.omega = np.where(moving, w, 0.0)
        self.alpha = np.where(moving, np.gradient(self.omega, t_steps, axis=0), 0.0)


def _set_free(data: mujoco.MjData, qa: int, va: int, R: np.ndarray, p: np.ndarray, v: np.ndarray, w: np.ndarray) -> None:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).reshape(9))
    data.qpos[qa:qa + 3] = p
    data.qpos[qa + 3:qa + 7] = q
    data.qvel[va:va + 3] = v
    data.qvel[va + 3:va + 6] = R.T @ w  # a free joint's angular velocity is in the body frame


def _rotvec(R: np.ndarray) -> np.ndarray:
    """Rotation vector (axis times angle) of a rotation matrix."""
    cos = float(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))
    angle = math.acos(cos)
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = math.sin(angle)
    if s < 1e-9:
        if angle < 1e-6:
            return 0.5 * axis
        # near pi: the axis from the symmetric part
        M = (R + np.eye(3)) / 2.0
        i = int(np.argmax(np.diag(M)))
        ax = M[:, i] / math.sqrt(max(M[i, i], 1e-12))
        return angle * ax
    return angle * axis / (2.0 * s)
