"""The values a manipulation plan is made of: grasp candidates, timed segments, the whole plan.

`GraspCandidate` is the input the motion stage needs from a grasp (the grasp package does not
exist yet): the palm pose in the object frame, a score, and the hand's open and closed commands.
`MotionPlan` is the sequence the robot executes: transit, approach, close, carry, release,
retreat, return, each a timed arm trajectory with the hand command at its start and end.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from zerodex.geometry.errors import GeometryError
from zerodex.geometry.se3 import rigid_transform
from zerodex.motion.errors import MotionError

SEGMENT_KINDS = ("transit", "approach", "close", "carry", "skill", "put_down", "release", "retreat", "return")
"""The segments of a pick-and-place (or tool-use) plan, in execution order. A pick-and-place has
one `carry`; a tool use has a free `carry` to the skill's start, the binding `skill` and a free
`put_down` (either free part absent when the skill starts or ends the trajectory)."""
HOLDING_KINDS = frozenset({"close", "carry", "skill", "put_down", "release"})
"""Segments during which the object is in (or closing into, opening out of) the hand."""
CARRYING_KINDS = frozenset({"carry", "skill", "put_down"})
"""Segments during which the hand holds the object (the env's spans mark it held)."""


LIMIT_TOLERANCE_RAD = 1e-6
"""How far past a joint limit the planner's limit check lets a configuration be
(`ArmLimits.first_violation`)."""


def hold_within_tolerance(q_rad: np.ndarray, limits_rad: np.ndarray,
                          tolerance_rad: float = LIMIT_TOLERANCE_RAD) -> np.ndarray:
    """(T, 7) samples with each joint value past its limit (`limits_rad` (7, 2)) by at most
    `tolerance_rad` put on the limit; other values unchanged."""
    q = np.array(q_rad, dtype=np.float64)
    lo, hi = limits_rad[:, 0], limits_rad[:, 1]
    below = (q < lo) & (q >= lo - tolerance_rad)
    above = (q > hi) & (q <= hi + tolerance_rad)
    q[below] = np.broadcast_to(lo, q.shape)[below]
    q[above] = np.broadcast_to(hi, q.shape)[above]
    return q


@dataclass(frozen=True, eq=False)
class GraspCandidate:
    """A grasp as motion needs it.

    T_obj_palm        (4, 4) palm pose in the object frame (palm z: the approach direction)
    score             higher is better; candidates are tried in decreasing score
    hand_closed_rad   (6,) hand driver angles holding the object (RH56 order)
    hand_open_rad     (6,) pregrasp hand angles, or None for the fully open hand
    label             a name for reports
    approach_palm     (3,) unit direction (palm frame) of the straight approach onto the grasp and
                      back out on the retreat, or None for the palm's z
    """

    T_obj_palm: np.ndarray
    score: float
    hand_closed_rad: np.ndarray
    hand_open_rad: np.ndarray | None = None
    label: str = ""
    approach_palm: np.ndarray | None = None

    def __post_init__(self) -> None:
        try:
            T = rigid_transform(self.T_obj_palm, f"grasp {self.label!r}: T_obj_palm")
        except GeometryError as exc:
            raise MotionError(str(exc)) from None
        object.__setattr__(self, "T_obj_palm", T)
        for name in ("hand_closed_rad", "hand_open_rad"):
            v = getattr(self, name)
            if v is None:
                continue
            v = np.asarray(v, dtype=np.float64)
            if v.shape != (6,) or not np.all(np.isfinite(v)):
                raise MotionError(f"grasp {self.label!r}: {name} must be 6 finite angles, got {v.tolist()}")
            object.__setattr__(self, name, v)
        if not np.isfinite(self.score):
            raise MotionError(f"grasp {self.label!r}: score must be finite")
        if self.approach_palm is not None:
            d = np.asarray(self.approach_palm, dtype=np.float64).reshape(-1)
            if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) < 1e-9 or d[2] <= 0:
                raise MotionError(f"grasp {self.label!r}: approach_palm must be a finite 3-vector pointing out of "
                                  f"the palm (z > 0), got {np.asarray(self.approach_palm).tolist()}")
            object.__setattr__(self, "approach_palm", d / np.linalg.norm(d))

    def __setstate__(self, state: dict) -> None:
        """Unpickle; a candidate pickled before `approach_palm` existed approaches along the palm's z."""
        self.__dict__.update({"approach_palm": None, **dict(state)})


def candidate_from_grasp(grasp, label: str | None = None, hold_scale: float = 1.0) -> GraspCandidate:
    """The motion stage's view of a `zerodex.grasp.Grasp` (same palm frame: the robot
    description's palm site): its palm pose and score, its pregrasp command as the open hand and,
    as the closed one, its squeeze command, or with `hold_scale` its squeeze margin (squeeze minus
    grasp, per DoF) times `hold_scale` added to the grasp command, clipped to the hand's driver
    ranges (`hold_command`)."""
    return GraspCandidate(
        T_obj_palm=grasp.T_obj_palm,
        score=float(grasp.score),
        hand_closed_rad=hold_command(grasp.q_grasp_rad, grasp.q_squeeze_rad, hold_scale),
        hand_open_rad=grasp.q_pregrasp_rad,
        label=label if label is not None else f"{grasp.object_name}/{grasp.method}",
        approach_palm=getattr(grasp, "approach_palm", None),
    )


def hold_command(q_grasp_rad: np.ndarray, q_squeeze_rad: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """(6,) hand command that holds a grasp: `q_grasp_rad` plus `scale` times the squeeze margin
    (`q_squeeze_rad` - `q_grasp_rad`), clipped to the driver ranges. A DoF with no margin (one that
    touched nothing, or one cut back on the support) keeps its squeeze. Each finger's servo presses
    in proportion to how far its command lies past where the contact stopped it (kp 5 N m/rad, up to
    its 1 N m limit: `zerodex.robot.hand_drive`), so the scale sets the grip's force."""
    from zerodex.robot import driver_ranges_rad

    if not (np.isfinite(scale) and scale > 0):
        raise MotionError(f"hold_command: scale must be positive, got {scale}")
    q_grasp = np.asarray(q_grasp_rad, dtype=np.float64).reshape(-1)
    q_squeeze = np.asarray(q_squeeze_rad, dtype=np.float64).reshape(-1)
    if q_grasp.shape != (6,) or q_squeeze.shape != (6,) or not (np.all(np.isfinite(q_grasp)) and np.all(np.isfinite(q_squeeze))):
        raise MotionError("hold_command: the grasp and squeeze commands must be 6 finite angles each")
    if scale == 1.0:
        return q_squeeze
    lim = driver_ranges_rad()
    return np.clip(q_grasp + scale * (q_squeeze - q_grasp), lim[:, 0], lim[:, 1])


@dataclass(frozen=True)
class Segment:
    """One timed piece of a plan.

    kind            one of SEGMENT_KINDS
    t_s             (N,) absolute times from the plan's start
    q_rad, qd_rad_s (N, 7) arm angles and velocities
    hand_start_rad, hand_end_rad   (6,) hand command at the start and the end (linear between)
    binding         the timing is the skill's (kept, not re-timed)
    planner         how the path was found: straight, rrtconnect, tracking_ik, hold
    plan_ms         time spent planning and checking it
    """

    kind: str
    t_s: np.ndarray
    q_rad: np.ndarray
    qd_rad_s: np.ndarray
    hand_start_rad: np.ndarray
    hand_end_rad: np.ndarray
    binding: bool = False
    planner: str = ""
    plan_ms: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in SEGMENT_KINDS:
            raise MotionError(f"segment: kind must be one of {SEGMENT_KINDS}, got {self.kind!r}")
        n = len(np.asarray(self.t_s))
        if np.asarray(self.q_rad).shape != (n, 7) or np.asarray(self.qd_rad_s).shape != (n, 7):
            raise MotionError(f"segment {self.kind}: q_rad and qd_rad_s must be ({n}, 7)")

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])

    def hand_at(self, t_s: np.ndarray) -> np.ndarray:
        """(len(t_s), 6) hand commands, moving linearly from start to end over the segment."""
        t = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
        span = max(self.duration_s, 1e-9)
        a = np.clip((t - self.t_s[0]) / span, 0.0, 1.0)[:, None]
        return (1 - a) * self.hand_start_rad[None] + a * self.hand_end_rad[None]


@dataclass(frozen=True)
class MotionPlan:
    """A feasible arm-hand plan: its segments in order, for the grasp it was planned with."""

    segments: tuple[Segment, ...]
    grasp: GraspCandidate
    object_name: str
    checks: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.segments:
            raise MotionError("motion plan: needs at least one segment")

    @property
    def duration_s(self) -> float:
        return float(self.segments[-1].t_s[-1] - self.segments[0].t_s[0])

    def segment(self, kind: str) -> Segment:
        for seg in self.segments:
            if seg.kind == kind:
                return seg
        raise MotionError(f"motion plan: no segment {kind!r} (has {[s.kind for s in self.segments]})")

    def sampled(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The whole plan at its control rate: t_s (N,), q_rad (N, 7), qd_rad_s (N, 7), hand_rad (N, 6)."""
        t, q, qd, hand = [], [], [], []
        for i, seg in enumerate(self.segments):
            keep = slice(1, None) if i > 0 else slice(None)  # a segment starts where the last ended
            t.append(seg.t_s[keep])
            q.append(seg.q_rad[keep])
            qd.append(seg.qd_rad_s[keep])
            hand.append(seg.hand_at(seg.t_s)[keep])
        return np.concatenate(t), np.concatenate(q), np.concatenate(qd), np.concatenate(hand)

    def robot_trajectory(self):
        """The plan as the environment executes it: a `zerodex.env.RobotTrajectory` at the plan's
        control rate, one span per segment; the carry, skill and put_down spans hold the object.
        A joint the planner accepted past its limit by no more than its check's tolerance
        (`LIMIT_TOLERANCE_RAD`: the IK's solutions touch the limits) is set on the limit; larger
        overshoots stay, for the environment to refuse."""
        from zerodex.env import RobotTrajectory, TrajectorySpan
        from zerodex.robot import ARM_JOINT_LIMITS_RAD

        t, q, qd, hand = self.sampled()
        q = hold_within_tolerance(q, np.asarray(ARM_JOINT_LIMITS_RAD, dtype=np.float64))
        spans, at = [], 0
        for i, seg in enumerate(self.segments):
            n = len(seg.t_s) - (1 if i > 0 else 0)
            if n <= 0:
                continue
            spans.append(TrajectorySpan(seg.kind, at, at + n, self.object_name if seg.kind in CARRYING_KINDS else None,
                                        seg.binding))
            at += n
        dt = np.diff(t)
        rate = 1.0 / float(np.median(dt)) if len(dt) else 1.0
        return RobotTrajectory(t - t[0], q, qd, hand, tuple(spans), rate)

    def to_json(self) -> dict[str, object]:
        """A JSON-ready summary with every segment's samples (radians, seconds)."""
        return {
            "format": "zerodex-motion-plan",
            "version": 1,
            "object": self.object_name,
            "grasp": {
                "label": self.grasp.label,
                "score": self.grasp.score,
                "T_obj_palm": self.grasp.T_obj_palm.tolist(),
                "hand_closed_rad": self.grasp.hand_closed_rad.tolist(),
                "approach_palm": None if self.grasp.approach_palm is None else self.grasp.approach_palm.tolist(),
            },
            "duration_s": self.duration_s,
            "checks": dict(self.checks),
            "segments": [
                {
                    "kind": s.kind,
                    "planner": s.planner,
                    "binding": s.binding,
                    "plan_ms": s.plan_ms,
                    "t_s": s.t_s.tolist(),
                    "q_rad": s.q_rad.tolist(),
                    "qd_rad_s": s.qd_rad_s.tolist(),
                    "hand_start_rad": s.hand_start_rad.tolist(),
                    "hand_end_rad": s.hand_end_rad.tolist(),
                }
                for s in self.segments
            ],
        }
