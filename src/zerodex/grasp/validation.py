"""Six-axis validation of a grasp in MuJoCo physics, one fixed protocol (`ValidationProtocol`).

The hand is held at the grasp by a mocap mount (infinitely stiff), gravity is off and the object is
free: it moves only through contact and friction. Before the test the thumb and at least two
fingers must touch the object and no link may sink more than 1 cm into it. The fingers are then
driven from the grasp to the squeeze command; from that state, an external force along +x, -x, +y,
-y, +z, -z of the object frame and then a torque about the same six directions are applied one at
a time, each for a fixed duration from the same squeezed state. The grasp passes when under every
one the object ends less than 5 cm from and less than 15 degrees away from its pose before the
squeeze. The test stops at the first failing direction and names it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from zerodex.grasp.errors import GraspError
from zerodex.grasp.hand_model import FINGER_NAMES
from zerodex.grasp.scene import GRAVITY_M_S2, GraspScene

AXES: tuple[str, ...] = ("+fx", "-fx", "+fy", "-fy", "+fz", "-fz", "+tx", "-tx", "+ty", "-ty", "+tz", "-tz")
"""The twelve test directions, in the order they are applied: forces, then torques (object frame)."""


@dataclass(frozen=True)
class ValidationProtocol:
    """The fixed validation protocol (defaults are DexGraspBench's, plus torques).

    force_n / torque_nm: None means the object's weight (mass x 9.81 m/s^2) and the weight times the
    object's size (`GraspObject.size_m`, half its largest bounding-box extent) as the lever.
    squeeze_s: time given to the servos to go from the grasp to the squeeze command (no load).
    duration_s: time each direction's load is held. check_every_s: how often the object is looked at
    while loaded; a direction fails as soon as a limit is exceeded.
    touch_tolerance_m: a finger touches when its links come this close to the object at the grasp.
    """

    duration_s: float = 2.0
    squeeze_s: float = 0.3
    force_n: float | None = None
    torque_nm: float | None = None
    max_translation_m: float = 0.05
    max_rotation_deg: float = 15.0
    max_penetration_m: float = 0.01
    touch_tolerance_m: float = 0.002
    min_fingers_touching: int = 2
    check_every_s: float = 0.1

    def __post_init__(self) -> None:
        for name in ("duration_s", "squeeze_s", "max_translation_m", "max_rotation_deg", "max_penetration_m",
                     "check_every_s"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise GraspError(f"validation protocol: {name} must be positive, got {v}")
        for name in ("force_n", "torque_nm"):
            v = getattr(self, name)
            if v is not None and not (np.isfinite(v) and v >= 0):
                raise GraspError(f"validation protocol: {name} must be non-negative, got {v}")


@dataclass(frozen=True)
class AxisOutcome:
    """One direction's result: the object's displacement (m) and rotation (deg) at the end (or when it
    failed), relative to its pose before the squeeze."""

    axis: str
    passed: bool
    translation_m: float
    rotation_deg: float


@dataclass(frozen=True)
class ValidationResult:
    """The outcome of `validate_grasp`.

    passed: every check and every direction passed. reason: None when passed, else why, e.g.
    "penetration: index 12.3 mm", "touch: thumb and 2 fingers needed, touching middle",
    "squeeze: moved 7.3 cm, turned 40.2 deg" (the squeeze alone pushed the object away),
    "axis -fz: moved 6.1 cm" or "axis +tx: turned 21.4 deg".
    axes: the directions tested, in order, up to and including the first failing one.
    distances_m: each finger's (and the palm's) signed distance to the object at the grasp.
    """

    passed: bool
    reason: str | None
    axes: tuple[AxisOutcome, ...]
    penetration_m: float
    touching: tuple[str, ...]
    distances_m: dict[str, float]
    force_n: float
    torque_nm: float
    sim_steps: int
    wall_s: float

    @property
    def failed_axis(self) -> str | None:
        bad = [a.axis for a in self.axes if not a.passed]
        return bad[0] if bad else None


def validate_grasp(
    scene: GraspScene,
    T_obj_palm: np.ndarray,
    q_grasp_rad: np.ndarray,
    q_squeeze_rad: np.ndarray,
    protocol: ValidationProtocol = ValidationProtocol(),
) -> ValidationResult:
    """Run the protocol on `scene` for the hand at `T_obj_palm` closed to `q_grasp_rad`, squeezing to
    `q_squeeze_rad` (both (6,) rad, RH56 order)."""
    t0 = time.perf_counter()
    m, d = scene.model, scene.data
    mass = scene.mass_kg
    force = protocol.force_n if protocol.force_n is not None else mass * GRAVITY_M_S2
    torque = protocol.torque_nm if protocol.torque_nm is not None else mass * GRAVITY_M_S2 * scene.object.size_m
    pre = pre_load(scene, T_obj_palm, q_grasp_rad, q_squeeze_rad, protocol)

    def result(passed: bool, reason: str | None, axes: tuple[AxisOutcome, ...], steps: int) -> ValidationResult:
        return ValidationResult(passed, reason, axes, pre.penetration_m, pre.touching, pre.distances_m, force, torque,
                                steps, time.perf_counter() - t0)

    if pre.reason is not None:
        return result(False, pre.reason, (), pre.steps)
    steps = pre.steps
    squeezed = _save(m, d)
    n_load = max(1, int(round(protocol.duration_s / m.opt.timestep)))
    n_check = max(1, int(round(protocol.check_every_s / m.opt.timestep)))
    body = scene.object_body
    axes: list[AxisOutcome] = []
    for axis in AXES:
        _restore(m, d, squeezed)
        wrench = _wrench(axis, force, torque)
        outcome = None
        done = 0
        while done < n_load:
            n = min(n_check, n_load - done)
            d.xfrc_applied[body] = wrench
            mujoco.mj_step(m, d, n)
            done += n
            trans, rot = _displacement(scene)
            if beyond_limits(trans, rot, protocol) is not None:
                outcome = AxisOutcome(axis, False, trans, rot)
                break
        steps += done
        if outcome is None:
            trans, rot = _displacement(scene)
            outcome = AxisOutcome(axis, True, trans, rot)
        axes.append(outcome)
        if not outcome.passed:
            what = beyond_limits(outcome.translation_m, outcome.rotation_deg, protocol)
            d.xfrc_applied[body] = 0.0
            return result(False, f"axis {axis}: {what}", tuple(axes), steps)
    d.xfrc_applied[body] = 0.0
    return result(True, None, tuple(axes), steps)


def beyond_limits(translation_m: float, rotation_deg: float, protocol: ValidationProtocol) -> str | None:
    """How a displacement exceeds the protocol's limits, "moved 6.1 cm" or "turned 21.4 deg" (the
    translation named first), or None within them."""
    if translation_m >= protocol.max_translation_m:
        return f"moved {translation_m * 100:.1f} cm"
    if rotation_deg >= protocol.max_rotation_deg:
        return f"turned {rotation_deg:.1f} deg"
    return None


@dataclass(frozen=True)
class PreLoad:
    """The protocol's steps before any load (`pre_load`): the distances at the grasp (m, per finger
    and the palm), the deepest penetration (m), the fingers touching, the simulated steps, and why
    the grasp failed before a load (None: squeezed and ready for one)."""

    distances_m: dict[str, float]
    penetration_m: float
    touching: tuple[str, ...]
    steps: int
    reason: str | None


def pre_load(scene: GraspScene, T_obj_palm: np.ndarray, q_grasp_rad: np.ndarray, q_squeeze_rad: np.ndarray,
             protocol: ValidationProtocol) -> PreLoad:
    """Reset `scene` to the grasp, check the penetration and the touch rule, and squeeze (the object
    must stay within the displacement limits); the state is left squeezed. Shared by the six-axis
    validation and the carry validation (`carry.validate_carry`)."""
    m, d = scene.model, scene.data
    scene.set_grasp(T_obj_palm, q_grasp_rad)
    dist = scene.distances(distmax=0.05)
    penetration = max(0.0, -min(dist.values()))
    touching = tuple(f for f in FINGER_NAMES if dist[f] <= protocol.touch_tolerance_m)
    if penetration > protocol.max_penetration_m:
        worst = min(dist, key=dist.get)
        return PreLoad(dist, penetration, touching, 0, f"penetration: {worst} {penetration * 1000:.1f} mm")
    fingers = [f for f in touching if f != "thumb"]
    if "thumb" not in touching or len(fingers) < protocol.min_fingers_touching:
        return PreLoad(dist, penetration, touching, 0, f"touch: thumb and {protocol.min_fingers_touching} fingers "
                       f"needed, touching {', '.join(touching) or 'nothing'}")
    scene.set_ctrl(q_squeeze_rad)
    steps = max(1, int(round(protocol.squeeze_s / m.opt.timestep)))
    mujoco.mj_step(m, d, steps)
    trans, rot = _displacement(scene)
    if not (trans < protocol.max_translation_m and rot < protocol.max_rotation_deg):
        return PreLoad(dist, penetration, touching, steps, f"squeeze: moved {trans * 100:.1f} cm, turned {rot:.1f} deg")
    return PreLoad(dist, penetration, touching, steps, None)


@dataclass(frozen=True)
class SlipTrace:
    """The object's displacement over time under the protocol, without stopping at a failure.

    times_s (T,) from the start of a phase; each phase maps to (T, 2): translation (m) and rotation
    (deg) from the object's pose before the squeeze. phases: "squeeze" and then every axis of `AXES`,
    each load starting from the same squeezed state. Sampled every `sample_every_s`.
    """

    phases: dict[str, np.ndarray]
    times: dict[str, np.ndarray]

    def final(self, phase: str) -> tuple[float, float]:
        """(translation m, rotation deg) at the end of a phase."""
        t, r = self.phases[phase][-1]
        return float(t), float(r)

    def rate(self, phase: str, since_s: float = 0.5) -> tuple[float, float]:
        """Mean slip rate after `since_s` into the phase: (m/s, deg/s), from the first sample at or after
        `since_s` to the last (0 when the phase is shorter)."""
        t, x = self.times[phase], self.phases[phase]
        i = int(np.searchsorted(t, since_s))
        if i >= len(t) - 1:
            return 0.0, 0.0
        dt = t[-1] - t[i]
        return float((x[-1, 0] - x[i, 0]) / dt), float((x[-1, 1] - x[i, 1]) / dt)


def slip_trace(scene: GraspScene, T_obj_palm: np.ndarray, q_grasp_rad: np.ndarray, q_squeeze_rad: np.ndarray,
               protocol: ValidationProtocol = ValidationProtocol(), sample_every_s: float = 0.05) -> SlipTrace:
    """Run the protocol's squeeze and all twelve loads to their end, recording the object's displacement
    (a measurement of slip; `validate_grasp` is the pass/fail test and stops early)."""
    m, d = scene.model, scene.data
    mass = scene.mass_kg
    force = protocol.force_n if protocol.force_n is not None else mass * GRAVITY_M_S2
    torque = protocol.torque_nm if protocol.torque_nm is not None else mass * GRAVITY_M_S2 * scene.object.size_m
    n_sample = max(1, int(round(sample_every_s / m.opt.timestep)))
    dt = n_sample * m.opt.timestep

    def record(total_s: float) -> tuple[np.ndarray, np.ndarray]:
        n = max(1, int(round(total_s / (n_sample * m.opt.timestep))))
        out = [_displacement(scene)]
        for _ in range(n):
            mujoco.mj_step(m, d, n_sample)
            out.append(_displacement(scene))
        return np.arange(n + 1) * dt, np.array(out)

    scene.set_grasp(T_obj_palm, q_grasp_rad)
    scene.set_ctrl(q_squeeze_rad)
    times, phases = {}, {}
    times["squeeze"], phases["squeeze"] = record(protocol.squeeze_s)
    squeezed = _save(m, d)
    body = scene.object_body
    for axis in AXES:
        _restore(m, d, squeezed)
        d.xfrc_applied[body] = _wrench(axis, force, torque)
        times[axis], phases[axis] = record(protocol.duration_s)
    d.xfrc_applied[body] = 0.0
    return SlipTrace(phases, times)


def _wrench(axis: str, force: float, torque: float) -> np.ndarray:
    """The (6,) xfrc_applied of one test direction ("+fx" ... "-tz"): force then torque, world axes."""
    wrench = np.zeros(6)
    k = "xyz".index(axis[2])
    sign = 1.0 if axis[0] == "+" else -1.0
    if axis[1] == "f":
        wrench[k] = sign * force
    else:
        wrench[3 + k] = sign * torque
    return wrench


def _displacement(scene: GraspScene) -> tuple[float, float]:
    """Translation (m) and rotation angle (deg) of the object from the identity (its reset pose);
    NaN positions (a diverged simulation) count as infinitely far.

    Read from the body's position and unit quaternion (angle = 2 atan2(|xyz|, |w|), the same angle
    as from the rotation matrix's trace) with scalar math: it runs every 0.1 s of every load, and
    numpy's small-array calls cost more than the arithmetic."""
    b = scene.object_body
    x, y, z = scene.data.xpos[b]
    w, qx, qy, qz = scene.data.xquat[b]
    if not math.isfinite(x + y + z + w + qx + qy + qz):  # a NaN or inf anywhere makes the sum non-finite
        return float("inf"), float("inf")
    trans = math.sqrt(x * x + y * y + z * z)
    return trans, math.degrees(2.0 * math.atan2(math.sqrt(qx * qx + qy * qy + qz * qz), abs(w)))


_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def _save(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    state = np.zeros(mujoco.mj_stateSize(m, _STATE))
    mujoco.mj_getState(m, d, state, _STATE)
    return state


def _restore(m: mujoco.MjModel, d: mujoco.MjData, state: np.ndarray) -> None:
    mujoco.mj_setState(m, d, state, _STATE)
    mujoco.mj_forward(m, d)
