"""What the robot knows about an attempt without the VLM, and how it overrules the verifier.

`assess_attempt(report, known_before, known_after)` reads the single-step pipeline's report and
the known objects (a pose estimator's, on a rig as in the simulator) before and after the attempt:

    no_execution:<code>      a stage before execution failed: the robot did not act at all
    hand_closed_on_nothing   the hand ran to its command or closed limit at the grasp (grasp_lost
                             in the approach or close span; or a completed run with a fully
                             closed, unstalled hand)
    grasp_lost_in_carry      the fingers stopped pressing while the trajectory held the object
    execution:<reason>       any other stop (collision, tracking_error, timeout, stopped, driver_error)
    object_not_moved         pick mode, execution completed: the grasped object is re-found within
                             `moved_min_m` of where it was before the attempt
    object_off_target        pick mode, execution completed: it is re-found more than
                             `off_target_m` from where the object trajectory ends, and not over
                             the known object the trajectory put it in or on (a fruit dropped
                             into a basket rolls to its side: it is in the basket, not off target)

`combine(verifier, evidence, ran_clean_before)` states the rule: a verifier "succeeded" (or
"unclear") is overruled to "failed" when any of these holds; a verifier "failed" is never overruled
(the images are the truth, and a false failure costs one retry, a false success costs the task).
One exception: an attempt that did not act at all (`no_execution` only) says nothing about whether
its subtask holds, only that this attempt did not achieve it. When an earlier attempt of the same
subtask ran with no robot-side failure (`ran_clean_before`) and the verifier now says "succeeded",
the earlier attempt is what achieved it (the verifier had judged that one falsely "failed", and
the retry then found the object already in its place, where no grasp or motion fits): the
verifier's word stands.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from zerodex.known_objects import KnownObject

#: A grasped object re-found closer than this to where it was did not move (metres).
MOVED_MIN_M = 0.02
#: A placed object re-found further than this from the trajectory's end missed its place (metres).
OFF_TARGET_M = 0.08
#: Spans in which a grasp_lost means the hand closed on nothing (not a drop during the carry).
GRASP_SPANS = ("approach", "close")


@dataclass(frozen=True)
class AttemptEvidence:
    """The robot-side judgement of one attempt: `failed` when any reason was found.

    object: the object the attempt grounded (None before grounding); moved_m: how far its known
    pose moved during the attempt; off_target_m: its distance from the trajectory's end (pick mode)."""

    failed: bool
    reasons: tuple[str, ...]
    object: str | None = None
    moved_m: float | None = None
    off_target_m: float | None = None

    @property
    def did_not_act(self) -> bool:
        """The attempt failed before the robot moved: every reason is `no_execution:`."""
        return self.failed and all(r.startswith("no_execution:") for r in self.reasons)

    def summary(self) -> str:
        """One line for the verification prompt and the log."""
        parts = []
        if self.object is not None:
            parts.append(f"grounded object {self.object}")
        if self.moved_m is not None:
            parts.append(f"it moved {self.moved_m * 100:.1f} cm")
        if self.off_target_m is not None:
            parts.append(f"{self.off_target_m * 100:.1f} cm from the planned end")
        head = "robot-side failure: " + ", ".join(self.reasons) if self.failed else "no robot-side failure"
        return head + ("; " + ", ".join(parts) if parts else "")

    def to_json(self) -> dict[str, Any]:
        return {"failed": self.failed, "reasons": list(self.reasons), "object": self.object,
                "moved_m": self.moved_m, "off_target_m": self.off_target_m}


def assess_attempt(
    report: Any,
    known_before: Sequence[KnownObject],
    known_after: Sequence[KnownObject],
    moved_min_m: float = MOVED_MIN_M,
    off_target_m: float = OFF_TARGET_M,
) -> AttemptEvidence:
    """The evidence of one attempt (see the module docstring). `report` is an `EpisodeReport`."""
    reasons: list[str] = []
    failure = report.failure
    grounding = report.values.get("grounding")
    obj = getattr(grounding, "manipulated_object", None)
    if failure is not None and failure.stage != "execution":
        return AttemptEvidence(True, (f"no_execution:{failure.code}",), obj)
    execution = report.values.get("execution") or report.failed_value
    if failure is not None:
        span = getattr(execution, "failed_span", None)
        if failure.reason == "grasp_lost":  # a drop in the carry also closes the hand fully: the span tells
            reasons.append("hand_closed_on_nothing" if span in GRASP_SPANS else "grasp_lost_in_carry")
        else:
            reasons.append(f"execution:{failure.reason}")
    elif execution is not None and getattr(execution, "hand_fully_closed", False) and not getattr(execution, "hand_stalled", True):
        reasons.append("hand_closed_on_nothing")
    moved = off = None
    before = {o.name: o for o in known_before}
    after = {o.name: o for o in known_after}
    if obj is not None and obj in before and obj in after:
        moved = float(np.linalg.norm(after[obj].T_world_obj[:3, 3] - before[obj].T_world_obj[:3, 3]))
        traj = report.values.get("trajectory")
        if failure is None and getattr(grounding, "mode", None) == "pick":
            if moved < moved_min_m:
                reasons.append("object_not_moved")
            if traj is not None and getattr(traj, "kind", "transfer") == "transfer":
                end = np.asarray(traj.T_world_obj[-1])[:3, 3]
                off = float(np.linalg.norm(after[obj].T_world_obj[:3, 3] - end))
                if off > off_target_m and not _over_place(after[obj], end, known_after):
                    reasons.append("object_off_target")
    elif obj is not None and obj in before and obj not in after and failure is None:
        reasons.append("object_not_found")
    return AttemptEvidence(bool(reasons), tuple(reasons), obj, moved, off)


def _over_place(obj: KnownObject, end_world: np.ndarray, known: Sequence[KnownObject]) -> bool:
    """Whether `obj`'s centre lies over a known object that holds the trajectory's end: one, not the
    object itself nor a support (the table: anything is over it), whose horizontal bounds contain
    the end and whose height range reaches up to it (what the object was released into or onto),
    with the object's centre inside those bounds and above their bottom."""
    from zerodex.actions.transfer import object_bounds_world
    from zerodex.motion.robot_model import SUPPORT_NAMES

    lo_o, hi_o = object_bounds_world(obj)
    centre = 0.5 * (lo_o + hi_o)
    for place in known:
        if place.name == obj.name or place.name in SUPPORT_NAMES:
            continue
        lo, hi = object_bounds_world(place)
        holds_end = bool(np.all(lo[:2] <= end_world[:2]) and np.all(end_world[:2] <= hi[:2])
                         and lo[2] <= end_world[2] <= hi[2] + PLACE_ABOVE_M)
        if holds_end and np.all(lo[:2] <= centre[:2]) and np.all(centre[:2] <= hi[:2]) and centre[2] >= lo[2]:
            return True
    return False


#: How far above a place's top (m) the trajectory's end may lie and still be released onto it
#: (the transfer lets go 3 cm above the top, plus the object's own height under its origin).
PLACE_ABOVE_M = 0.25


@dataclass(frozen=True)
class Judgement:
    """The verifier's word and the evidence, combined: `outcome` succeeded / failed, `overruled`
    when the evidence turned a verifier success (or an unclear answer) into a failure."""

    outcome: str
    overruled: bool
    why: str


def combine(verifier_outcome: str, evidence: AttemptEvidence, ran_clean_before: bool = False) -> Judgement:
    """The rule of the module docstring. `ran_clean_before`: an earlier attempt of the same subtask
    executed with no robot-side failure."""
    if verifier_outcome == "failed":
        return Judgement("failed", False, "the verifier saw it fail" + (f" ({', '.join(evidence.reasons)})" if evidence.failed else ""))
    if verifier_outcome == "succeeded" and ran_clean_before and evidence.did_not_act:
        return Judgement("succeeded", False, "the verifier sees the subtask achieved; this attempt did not act "
                         f"({', '.join(evidence.reasons)}), an earlier one of it ran clean")
    if evidence.failed:
        return Judgement("failed", True, f"the verifier said {verifier_outcome}, overruled by {', '.join(evidence.reasons)}")
    if verifier_outcome == "unclear":
        return Judgement("succeeded", False, "the verifier was unsure and the robot sensed nothing wrong")
    return Judgement("succeeded", False, "the verifier saw it succeed and the robot sensed nothing wrong")
