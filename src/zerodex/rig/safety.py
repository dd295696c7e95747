"""Safety checks of the real rig, made before anything is sent to the arm or the hand.

A `SafetyGuard` holds the rig's `SafetyLimits` (a workspace box in the robot's base frame that the
flange and the palm must stay inside, per-joint speed caps, the joint ranges of the robot
description) and checks every trajectory and point-to-point move against them, by forward
kinematics of the arm's MJCF (`zerodex.robot.arm_description`, the flange site, and the palm at
`T_FLANGE_PALM` from it). It also asks for the confirmation before the first real motion of a run.
A refusal raises `SafetyError` (reason "stopped"), naming the sample, the joint or the point.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from zerodex.env import RobotTrajectory, TrajectorySpan
from zerodex.rig.driver_errors import SafetyError
from zerodex.robot import ARM_JOINT_LIMITS_RAD, FLANGE_SITE, T_FLANGE_PALM

#: The xArm7's own joint speed limit (180 deg/s); no cap may exceed it.
XARM7_MAX_JOINT_SPEED_RAD_S = float(np.pi)
#: Default cap on every joint's speed for a real run: about a third of the arm's limit. Plans made
#: by `zerodex motion plan` may be faster; `slowed_to_caps` stretches them in time.
DEFAULT_JOINT_SPEED_CAP_RAD_S = 1.0
#: Default workspace box in the robot's base frame (metres): in front of and beside the base,
#: above the table the base stands on.
DEFAULT_WORKSPACE_LO_M = (-0.25, -0.65, 0.02)
DEFAULT_WORKSPACE_HI_M = (0.80, 0.65, 0.90)
#: A point-to-point move is checked at joint-space steps of at most this much (rad).
PATH_CHECK_STEP_RAD = 0.01


@dataclass(frozen=True)
class WorkspaceBox:
    """An axis-aligned box in the robot's base frame, metres: lo_m (3,) and hi_m (3,)."""

    lo_m: tuple[float, float, float] = DEFAULT_WORKSPACE_LO_M
    hi_m: tuple[float, float, float] = DEFAULT_WORKSPACE_HI_M

    def __post_init__(self) -> None:
        lo = np.asarray(self.lo_m, dtype=np.float64)
        hi = np.asarray(self.hi_m, dtype=np.float64)
        if lo.shape != (3,) or hi.shape != (3,) or not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise SafetyError(f"workspace box: lo_m and hi_m must be 3 finite numbers each, got {self.lo_m}, {self.hi_m}")
        if np.any(hi <= lo):
            raise SafetyError(f"workspace box: every side must have hi > lo, got lo {lo.tolist()} hi {hi.tolist()}")
        object.__setattr__(self, "lo_m", tuple(float(v) for v in lo))
        object.__setattr__(self, "hi_m", tuple(float(v) for v in hi))

    def outside(self, points_base: np.ndarray) -> np.ndarray:
        """(N,) bool: which of the (N, 3) points lie outside the box."""
        p = np.asarray(points_base, dtype=np.float64).reshape(-1, 3)
        return np.any(p < np.asarray(self.lo_m), axis=1) | np.any(p > np.asarray(self.hi_m), axis=1)

    def tcp_boundary_mm(self) -> tuple[float, float, float, float, float, float]:
        """The box as the xArm's reduced-mode TCP boundary: x_max, x_min, y_max, y_min, z_max, z_min (mm)."""
        lo, hi = self.lo_m, self.hi_m
        return (hi[0] * 1e3, lo[0] * 1e3, hi[1] * 1e3, lo[1] * 1e3, hi[2] * 1e3, lo[2] * 1e3)


@dataclass(frozen=True)
class SafetyLimits:
    """What a real run may do: the workspace box (flange and palm), per-joint speed caps (7,) rad/s,
    the largest gap between the arm's state and a trajectory's first sample that streaming may
    start from (a larger one is first closed by a checked, slow position move)."""

    workspace: WorkspaceBox = field(default_factory=WorkspaceBox)
    joint_speed_cap_rad_s: tuple[float, ...] = (DEFAULT_JOINT_SPEED_CAP_RAD_S,) * 7
    start_tolerance_rad: float = 0.02

    def __post_init__(self) -> None:
        caps = np.broadcast_to(np.asarray(self.joint_speed_cap_rad_s, dtype=np.float64), (7,))
        if not np.all(np.isfinite(caps)) or np.any(caps <= 0) or np.any(caps > XARM7_MAX_JOINT_SPEED_RAD_S + 1e-9):
            raise SafetyError(f"safety limits: joint speed caps must lie in (0, {XARM7_MAX_JOINT_SPEED_RAD_S:.3f}] rad/s, "
                              f"got {caps.tolist()}")
        object.__setattr__(self, "joint_speed_cap_rad_s", tuple(float(c) for c in caps))
        if not (np.isfinite(self.start_tolerance_rad) and 0 < self.start_tolerance_rad <= 0.2):
            raise SafetyError(f"safety limits: start_tolerance_rad must lie in (0, 0.2], got {self.start_tolerance_rad}")


class ArmKinematics:
    """Forward kinematics of the xArm7 description: flange and palm positions in the base frame."""

    def __init__(self) -> None:
        import mujoco

        from zerodex.robot import arm_description

        self._mj = mujoco
        self.model = arm_description().compile()
        self.data = mujoco.MjData(self.model)
        self._flange = self.model.site(FLANGE_SITE).id
        if self.model.nq != 7:
            raise SafetyError(f"arm kinematics: the arm description has {self.model.nq} joints, expected 7")

    def flange_and_palm_m(self, q_arm_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3), (N, 3): flange and palm positions in the base frame for (N, 7) joint angles."""
        q = np.asarray(q_arm_rad, dtype=np.float64).reshape(-1, 7)
        flange = np.empty((len(q), 3))
        palm = np.empty((len(q), 3))
        p_flange_palm = T_FLANGE_PALM[:3, 3]
        for i, qi in enumerate(q):
            self.data.qpos[:] = qi
            self._mj.mj_kinematics(self.model, self.data)
            R = self.data.site_xmat[self._flange].reshape(3, 3)
            p = self.data.site_xpos[self._flange]
            flange[i] = p
            palm[i] = p + R @ p_flange_palm
        return flange, palm


@dataclass(frozen=True)
class TrajectoryCheck:
    """What a passed check measured: per-joint peak speed (7,) rad/s, the flange and palm extents
    in the base frame ((2, 3): min and max rows), the number of samples."""

    peak_joint_speed_rad_s: tuple[float, ...]
    flange_extent_m: tuple[tuple[float, ...], tuple[float, ...]]
    palm_extent_m: tuple[tuple[float, ...], tuple[float, ...]]
    samples: int

    def to_json(self) -> dict[str, object]:
        return {
            "peak_joint_speed_rad_s": list(self.peak_joint_speed_rad_s),
            "flange_extent_m": [list(r) for r in self.flange_extent_m],
            "palm_extent_m": [list(r) for r in self.palm_extent_m],
            "samples": self.samples,
        }


class SafetyGuard:
    """Checks commands against `limits` and asks `confirm(message) -> bool` once per run before
    the first real motion (never in a dry run). Without `confirm`, real motion is refused."""

    def __init__(self, limits: SafetyLimits | None = None, confirm: Callable[[str], bool] | None = None,
                 dry_run: bool = False, kinematics: ArmKinematics | None = None) -> None:
        self.limits = limits or SafetyLimits()
        self.confirm = confirm
        self.dry_run = dry_run
        self._kinematics = kinematics
        self.confirmed = False

    @property
    def kinematics(self) -> ArmKinematics:
        if self._kinematics is None:
            self._kinematics = ArmKinematics()
        return self._kinematics

    def check_joint_positions(self, q_arm_rad: np.ndarray, what: str) -> None:
        """Every (N, 7) sample inside the joint ranges and its flange and palm inside the box."""
        q = np.asarray(q_arm_rad, dtype=np.float64).reshape(-1, 7)
        limits = np.asarray(ARM_JOINT_LIMITS_RAD)
        bad = (q < limits[:, 0]) | (q > limits[:, 1])
        if np.any(bad):
            k, j = (int(v[0]) for v in np.nonzero(bad))
            raise SafetyError(f"{what}: sample {k}: joint{j + 1} = {q[k, j]:.4f} rad is outside its range "
                              f"[{limits[j, 0]:.4f}, {limits[j, 1]:.4f}]")
        flange, palm = self.kinematics.flange_and_palm_m(q)
        box = self.limits.workspace
        for label, points in (("flange", flange), ("palm", palm)):
            out = box.outside(points)
            if np.any(out):
                k = int(np.flatnonzero(out)[0])
                raise SafetyError(f"{what}: sample {k}: the {label} at {_fmt(points[k])} m (base frame) leaves the "
                                  f"workspace box {_fmt(box.lo_m)} .. {_fmt(box.hi_m)}")

    def check_trajectory(self, trajectory: RobotTrajectory, what: str = "trajectory") -> TrajectoryCheck:
        """Joint ranges, workspace box and joint speed caps of every sample; SafetyError on the first breach."""
        q = trajectory.q_arm_rad
        self.check_joint_positions(q, what)
        caps = np.asarray(self.limits.joint_speed_cap_rad_s)
        speed = joint_speeds_rad_s(trajectory)
        over = speed > caps * (1 + 1e-6)
        if np.any(over):
            k, j = (int(v[0]) for v in np.nonzero(over))
            peak = speed.max(axis=0)
            factor = float(np.max(peak / caps))
            raise SafetyError(f"{what}: sample {k} (t = {trajectory.t_s[k]:.3f} s): joint{j + 1} at {speed[k, j]:.3f} rad/s "
                              f"exceeds its cap {caps[j]:.3f} rad/s; slowing the trajectory {factor:.2f}x fits it "
                              "(zerodex robot replay --slow-to-cap)")
        flange, palm = self.kinematics.flange_and_palm_m(q)
        peak = speed.max(axis=0) if len(speed) else np.zeros(7)
        return TrajectoryCheck(
            tuple(float(v) for v in peak),
            (tuple(flange.min(axis=0).tolist()), tuple(flange.max(axis=0).tolist())),
            (tuple(palm.min(axis=0).tolist()), tuple(palm.max(axis=0).tolist())),
            len(q),
        )

    def check_move(self, q_from_rad: np.ndarray, q_to_rad: np.ndarray, what: str = "move") -> np.ndarray:
        """Check the straight joint-space path of a position move; return its (K, 7) checked samples."""
        a = np.asarray(q_from_rad, dtype=np.float64).reshape(7)
        b = np.asarray(q_to_rad, dtype=np.float64).reshape(7)
        steps = max(2, int(np.ceil(np.max(np.abs(b - a)) / PATH_CHECK_STEP_RAD)) + 1)
        path = a[None] + np.linspace(0.0, 1.0, steps)[:, None] * (b - a)[None]
        self.check_joint_positions(path, what)
        return path

    def confirm_first_motion(self, message: str) -> None:
        """Ask once per run before the first real motion; a refusal (or no way to ask) raises SafetyError."""
        if self.dry_run or self.confirmed:
            return
        if self.confirm is None:
            raise SafetyError("real motion needs a confirmation, and there is no one to ask (no confirm callback)")
        if not self.confirm(message):
            raise SafetyError("the confirmation before the first motion was refused; nothing was sent")
        self.confirmed = True


def joint_speeds_rad_s(trajectory: RobotTrajectory) -> np.ndarray:
    """(N, 7) joint speeds of a trajectory: the larger of the finite-difference speed into each
    sample and its velocity feed-forward."""
    q, t = trajectory.q_arm_rad, trajectory.t_s
    fd = np.zeros_like(q)
    if len(t) > 1:
        fd[1:] = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    return np.maximum(fd, np.abs(trajectory.qd_arm_rad_s))


def slowed_to_caps(trajectory: RobotTrajectory, caps_rad_s: tuple[float, ...] | np.ndarray) -> tuple[RobotTrajectory, float]:
    """The trajectory stretched in time so that no joint exceeds its cap; returns it and the factor
    (1.0: unchanged). Spans and samples are kept; the rate falls by the factor (a driver resamples)."""
    caps = np.broadcast_to(np.asarray(caps_rad_s, dtype=np.float64), (7,))
    peak = joint_speeds_rad_s(trajectory).max(axis=0)
    factor = float(max(1.0, np.max(peak / caps) * (1 + 1e-6)))
    if factor == 1.0:
        return trajectory, 1.0
    return time_scaled(trajectory, factor), factor


def time_scaled(trajectory: RobotTrajectory, factor: float) -> RobotTrajectory:
    """The same path `factor` times slower (factor > 0)."""
    if not (np.isfinite(factor) and factor > 0):
        raise SafetyError(f"time scaling: the factor must be positive, got {factor}")
    return RobotTrajectory(trajectory.t_s * factor, trajectory.q_arm_rad, trajectory.qd_arm_rad_s / factor,
                           trajectory.hand_rad, trajectory.spans, trajectory.rate_hz / factor)


def resampled(trajectory: RobotTrajectory, rate_hz: float) -> RobotTrajectory:
    """The trajectory sampled every 1 / rate_hz seconds (linear in joint space and hand command),
    the last sample at its end; spans map to the new samples by time."""
    t = trajectory.t_s - trajectory.t_s[0]
    if abs(trajectory.rate_hz - rate_hz) < 1e-9 and np.allclose(np.diff(t), 1.0 / rate_hz, atol=1e-9):
        return trajectory
    n = int(np.floor(t[-1] * rate_hz + 1e-9)) + 1
    ts = np.arange(n) / rate_hz
    if ts[-1] < t[-1] - 1e-9:
        ts = np.append(ts, t[-1])
    def interp(a: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(ts, t, a[:, j]) for j in range(a.shape[1])], axis=1)
    spans = []
    bounds = [int(np.searchsorted(ts, t[s.start] - 1e-9)) for s in trajectory.spans] + [len(ts)]
    for span, a, b in zip(trajectory.spans, bounds[:-1], bounds[1:]):
        if b > a:
            spans.append(replace(span, start=a, stop=b) if not spans else replace(span, start=spans[-1].stop, stop=b))
    if spans and spans[0].start != 0:
        spans[0] = TrajectorySpan(spans[0].kind, 0, spans[0].stop, spans[0].holding, spans[0].binding)
    return RobotTrajectory(ts, interp(trajectory.q_arm_rad), interp(trajectory.qd_arm_rad_s), interp(trajectory.hand_rad),
                           tuple(spans), rate_hz)


def _fmt(v) -> str:
    return "(" + ", ".join(f"{float(x):+.3f}" for x in v) + ")"
