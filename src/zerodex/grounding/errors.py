"""Errors of the grounding layer: each failed stage raises its own subclass with a reason code.

`reason` is a short stable code (for benchmark tallies and grounding.json); the message says why.
"""

from __future__ import annotations

from zerodex.errors import ZeroDexError


class GroundingError(ZeroDexError):
    """A grounding stage could not produce its result; `reason` is a short machine-readable code."""

    reason: str = "grounding_failed"

    def __init__(self, message: str, reason: str | None = None) -> None:
        super().__init__(message)
        if reason is not None:
            self.reason = reason


class MarkerError(GroundingError):
    """Markers could not be drawn: wrong image size or type, or malformed candidate arrays."""

    reason = "bad_marker_input"


class VotingError(GroundingError):
    """Ray-voting ballots could not be tallied (malformed input)."""

    reason = "bad_ballots"


class NoVotesError(VotingError):
    """No view cast a valid vote for any candidate, so ray voting has no winner."""

    reason = "no_votes"


class AffordanceError(GroundingError):
    """The affordance region could not be computed (malformed input)."""

    reason = "bad_affordance_input"


class EmptyAffordanceRegionError(AffordanceError):
    """No mesh vertex reached the inclusion threshold; `reason` says which way it failed.

    Reasons: "no_boxes" (no view gave a box), "not_visible" (no view with a box saw any vertex),
    "boxes_miss_object" (no visible vertex fell in any box), "boxes_disagree" (vertices fell in
    boxes, but none in at least tau of the views that saw it).
    """

    reason = "empty_region"


class RefinementError(GroundingError):
    """Collision-aware refinement could not run (malformed input, e.g. an empty mesh)."""

    reason = "bad_refinement_input"


class NoCollisionFreePlacementError(RefinementError):
    """Every position of the local search grid leaves the object penetrating the scene."""

    reason = "no_collision_free_placement"


class DepthLiftError(GroundingError):
    """A pixel could not be lifted with depth: outside the image, or no valid depth near it."""

    reason = "no_valid_depth"


class StereoDepthError(GroundingError):
    """Stereo depth could not be computed: unsuitable camera pair or images."""

    reason = "bad_stereo_pair"


class PlanError(GroundingError):
    """Reference grounding gave no usable plan (no target, no point to localize, unknown reference view)."""

    reason = "bad_plan"


class LiftError(GroundingError):
    """A keypoint could not be lifted to 3D: triangulation was not accepted and ray voting failed."""

    reason = "lift_failed"


class ObjectMatchError(GroundingError):
    """No known object of the capture lies near the lifted grasp point, so there is no mesh to use."""

    reason = "no_object_near_grasp"
