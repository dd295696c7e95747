"""`SimEnv`: a simulated scenario behind the `zerodex.env.Env` protocol, executing trajectories in physics.

    env = SimEnv("throw_away_trash", seed=0)
    capture = env.capture()                 # the rig's images (what `zerodex sim render` writes)
    known = env.known_objects()             # meshes at poses off by 3 mm and 2 degrees (seeded)
    report = env.execute(plan.robot_trajectory())
    env.evaluate()["success"]               # the scenario's success conditions, simulator truth

`execute` plays the trajectory on the simulated robot at its control rate: the arm's position
servos get each sample's joint target with its velocity feed-forward, the hand's 6 servos its
command; the samples are held (zero-order hold) for the physics steps between them. Objects move
only through contact and friction. While it runs, the monitors read what a real robot senses
(joint angles, the hand's angles and forces, the joint torques external contacts cause) and stop
the robot on the first failure (`ExecutionLimits`, docs/execution.md):

    tracking_error  an arm joint further than `tracking_limit_rad` from its target
    collision       the joint torque that contacts the plan did not allow cause exceeds
                    `collision_torque_nm` on an arm joint (a real xArm estimates this torque from its
                    motor currents: its collision detection, controller error 31)
    grasp_lost      where the trajectory says the hand holds something: the hand closed on nothing
                    (fewer than `min_pressing_dofs` of its flexion drives stalled against an object
                    when the hold starts), or later fewer than that still press with at least
                    `press_force_n` for `debounce_s` (the object slipped out or the fingers ran to
                    their command); the issue's test calls this `dropped`
    timeout         the arm did not come to rest at the last target within `timeout_s` after it

Simulator-only diagnostics (the held object's slip in the palm frame, its rise while held, the true
object poses at every control sample as `sim_only["pose_history"]`) go to `ExecutionReport.sim_only`.
"""

from __future__ import annotations

import inspect
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from zerodex.capture import Capture, save_png
from zerodex.env import EnvError, ExecutionReport, RobotState, RobotTrajectory
from zerodex.known_objects import KnownObject
from zerodex.robot.hand import HAND_DOF_NAMES

#: Pose error of the known objects by default: every object's estimated pose is its true pose
#: moved by exactly this distance (metres) in a random direction and turned by exactly this angle
#: (degrees) about a random axis, drawn once per object from the env's seed.
DEFAULT_POSE_ERROR_M = 0.003
DEFAULT_POSE_ERROR_DEG = 2.0
#: Frames per second of the execution video, and the camera it prefers (the first the rig has).
VIDEO_FPS = 25
VIDEO_CAMERAS = ("front_left", "left", "front_right", "right", "back", "top")
#: Nominal lever from a finger drive to its fingertip (m): the hand's force reading is its servo
#: torque over this lever (robot.hand_drive: 1 N m is about 10 N at a fingertip).
HAND_FORCE_LEVER_M = 0.10
#: The hand's flexion drives (every DoF but the thumb's rotation), which stall on a held object.
FLEXION_DOFS = tuple(i for i, n in enumerate(HAND_DOF_NAMES) if n != "thumb_rotation")
#: Spans in which the robot may touch the object the trajectory holds (the planner ignores or
#: attaches it there); in the others (transit, return) touching it is a collision.
CONTACT_SPANS = ("approach", "close", "carry", "skill", "put_down", "release", "retreat")


@dataclass(frozen=True)
class ExecutionLimits:
    """Thresholds of `SimEnv.execute`'s monitors (docs/execution.md says why each value).

    tracking_limit_rad    largest |q - q_target| of an arm joint before `tracking_error`
    collision_torque_nm   largest external joint torque from unplanned contacts before `collision`
    stall_tolerance_rad   a flexion drive this far short of its command, and slower than
                          `stall_speed_rad_s`, counts as stalled
    stall_speed_rad_s     a drive faster than this is still moving (neither stalled nor at rest)
    grasp_settle_s        how long after the hold starts the fingers may still be moving before
                          the grasp is judged anyway
    press_force_n         a stalled drive presses when its force reading is at least this
    min_pressing_dofs     drives that must press while the hand holds something
    debounce_s            how long a holding check must fail before `grasp_lost`
    closed_margin_rad     a drive this close to its closed limit counts as fully closed
    settle_tolerance_rad  after the last sample the arm is at rest within this of the last target
    timeout_s             how long after the last sample the arm may take to get there
    stop_hold_s           after a failure the robot holds still this long (the scene comes to rest)
    """

    tracking_limit_rad: float = 0.05
    collision_torque_nm: float = 4.0
    stall_tolerance_rad: float = 0.03
    stall_speed_rad_s: float = 0.2
    grasp_settle_s: float = 0.5
    press_force_n: float = 1.0
    min_pressing_dofs: int = 2
    debounce_s: float = 0.1
    closed_margin_rad: float = 0.02
    settle_tolerance_rad: float = 0.01
    timeout_s: float = 2.0
    stop_hold_s: float = 0.5

    def __post_init__(self) -> None:
        for name in ("tracking_limit_rad", "collision_torque_nm", "stall_tolerance_rad", "stall_speed_rad_s", "grasp_settle_s", "press_force_n",
                     "settle_tolerance_rad", "timeout_s"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise EnvError(f"execution limits: {name} must be positive, got {v}")
        if not 1 <= self.min_pressing_dofs <= len(FLEXION_DOFS):
            raise EnvError(f"execution limits: min_pressing_dofs must be 1..{len(FLEXION_DOFS)}, got {self.min_pressing_dofs}")
        if self.debounce_s < 0 or self.stop_hold_s < 0 or self.closed_margin_rad < 0:
            raise EnvError("execution limits: debounce_s, stop_hold_s and closed_margin_rad must be >= 0")


class SimEnv:
    """A scenario and seed as an `Env` (see the module docstring).

    views: cameras of the default rig (1 to 6, default 5); record_video: a folder for the execution
    video (``execute_<n>.mp4``) and its contact sheet of key frames, or None for none.
    """

    def __init__(
        self,
        scenario: str,
        seed: int,
        views: int | None = None,
        pose_error_m: float = DEFAULT_POSE_ERROR_M,
        pose_error_deg: float = DEFAULT_POSE_ERROR_DEG,
        record_video: str | Path | None = None,
        video_camera: str | None = None,
        width: int = 640,
        height: int = 480,
        limits: ExecutionLimits = ExecutionLimits(),
    ) -> None:
        from zerodex.sim.scene import make_scene

        if not (np.isfinite(pose_error_m) and pose_error_m >= 0 and np.isfinite(pose_error_deg) and pose_error_deg >= 0):
            raise EnvError(f"SimEnv: pose errors must be >= 0, got {pose_error_m} m and {pose_error_deg} deg")
        self.scenario = scenario
        self.seed = int(seed)
        self.scene = make_scene(scenario, self.seed, n_cameras=5 if views is None else int(views), width=width, height=height)
        if self.scene.robot is None:
            raise EnvError(f"SimEnv: scenario {scenario!r} was built without the robot")
        self.limits = limits
        self.pose_error_m = float(pose_error_m)
        self.pose_error_deg = float(pose_error_deg)
        self.record_video = None if record_video is None else Path(record_video)
        names = self.scene.rig.names
        if video_camera is not None and video_camera not in names:
            raise EnvError(f"SimEnv: no camera {video_camera!r} in the rig (cameras: {', '.join(names)})")
        self.video_camera = video_camera or next((c for c in VIDEO_CAMERAS if c in names), names[0])
        self._pose_errors = _draw_pose_errors(list(self.scene.world.objects), self.seed, self.pose_error_m, self.pose_error_deg)
        self._executions = 0
        self._pose_history: dict[str, Any] | None = None
        self._free_objects = [n for n in self.scene.world.objects if not _is_fixed(self.scene, n)]

    # ----------------------------------------------------------------- the Env protocol
    def capture(self) -> Capture:
        """The rig's images, depth and the instruction (with the scene's ground-truth document, as
        `zerodex sim render` writes it) at the current state."""
        views = self.scene.render(depth=True, segmentation=True)
        return self.scene.capture(views, depth=True)

    def known_objects(self) -> tuple[KnownObject, ...]:
        """Every object's mesh at its current pose composed with its seeded pose error (the table,
        known from calibration, exactly)."""
        from zerodex.sim.known import known_objects_from_scene

        out = []
        for obj in known_objects_from_scene(self.scene):
            E = self._pose_errors.get(obj.name)
            if E is None:
                out.append(obj)
                continue
            T = obj.T_world_obj.copy()
            T[:3, :3] = E[:3, :3] @ T[:3, :3]
            T[:3, 3] = T[:3, 3] + E[:3, 3]
            out.append(KnownObject(obj.name, obj.category, obj.mesh_obj, T, fixed=obj.fixed))
        return tuple(out)

    def T_world_base(self) -> np.ndarray:
        """(4, 4) the arm's base in the world (the scene's layout)."""
        return self.scene.robot.T_world_base()

    def robot_state(self) -> RobotState:
        robot = self.scene.robot
        return RobotState(robot.arm_qpos(), robot.hand_qpos(), self._hand_force())

    def execute(self, trajectory: RobotTrajectory) -> ExecutionReport:
        """Play `trajectory` in physics (see the module docstring); EnvError for a trajectory the
        robot cannot take (joint or hand targets out of range, a start away from the robot)."""
        return _Execution(self, trajectory).run()

    # ----------------------------------------------------------------- simulation only
    def evaluate(self) -> dict[str, Any]:
        """The scenario's success conditions on the current state (simulator truth); conditions
        that read the object pose history get the last execution's `pose_history`."""
        from zerodex.sim.ground_truth import evaluate_conditions

        mujoco.mj_forward(self.scene.model, self.scene.data)
        kwargs = {}
        if "pose_history" in inspect.signature(evaluate_conditions).parameters:
            kwargs["pose_history"] = self._pose_history
        result = evaluate_conditions(self.scene.world, self.scene.scenario.spec, self.scene.instances, **kwargs)
        result["scenario"] = self.scene.name
        return result

    def pose_error(self, name: str) -> tuple[float, float]:
        """(metres, degrees) between object `name`'s known and true pose now (simulator truth)."""
        known = {o.name: o for o in self.known_objects()}[name]
        T = self.scene.world.T_world_obj(name)
        dR = known.T_world_obj[:3, :3] @ T[:3, :3].T
        angle = math.degrees(math.acos(float(np.clip((np.trace(dR) - 1) / 2, -1.0, 1.0))))
        return float(np.linalg.norm(known.T_world_obj[:3, 3] - T[:3, 3])), angle

    def close(self) -> None:
        self.scene.close()

    def __enter__(self) -> SimEnv:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ----------------------------------------------------------------- private
    def _hand_force(self) -> np.ndarray:
        robot = self.scene.robot
        tau = self.scene.data.actuator_force[robot.hand_actuator_ids]
        return np.abs(tau) / HAND_FORCE_LEVER_M


class _Execution:
    """One run of `SimEnv.execute`: the control loop, the monitors and the records."""

    def __init__(self, env: SimEnv, traj: RobotTrajectory) -> None:
        self.env = env
        self.traj = traj
        self.scene = env.scene
        self.m, self.d = env.scene.model, env.scene.data
        self.robot = env.scene.robot
        self.lim = env.limits
        self._check(traj)
        self.held = next((s.holding for s in traj.spans if s.holding), None)
        if self.held is not None and self.held not in self.scene.world.objects:
            raise EnvError(f"execute: the trajectory holds {self.held!r}, which is not an object of the scene "
                           f"(objects: {', '.join(self.scene.world.objects)})")
        self.dt = float(self.m.opt.timestep)
        m = self.m
        self.robot_geoms = np.zeros(m.ngeom, dtype=bool)
        self.robot_geoms[self.robot.geom_ids] = True
        self.held_geoms = np.zeros(m.ngeom, dtype=bool)
        if self.held is not None:
            bid = self.scene.world.object_body_ids[self.held]
            sub = [b for b in range(m.nbody) if _in_subtree(m, b, bid)]
            self.held_geoms[np.isin(m.geom_bodyid, sub)] = True
        self.closed_rad = self.robot.hand_limits[:, 1]
        self.hand_driver_dofs = _driver_dofs(m, self.robot)
        self.hold_start_t = 0.0
        # records
        self.t_hist: list[float] = []
        self.poses: dict[str, list[np.ndarray]] = {n: [] for n in env._free_objects}
        self.trace = {k: [] for k in ("t_s", "tracking_error_rad", "hand_rad", "hand_force", "external_torque_nm")}
        self.frames: list[np.ndarray] = []
        self.key_frames: dict[str, np.ndarray] = {}
        self.max_err = 0.0
        self.max_ext = 0.0
        self.hold_start_T: np.ndarray | None = None
        self.hold_start_z: float | None = None
        self.slip_m = 0.0
        self.slip_deg = 0.0
        self.rise_m = 0.0
        self.grasp_state: tuple[bool, bool] | None = None
        self.pressing_at_grasp: list[str] = []
        self.bad_since: float | None = None
        self.sim_t = 0.0

    # ----------------------------------------------------------------- main loop
    def run(self) -> ExecutionReport:
        t_wall = time.perf_counter()
        traj, lim = self.traj, self.lim
        env = self.env
        env._executions += 1
        video_every = max(1, int(round(traj.rate_hz / VIDEO_FPS))) if env.record_video is not None else 0
        renderer = None
        if env.record_video is not None:
            cam = self.scene.rig[env.video_camera]
            renderer = self.scene.world.renderer(cam.width, cam.height)
        failure: tuple[str, str | None, float, str] | None = None
        n = len(traj.t_s)
        prev_span = None
        self._record(0.0, traj.q_arm_rad[0])
        if renderer is not None:
            self._frame(renderer, "start")
        for k in range(n):
            span = traj.span_at(k)
            kind = span.kind if span is not None else None
            self.robot.set_arm_targets(traj.q_arm_rad[k], traj.qd_arm_rad_s[k])
            self.robot.set_hand_command(np.clip(traj.hand_rad[k], self.robot.hand_limits[:, 0], self.robot.hand_limits[:, 1]))
            if span is not None and span.holding and (prev_span is None or not prev_span.holding):
                self._start_hold(span)
                if renderer is not None:
                    self._frame(renderer, "grasp")
            if prev_span is not None and prev_span.holding and not (span is not None and span.holding):
                if renderer is not None:
                    self._frame(renderer, "carry end")
            if failure is not None:
                break
            hold_s = (traj.t_s[k + 1] - traj.t_s[k]) if k + 1 < n else 1.0 / traj.rate_hz
            steps = max(1, int(round(hold_s / self.dt)))
            mujoco.mj_step(self.m, self.d, nstep=steps)
            self.sim_t += steps * self.dt
            failure = self._monitor(k, span, traj.t_s[k] + hold_s)
            self._record(traj.t_s[k] + hold_s, traj.q_arm_rad[k])
            if renderer is not None and k % video_every == 0:
                self.frames.append(self._render(renderer))
            if span is not None and span.kind == "carry" and self.held and self.hold_start_z is not None:
                if renderer is not None and "lifted" not in self.key_frames and self.rise_m > 0.05:
                    self._frame(renderer, "lifted")
            if span is not None and span.kind == "release" and k + 1 < n and traj.span_at(k + 1) is not span:
                if renderer is not None:
                    self._frame(renderer, "released")
            prev_span = span
            if failure is not None:
                break
        if failure is None:
            failure = self._finish()
        else:
            self._stop_hold()
        if renderer is not None:
            self._frame(renderer, "end")
        return self._report(failure, time.perf_counter() - t_wall)

    # ----------------------------------------------------------------- monitors
    def _monitor(self, k: int, span, t_s: float) -> tuple[str, str | None, float, str] | None:
        traj, lim = self.traj, self.lim
        q = self.robot.arm_qpos()
        err = np.abs(q - traj.q_arm_rad[k])
        self.max_err = max(self.max_err, float(err.max()))
        kind = span.kind if span is not None else None
        if err.max() > lim.tracking_limit_rad:
            j = int(np.argmax(err))
            return ("tracking_error", kind, t_s, f"{self.robot.arm_joint_names[j]} is {err[j]:.3f} rad from its target "
                    f"(limit {lim.tracking_limit_rad} rad)")
        tau, what = self._external_torque(kind)
        self.max_ext = max(self.max_ext, float(np.abs(tau).max()))
        if np.abs(tau).max() > lim.collision_torque_nm:
            j = int(np.argmax(np.abs(tau)))
            return ("collision", kind, t_s, f"contact {what} pushes {self.robot.arm_joint_names[j]} with "
                    f"{abs(tau[j]):.1f} N m (limit {lim.collision_torque_nm} N m)")
        if span is not None and span.holding:
            self._track_slip()
            return self._check_hold(span, t_s)
        return None

    def _start_hold(self, span) -> None:
        """The hold begins: remember the held object's pose in the palm frame (slip reference)."""
        T = self.scene.world.T_world_obj(span.holding)
        self.hold_start_T = np.linalg.inv(self.robot.T_world_palm()) @ T
        self.hold_start_z = float(T[2, 3])
        self.hold_start_t = float(self.traj.t_s[span.start])
        self.grasp_state = None

    def _check_hold(self, span, t_s: float) -> tuple[str, str | None, float, str] | None:
        """While the hand should hold: judge the grasp once the fingers stop moving (or after
        grasp_settle_s), then watch that enough drives keep pressing."""
        lim = self.lim
        pressing, moving = self._hand_status()
        settled = not moving or t_s - self.hold_start_t >= lim.grasp_settle_s - 1e-9
        if self.grasp_state is None:
            if not settled:
                return None
            closed = self._at_closed_limit()
            self.grasp_state = (bool(pressing), closed)
            self.pressing_at_grasp = pressing
            if len(pressing) < lim.min_pressing_dofs:
                how = "ran to the closed limit" if closed else "reached their command"
                return ("grasp_lost", span.kind, t_s, f"the hand closed on nothing: its fingers {how} "
                        f"(pressing: {', '.join(pressing) or 'none'}; needed {lim.min_pressing_dofs})")
            return None
        if len(pressing) >= lim.min_pressing_dofs:
            self.bad_since = None
            return None
        if self.bad_since is None:
            self.bad_since = t_s
        if t_s - self.bad_since < lim.debounce_s - 1e-9:
            return None
        how = "ran to the closed limit" if self._at_closed_limit() else "no longer press"
        return ("grasp_lost", span.kind, t_s, f"the hand's fingers {how} while holding {span.holding!r} "
                f"(pressing: {', '.join(pressing) or 'none'}; needed {lim.min_pressing_dofs})")

    def _hand_status(self) -> tuple[list[str], list[str]]:
        """Flexion drives that press (stalled short of their command, at rest, with at least
        press_force_n) and those still moving, by name."""
        robot, lim = self.robot, self.lim
        q = robot.hand_qpos()
        qd = self.d.qvel[self.hand_driver_dofs]
        cmd = self.d.ctrl[robot.hand_actuator_ids]
        force = self.env._hand_force()
        pressing, moving = [], []
        for i in FLEXION_DOFS:
            if abs(qd[i]) > lim.stall_speed_rad_s:
                moving.append(HAND_DOF_NAMES[i])
            elif cmd[i] - q[i] > lim.stall_tolerance_rad and force[i] >= lim.press_force_n:
                pressing.append(HAND_DOF_NAMES[i])
        return pressing, moving

    def _at_closed_limit(self) -> bool:
        q = self.robot.hand_qpos()
        return bool(all(q[i] >= self.closed_rad[i] - self.lim.closed_margin_rad for i in FLEXION_DOFS))

    def _external_torque(self, kind: str | None) -> tuple[np.ndarray, str]:
        """Arm joint torques (7,) that contacts of the robot with what the plan does not allow cause,
        and the worst such contact's geoms."""
        m, d = self.m, self.d
        tau = np.zeros(7)
        worst, what = 0.0, ""
        allow_held = kind in CONTACT_SPANS
        f6 = np.zeros(6)
        jacp = np.zeros((3, m.nv))
        dofs = self.robot.arm_dof_adr
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            r1, r2 = self.robot_geoms[g1], self.robot_geoms[g2]
            if r1 == r2:
                continue  # not the robot, or the robot with itself
            other = g2 if r1 else g1
            if allow_held and self.held_geoms[other]:
                continue
            mujoco.mj_contactForce(m, d, i, f6)
            f_world = c.frame.reshape(3, 3).T @ f6[:3]
            body = int(m.geom_bodyid[g1 if r1 else g2])
            mujoco.mj_jac(m, d, jacp, None, c.pos, body)
            t = jacp[:, dofs].T @ f_world
            tau += t
            if np.abs(t).max() > worst:
                worst = float(np.abs(t).max())
                what = f"{_geom_name(m, g1)} / {_geom_name(m, g2)}"
        return tau, what

    def _track_slip(self) -> None:
        if self.hold_start_T is None:
            return
        T = self.scene.world.T_world_obj(self.held)
        rel = np.linalg.inv(self.robot.T_world_palm()) @ T
        self.slip_m = max(self.slip_m, float(np.linalg.norm(rel[:3, 3] - self.hold_start_T[:3, 3])))
        dR = rel[:3, :3] @ self.hold_start_T[:3, :3].T
        self.slip_deg = max(self.slip_deg, math.degrees(math.acos(float(np.clip((np.trace(dR) - 1) / 2, -1, 1)))))
        self.rise_m = max(self.rise_m, float(T[2, 3]) - self.hold_start_z)

    # ----------------------------------------------------------------- the end
    def _finish(self) -> tuple[str, str | None, float, str] | None:
        """Hold the last target until the arm rests there (or `timeout_s`), still monitoring."""
        traj, lim = self.traj, self.lim
        q_end = traj.q_arm_rad[-1]
        self.robot.set_arm_targets(q_end)
        t = float(traj.t_s[-1]) + 1.0 / traj.rate_hz
        period = 1.0 / traj.rate_hz
        steps = max(1, int(round(period / self.dt)))
        waited = 0.0
        span = self.traj.spans[-1] if self.traj.spans else None
        while True:
            q = self.robot.arm_qpos()
            qd = self.d.qvel[self.robot.arm_dof_adr]
            if np.abs(q - q_end).max() <= lim.settle_tolerance_rad and np.abs(qd).max() < 0.05:
                return None
            if waited >= lim.timeout_s:
                return ("timeout", span.kind if span else None, t,
                        f"the arm is {np.abs(q - q_end).max():.3f} rad from the last target {lim.timeout_s} s after the end")
            mujoco.mj_step(self.m, self.d, nstep=steps)
            waited += steps * self.dt
            t += steps * self.dt
            tau, what = self._external_torque(span.kind if span else None)
            if np.abs(tau).max() > lim.collision_torque_nm:
                return ("collision", span.kind if span else None, t, f"contact {what} while coming to rest")
            self._record(t, q_end)

    def _stop_hold(self) -> None:
        """A protective stop: the arm holds where it is, the hand keeps its command, the scene settles."""
        self.robot.set_arm_targets(np.clip(self.robot.arm_qpos(), self.robot.arm_limits[:, 0], self.robot.arm_limits[:, 1]))
        steps = max(1, int(round(1.0 / self.traj.rate_hz / self.dt)))
        t = self.t_hist[-1] if self.t_hist else 0.0
        for _ in range(int(round(self.lim.stop_hold_s * self.traj.rate_hz))):
            mujoco.mj_step(self.m, self.d, nstep=steps)
            t += steps * self.dt
            self._record(t, None)

    def _record(self, t_s: float, q_target: np.ndarray | None) -> None:
        self.t_hist.append(float(t_s))
        for name in self.poses:
            self.poses[name].append(self.scene.world.T_world_obj(name))
        q = self.robot.arm_qpos()
        self.trace["t_s"].append(float(t_s))
        self.trace["tracking_error_rad"].append(float(np.abs(q - q_target).max()) if q_target is not None else float("nan"))
        self.trace["hand_rad"].append(self.robot.hand_qpos())
        self.trace["hand_force"].append(self.env._hand_force())
        self.trace["external_torque_nm"].append(float(self.max_ext))

    def _render(self, renderer) -> np.ndarray:
        mujoco.mj_forward(self.m, self.d)
        return renderer.render(self.d, self.env.video_camera, rgb=True, depth=False).rgb

    def _frame(self, renderer, label: str) -> None:
        if label not in self.key_frames:
            self.key_frames[label] = self._render(renderer)

    def _report(self, failure, wall_s: float) -> ExecutionReport:
        env = self.env
        history = {
            "t_s": np.asarray(self.t_hist),
            "rate_hz": float(self.traj.rate_hz),
            "objects": {n: np.asarray(v) for n, v in self.poses.items()},
        }
        env._pose_history = history
        if self.grasp_state is not None:
            stalled, closed = self.grasp_state
        else:
            stalled, closed = bool(self._hand_status()[0]), self._at_closed_limit()
        sim_only: dict[str, Any] = {
            "pose_history": history,
            "held_object": self.held,
            "slip_m": self.slip_m if self.hold_start_T is not None else None,
            "slip_deg": self.slip_deg if self.hold_start_T is not None else None,
            "held_rise_m": self.rise_m if self.hold_start_T is not None else None,
            "true_T_world_obj": {n: self.scene.world.T_world_obj(n) for n in self.scene.world.objects},
            "physics_steps_s": self.sim_t,
        }
        artefacts: dict[str, str] = {}
        if env.record_video is not None and self.frames:
            artefacts.update(_write_video(env.record_video, env._executions, self.frames, self.key_frames,
                                          f"{env.scenario} seed {env.seed}: " + ("completed" if failure is None else failure[0])))
        done_t = float(self.t_hist[-1]) if self.t_hist else 0.0
        trace = {k: np.asarray(v) for k, v in self.trace.items()}
        common = dict(
            max_tracking_error_rad=self.max_err,
            final_state=env.robot_state(),
            hand_stalled=bool(stalled),
            hand_fully_closed=bool(closed),
            duration_s=min(done_t, self.traj.duration_s) if failure is not None else self.traj.duration_s,
            wall_s=wall_s,
            sim_only=sim_only,
            artefacts=artefacts,
            trace=trace,
        )
        if failure is None:
            detail = f"completed {self.traj.duration_s:.2f} s; max tracking error {self.max_err:.4f} rad"
            if self.held:
                detail += f"; held {self.held!r} pressing with {', '.join(self.pressing_at_grasp)}"
            return ExecutionReport(True, None, None, None, detail, **common)
        reason, span, t, detail = failure
        return ExecutionReport(False, reason, span, float(t), detail, **common)

    # ----------------------------------------------------------------- input checks
    def _check(self, traj: RobotTrajectory) -> None:
        robot = self.robot
        lo, hi = robot.arm_limits[:, 0], robot.arm_limits[:, 1]
        bad = (traj.q_arm_rad < lo - 1e-9) | (traj.q_arm_rad > hi + 1e-9)
        if bad.any():
            k, j = map(int, np.argwhere(bad)[0])
            raise EnvError(f"execute: sample {k}: {robot.arm_joint_names[j]} = {traj.q_arm_rad[k, j]:.4f} rad is "
                           f"outside [{lo[j]:.4f}, {hi[j]:.4f}]")
        hlo, hhi = robot.hand_limits[:, 0], robot.hand_limits[:, 1]
        bad = (traj.hand_rad < hlo - 1e-6) | (traj.hand_rad > hhi + 1e-6)
        if bad.any():
            k, j = map(int, np.argwhere(bad)[0])
            raise EnvError(f"execute: sample {k}: hand {HAND_DOF_NAMES[j]} = {traj.hand_rad[k, j]:.4f} rad is "
                           f"outside [{hlo[j]:.4f}, {hhi[j]:.4f}]")
        gap = np.abs(traj.q_arm_rad[0] - robot.arm_qpos()).max()
        if gap > self.lim.tracking_limit_rad:
            raise EnvError(f"execute: the trajectory starts {gap:.3f} rad from the robot's configuration "
                           f"(limit {self.lim.tracking_limit_rad} rad); plan from robot_state()")


def _write_video(folder: Path, index: int, frames: list[np.ndarray], key_frames: dict[str, np.ndarray],
                 title: str) -> dict[str, str]:
    import imageio.v2 as imageio

    from zerodex.contact_sheet import contact_sheet

    folder.mkdir(parents=True, exist_ok=True)
    video = folder / f"execute_{index}.mp4"
    sheet = folder / f"execute_{index}_keyframes.png"
    writer = imageio.get_writer(str(video), fps=VIDEO_FPS, codec="libx264", macro_block_size=8)
    try:
        for f in frames:
            writer.append_data(f)
    finally:
        writer.close()
    if key_frames:
        save_png(sheet, contact_sheet(key_frames, columns=3, title=title))
    return {"video": str(video), "key_frames": str(sheet)} if key_frames else {"video": str(video)}


def _draw_pose_errors(names: list[str], seed: int, dist_m: float, angle_deg: float) -> dict[str, np.ndarray]:
    """name -> 4x4 error (rotation about the object's origin, then a translation), in a fixed order."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x9E3779B9]))
    out = {}
    for name in sorted(names):
        t = rng.normal(size=3)
        axis = rng.normal(size=3)
        E = np.eye(4)
        E[:3, 3] = dist_m * t / np.linalg.norm(t)
        E[:3, :3] = _axis_angle(axis / np.linalg.norm(axis), math.radians(angle_deg))
        out[name] = E
    return out


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    x, y, z = axis
    K = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def _driver_dofs(m: mujoco.MjModel, robot) -> np.ndarray:
    """(6,) velocity addresses of the hand's driving joints (order HAND_DOF_NAMES)."""
    joints = [int(np.flatnonzero(m.jnt_qposadr == adr)[0]) for adr in robot.hand_driver_qpos_adr]
    return m.jnt_dofadr[joints].copy()


def _is_fixed(scene, name: str) -> bool:
    bid = scene.world.object_body_ids[name]
    jnt = scene.model.body_jntadr[bid]
    return bool(jnt < 0 or scene.model.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_FREE)


def _in_subtree(m: mujoco.MjModel, body: int, root: int) -> bool:
    while body > 0 and body != root:
        body = int(m.body_parentid[body])
    return body == root


def _geom_name(m: mujoco.MjModel, g: int) -> str:
    return mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom#{g}"

