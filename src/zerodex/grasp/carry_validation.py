"""A grasp tested under the loads of the trajectory it will be carried along.

The six-axis protocol (`validation`) loads the held object with its weight along twelve fixed
directions, the torque being the weight times half the object's size. A long tool held by a thin
handle cannot pass its torque about the handle's axis by friction (a broom: 74 N of grip needed,
about 50 N available; docs/grasp.md), though no carry of the tool puts that torque on it. This test
loads the object instead with what the hand must resist along a given object trajectory
`T_world_obj(t)` sampled every `dt_s`: gravity and the inertia of the motion, in the object's frame,

    f_obj(t)   = R(t)^T m (g - a(t))                          (N, at the centre of mass)
    tau_obj(t) = -R(t)^T (I_w(t) alpha(t) + omega(t) x I_w(t) omega(t))    (N m, about it)

with a(t) the acceleration of the centre of mass, omega and alpha the angular velocity and
acceleration (all world frame, by finite differences of the poses), I_w = R I R^T the inertia
(MuJoCo's, from the hulls and the density), g = (0, 0, -9.81) m/s^2, both scaled by `load_factor`.
The scene is the protocol's (gravity off, the hand held still on its mount, the object free): the
fingers squeeze as in the protocol, the wrench is applied sample by sample in real time, and the
grasp passes when the object never ends up `max_translation_m` or `max_rotation_deg` away from its
pose before the squeeze (checked every `check_every_s` and at the end). Loads from contacts of the
task itself (a hammer's strike, a broom on the table) are not included.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from zerodex.grasp.errors import GraspError
from zerodex.grasp.scene import GRAVITY_M_S2, GraspScene
from zerodex.grasp.validation import ValidationProtocol, _displacement, squeezed_or_reason

DEFAULT_LOAD_FACTOR = 1.5
"""The trajectory's wrench is multiplied by this (a margin for the mass estimate, the pose error
of the object and the servos' tracking, which the planned trajectory does not show)."""


@dataclass(frozen=True)
class CarryValidation:
    """The outcome of `validate_along_trajectory`.

    passed: the object stayed within the protocol's limits over the whole trajectory. reason:
    None when passed, else why ("squeeze: ...", "touch: ...", "at 1.23 s: turned 17.0 deg").
    max_translation_m / max_rotation_deg: the largest displacement seen under the loads (up to the
    failure; None when the grasp failed before any load).
    peak_force_n / peak_torque_nm: the largest applied load (after `load_factor`).
    duration_s: the trajectory's length; wall_s: time spent.
    """

    passed: bool
    reason: str | None
    max_translation_m: float | None
    max_rotation_deg: float | None
    peak_force_n: float
    peak_torque_nm: float
    duration_s: float
    wall_s: float


def trajectory_wrenches_obj(T_world_obj: np.ndarray, dt_s: float, mass_kg: float, com_obj: np.ndarray,
                            inertia_obj: np.ndarray) -> np.ndarray:
    """(N, 6): the wrench (force N, torque N m, object frame, at the centre of mass) the hand must
    resist when the object follows `T_world_obj` (N, 4, 4) sampled every `dt_s` s; `com_obj` (3,)
    the centre of mass and `inertia_obj` (3, 3) the inertia about it, both in the object frame."""
    T = np.asarray(T_world_obj, dtype=np.float64)
    if T.ndim != 3 or T.shape[1:] != (4, 4) or len(T) < 1 or not np.all(np.isfinite(T)):
        raise GraspError(f"carry validation: T_world_obj must be (N, 4, 4) finite poses, got shape {T.shape}")
    if not (np.isfinite(dt_s) and dt_s > 0):
        raise GraspError(f"carry validation: dt_s must be positive, got {dt_s}")
    if not (np.isfinite(mass_kg) and mass_kg > 0):
        raise GraspError(f"carry validation: mass_kg must be positive, got {mass_kg}")
    R = T[:, :3, :3]
    n = len(T)
    p = np.einsum("nij,j->ni", R, np.asarray(com_obj, dtype=np.float64)) + T[:, :3, 3]
    if n >= 3:
        a = np.gradient(np.gradient(p, dt_s, axis=0), dt_s, axis=0)
    else:
        a = np.zeros((n, 3))
    omega = np.zeros((n, 3))
    if n >= 2:
        # angular velocity between samples (world frame), then at the samples (mean of the two sides)
        mid = Rotation.from_matrix(R[1:] @ np.transpose(R[:-1], (0, 2, 1))).as_rotvec() / dt_s
        omega[0], omega[-1] = mid[0], mid[-1]
        omega[1:-1] = 0.5 * (mid[:-1] + mid[1:])
    alpha = np.gradient(omega, dt_s, axis=0) if n >= 3 else np.zeros((n, 3))
    I_w = R @ np.asarray(inertia_obj, dtype=np.float64) @ np.transpose(R, (0, 2, 1))
    g = np.array([0.0, 0.0, -GRAVITY_M_S2])
    f_world = mass_kg * (g - a)
    Iw_omega = np.einsum("nij,nj->ni", I_w, omega)
    tau_world = -(np.einsum("nij,nj->ni", I_w, alpha) + np.cross(omega, Iw_omega))
    Rt = np.transpose(R, (0, 2, 1))
    return np.concatenate([np.einsum("nij,nj->ni", Rt, f_world), np.einsum("nij,nj->ni", Rt, tau_world)], axis=1)


def object_inertia(scene: GraspScene) -> tuple[np.ndarray, np.ndarray]:
    """(centre of mass (3,), inertia about it (3, 3)), object frame, as MuJoCo computed them."""
    m, b = scene.model, scene.object_body
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, m.body_iquat[b])
    R = R.reshape(3, 3)
    return m.body_ipos[b].copy(), R @ np.diag(m.body_inertia[b]) @ R.T


def validate_along_trajectory(
    scene: GraspScene,
    T_obj_palm: np.ndarray,
    q_grasp_rad: np.ndarray,
    q_squeeze_rad: np.ndarray,
    T_world_obj: np.ndarray,
    dt_s: float,
    protocol: ValidationProtocol = ValidationProtocol(),
    load_factor: float = DEFAULT_LOAD_FACTOR,
) -> CarryValidation:
    """Squeeze as the protocol does, then apply `trajectory_wrenches_obj` x `load_factor` sample by
    sample (each held for `dt_s`) and watch the object (module docstring)."""
    if not (np.isfinite(load_factor) and load_factor > 0):
        raise GraspError(f"carry validation: load_factor must be positive, got {load_factor}")
    t0 = time.perf_counter()
    m, d = scene.model, scene.data
    com, inertia = object_inertia(scene)
    wrenches = load_factor * trajectory_wrenches_obj(T_world_obj, dt_s, scene.mass_kg, com, inertia)
    peak_f = float(np.linalg.norm(wrenches[:, :3], axis=1).max())
    peak_t = float(np.linalg.norm(wrenches[:, 3:], axis=1).max())
    duration = dt_s * (len(wrenches) - 1)

    def result(passed: bool, reason: str | None, trans: float | None, rot: float | None) -> CarryValidation:
        return CarryValidation(passed, reason, trans, rot, peak_f, peak_t, duration, time.perf_counter() - t0)

    reason, _ = squeezed_or_reason(scene, T_obj_palm, q_grasp_rad, q_squeeze_rad, protocol)
    if reason is not None:
        return result(False, reason, None, None)
    per_sample = max(1, int(round(dt_s / m.opt.timestep)))
    check_every = max(1, int(round(protocol.check_every_s / dt_s)))
    body = scene.object_body
    worst_t, worst_r = _displacement(scene)
    try:
        for k, w in enumerate(wrenches):
            d.xfrc_applied[body] = w
            mujoco.mj_step(m, d, per_sample)
            if k % check_every == check_every - 1 or k == len(wrenches) - 1:
                trans, rot = _displacement(scene)
                worst_t, worst_r = max(worst_t, trans), max(worst_r, rot)
                if not (trans < protocol.max_translation_m and rot < protocol.max_rotation_deg):
                    what = (f"moved {trans * 100:.1f} cm" if trans >= protocol.max_translation_m
                            else f"turned {rot:.1f} deg")
                    return result(False, f"at {(k + 1) * dt_s:.2f} s: {what}", worst_t, worst_r)
    finally:
        d.xfrc_applied[body] = 0.0
    return result(True, None, worst_t, worst_r)
