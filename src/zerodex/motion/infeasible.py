"""Why a motion could not be planned: a value the next stage or the closed loop can act on.

`Infeasible(reason, waypoint, segment)`: reason is one of `unreachable`, `joint_limit`,
`collision:<geom a>/<geom b>`, `singular`, `too_fast` or `no_path` (transit planning gave up);
`waypoint` the first failing sample of the segment (None when it has none); `segment` the plan
segment it belongs to (transit, approach, close, carry, release, retreat).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from zerodex.motion.errors import MotionError

PLAIN_REASONS = frozenset({"unreachable", "joint_limit", "singular", "too_fast", "no_path"})
COLLISION_PREFIX = "collision:"


@dataclass(frozen=True)
class Infeasible:
    """A failed motion: why, at which waypoint of which segment, with a human detail line."""

    reason: str
    waypoint: int | None = None
    segment: str | None = None
    detail: str = ""

    def __post_init__(self) -> None:
        ok = self.reason in PLAIN_REASONS or (
            self.reason.startswith(COLLISION_PREFIX) and "/" in self.reason[len(COLLISION_PREFIX):]
        )
        if not ok:
            raise MotionError(
                f"infeasible: unknown reason {self.reason!r}; expected one of {sorted(PLAIN_REASONS)} "
                f"or 'collision:<geom a>/<geom b>'"
            )

    @property
    def kind(self) -> str:
        """The reason without the geom pair: 'collision' for every collision."""
        return "collision" if self.reason.startswith(COLLISION_PREFIX) else self.reason

    def in_segment(self, segment: str) -> Infeasible:
        """The same failure, labelled with the plan segment it happened in."""
        return replace(self, segment=segment)

    def to_json(self) -> dict[str, object]:
        return {"reason": self.reason, "waypoint": self.waypoint, "segment": self.segment, "detail": self.detail}
