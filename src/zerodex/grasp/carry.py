"""Validation of a grasp under the loads of the object's own trajectory (`validate_carry`).

The six-axis protocol (`validation.validate_grasp`) asks a grasp to resist the object's weight along
every axis and the weight times the object's size about every axis. A grasp of a tool by its handle
far from the centre of mass cannot resist all of those (a kettle's weight pushed sideways turns it
about its round grip bar with about 1.3 N m), yet the task never asks it to: a pour turns gravity
only in the plane of the handle and the spout. This check asks the grasp to hold the object through
the loads the planned object trajectory itself puts on it.

In the frame that moves with the object along its trajectory (the grasp scene's world: the object
at the identity, the hand fixed at `T_obj_palm`), holding the object at rest takes, besides the
fingers, the external force and torque (scene frame, at the centre of mass c)

    F = m R^T (g - a_c),  a_c = p'' + alpha x (R c) + omega x (omega x (R c))   (world)
    tau = -(I alpha_s + omega_s x I omega_s)                                    (scene frame)

with R, p the trajectory's rotation and position, omega_s = log(R_k^T R_k+1) / dt its angular velocity
in the object frame, alpha_s its derivative, I the object's inertia about c in the object frame and
g gravity. Both are scaled by `CarryProtocol.load_factor` (the trajectory's nominal timing; the
motion stage retimes its free segments) and applied as `xfrc_applied`, waypoint by waypoint at the
trajectory's rate, after the same penetration, touch and squeeze checks as the six-axis protocol and
a ramp from no load to the first waypoint's. The grasp passes when the object stays within the
protocol's translation and rotation limits of its pose before the squeeze until the end.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from zerodex.grasp.errors import GraspError
from zerodex.grasp.scene import GRAVITY_M_S2, GraspScene
from zerodex.grasp.validation import AxisOutcome, ValidationProtocol, ValidationResult, _displacement, beyond_limits, pre_load

CARRY_AXIS = "carry"
"""The `AxisOutcome.axis` of the carry check's single outcome."""


@dataclass(frozen=True)
class CarryProtocol:
    """The carry check's settings; the touch, penetration, squeeze and displacement limits are
    `protocol`'s (the six-axis protocol's defaults).

    load_factor: the trajectory's loads are multiplied by it (a margin for the retimed carry,
    tracking error and the pose estimate). ramp_s: time over which the load rises from 0 to the
    first waypoint's (the object leaving the table). hold_s: the last waypoint's load is held this
    long after the trajectory ends. max_duration_s: a longer trajectory is rejected as an input error
    (it would cost more than it is worth to simulate).
    """

    load_factor: float = 1.5
    ramp_s: float = 0.3
    hold_s: float = 0.5
    max_duration_s: float = 60.0
    protocol: ValidationProtocol = ValidationProtocol()

    def __post_init__(self) -> None:
        for name in ("load_factor", "ramp_s", "max_duration_s"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise GraspError(f"carry protocol: {name} must be positive, got {v}")
        if not (np.isfinite(self.hold_s) and self.hold_s >= 0):
            raise GraspError(f"carry protocol: hold_s must be non-negative, got {self.hold_s}")


def carry_loads(T_world_obj: np.ndarray, dt_s: float, mass_kg: float, com_obj: np.ndarray,
                inertia_obj: np.ndarray, gravity_world: np.ndarray = np.array([0.0, 0.0, -GRAVITY_M_S2])
                ) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) forces (N) and (N, 3) torques (N m), object frame, about the centre of mass `com_obj`
    (3,), that the object needs from outside the hand to stay at rest in the frame moving along
    `T_world_obj` (N, 4, 4) sampled every `dt_s`; `inertia_obj` (3, 3) about the centre of mass."""
    T = np.asarray(T_world_obj, dtype=np.float64)
    if T.ndim != 3 or T.shape[1:] != (4, 4) or len(T) < 1:
        raise GraspError(f"carry loads: T_world_obj must be (N, 4, 4) with N >= 1, got {T.shape}")
    if not (np.isfinite(dt_s) and dt_s > 0):
        raise GraspError(f"carry loads: dt_s must be positive, got {dt_s}")
    if not np.all(np.isfinite(T)):
        raise GraspError("carry loads: T_world_obj holds non-finite values")
    R, p = T[:, :3, :3], T[:, :3, 3]
    n = len(T)
    if n >= 3:
        rel = Rotation.from_matrix(np.einsum("nji,njk->nik", R[:-1], R[1:]))
        w_step = rel.as_rotvec() / dt_s  # object-frame angular velocity over each interval
        w_s = np.vstack([w_step[:1], 0.5 * (w_step[:-1] + w_step[1:]), w_step[-1:]])
        a_s = np.gradient(w_s, dt_s, axis=0)
        acc = np.gradient(np.gradient(p, dt_s, axis=0), dt_s, axis=0)
    else:
        w_s = np.zeros((n, 3))
        a_s = np.zeros((n, 3))
        acc = np.zeros((n, 3))
    c = np.asarray(com_obj, dtype=np.float64)
    I = np.asarray(inertia_obj, dtype=np.float64)
    # the centre of mass's acceleration, object frame: R^T p'' + alpha_s x c + omega_s x (omega_s x c)
    acc_s = np.einsum("nji,nj->ni", R, acc) + np.cross(a_s, c) + np.cross(w_s, np.cross(w_s, c))
    g_s = np.einsum("nji,j->ni", R, np.asarray(gravity_world, dtype=np.float64))
    force = mass_kg * (g_s - acc_s)
    torque = -(a_s @ I.T + np.cross(w_s, w_s @ I.T))
    return force, torque


def validate_carry(scene: GraspScene, T_obj_palm: np.ndarray, q_grasp_rad: np.ndarray, q_squeeze_rad: np.ndarray,
                   T_world_obj: np.ndarray, dt_s: float, settings: CarryProtocol = CarryProtocol()) -> ValidationResult:
    """Hold the grasp through the loads of the object trajectory `T_world_obj` (N, 4, 4, sampled
    every `dt_s`). The result's `axes` is one `AxisOutcome` named "carry" (the object's largest
    displacement); `force_n` and `torque_nm` are the largest scaled load applied; a failure names the
    waypoint, e.g. "carry: moved 6.1 cm at waypoint 230 of 469"."""
    t0 = time.perf_counter()
    protocol = settings.protocol
    m, d = scene.model, scene.data
    duration = len(T_world_obj) * dt_s
    if duration > settings.max_duration_s:
        raise GraspError(f"carry validation: the trajectory lasts {duration:.1f} s, more than max_duration_s "
                         f"{settings.max_duration_s:.1f} s")
    body = scene.object_body
    mass = scene.mass_kg
    com_obj = np.array(m.body_ipos[body])
    R_i = np.zeros(9)
    mujoco.mju_quat2Mat(R_i, m.body_iquat[body])
    R_i = R_i.reshape(3, 3)
    inertia_obj = R_i @ np.diag(m.body_inertia[body]) @ R_i.T
    force, torque = carry_loads(T_world_obj, dt_s, mass, com_obj, inertia_obj)
    force *= settings.load_factor
    torque *= settings.load_factor
    peak_f = float(np.linalg.norm(force, axis=1).max())
    peak_t = float(np.linalg.norm(torque, axis=1).max())
    pre = pre_load(scene, T_obj_palm, q_grasp_rad, q_squeeze_rad, protocol)
    worst = [0.0, 0.0]

    def result(passed: bool, reason: str | None, axes: tuple[AxisOutcome, ...], steps: int) -> ValidationResult:
        return ValidationResult(passed, reason, axes, pre.penetration_m, pre.touching, pre.distances_m, peak_f, peak_t,
                                steps, time.perf_counter() - t0)

    if pre.reason is not None:
        return result(False, pre.reason, (), pre.steps)
    steps = pre.steps
    n_per = max(1, int(round(dt_s / m.opt.timestep)))
    n_ramp = max(1, int(round(settings.ramp_s / m.opt.timestep)))
    n_hold = int(round(settings.hold_s / m.opt.timestep))
    n_check = max(1, int(round(protocol.check_every_s / m.opt.timestep)))
    # the schedule: (waypoint index, steps, load scale) in order
    schedule = [(0, n_ramp, None)] + [(k, n_per, 1.0) for k in range(len(force))] + [(len(force) - 1, n_hold, 1.0)]
    since_check = 0
    for k, count, scale in schedule:
        for i in range(count):
            s = (i + 1) / count if scale is None else scale
            d.xfrc_applied[body, :3] = s * force[k]
            d.xfrc_applied[body, 3:] = s * torque[k]
            mujoco.mj_step(m, d)
            steps += 1
            since_check += 1
            if since_check >= n_check:
                since_check = 0
                trans, rot = _displacement(scene)
                worst[0], worst[1] = max(worst[0], trans), max(worst[1], rot)
                what = beyond_limits(trans, rot, protocol)
                if what is not None:
                    d.xfrc_applied[body] = 0.0
                    return result(False, f"{CARRY_AXIS}: {what} at waypoint {k} of {len(force)}",
                                  (AxisOutcome(CARRY_AXIS, False, trans, rot),), steps)
    d.xfrc_applied[body] = 0.0
    trans, rot = _displacement(scene)
    worst[0], worst[1] = max(worst[0], trans), max(worst[1], rot)
    what = beyond_limits(trans, rot, protocol)
    if what is not None:
        return result(False, f"{CARRY_AXIS}: {what} at the end", (AxisOutcome(CARRY_AXIS, False, trans, rot),), steps)
    return result(True, None, (AxisOutcome(CARRY_AXIS, True, worst[0], worst[1]),), steps)
