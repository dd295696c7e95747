"""Tally of ray-voting ballots: each view names up to top_m candidate indices, best first.

Counting rule: a candidate's score is the number of views that named it (any rank within top_m).
Ties are broken, in order, by the higher summed rank weight (rank r, 0-based, weighs
(top_m - r) / top_m, so a first choice weighs 1), then by the depth nearer the median depth of all
counted votes, then by the smaller index. The winner's world point is the result.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from zerodex.grounding.errors import NoVotesError, VotingError

#: Names of the rule that separated the winner from the runner-up, in the order they are applied.
TIE_RULES = ("votes", "rank_weight", "median_depth", "index")


@dataclass(frozen=True)
class Ballot:
    """One view's answer: candidate indices, best first.

    drawn_indices: the candidates that were drawn in that view; a vote for any other is rejected
        (the VLM cannot have seen it). None: every candidate counts as drawn.
    """

    view: str
    ranked_indices: tuple[int, ...]
    drawn_indices: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "ranked_indices", _int_tuple(self.ranked_indices, self.view, "ranked_indices"))
        if self.drawn_indices is not None:
            object.__setattr__(self, "drawn_indices", _int_tuple(self.drawn_indices, self.view, "drawn_indices"))


@dataclass(frozen=True)
class RejectedVote:
    """A vote that was not counted; reason is one of out_of_range, not_drawn, duplicate, beyond_top_m."""

    view: str
    index: int
    reason: str


@dataclass(frozen=True)
class CandidateTally:
    """Votes for one candidate: how many views, the summed rank weight, and which views (in ballot order)."""

    index: int
    votes: int
    rank_weight: float
    views: tuple[str, ...]


@dataclass(frozen=True, eq=False)
class VoteResult:
    """Outcome of a tally.

    winner_index: the winning candidate; point_world (3,) its world point; depth_m its depth.
    tallies: every candidate with at least one vote, best first under the counting rule.
    decided_by: the rule in TIE_RULES that separated the winner from the runner-up ("votes" when
        it won outright or had no rival).
    median_depth_m: median depth of all counted votes (the tie-break reference).
    ballots_counted: views with at least one counted vote; rejected: votes not counted, with why.
    """

    winner_index: int
    point_world: np.ndarray
    depth_m: float
    tallies: tuple[CandidateTally, ...]
    decided_by: str
    median_depth_m: float
    ballots_counted: tuple[str, ...]
    rejected: tuple[RejectedVote, ...]
    top_m: int


def rank_weight(rank: int, top_m: int) -> float:
    """Weight of a vote at 0-based `rank` among at most `top_m`: (top_m - rank) / top_m."""
    return (top_m - rank) / top_m


def tally_votes(
    ballots: Sequence[Ballot],
    candidates_world: np.ndarray,
    top_m: int = 3,
    depths_m: np.ndarray | None = None,
) -> VoteResult:
    """Count the ballots over (N, 3) world candidates and return the winner (rule: module docstring).

    depths_m: (N,) depth of each candidate along the reference ray; default: the index, which orders
        ray candidates the same way since they are generated near to far.
    Raises NoVotesError when no ballot has a valid vote, listing every view and why it counted none.
    """
    pts = np.asarray(candidates_world, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] == 0:
        raise VotingError(f"candidates_world must have shape (N, 3) with N >= 1, got {pts.shape}")
    n = pts.shape[0]
    if not isinstance(top_m, (int, np.integer)) or top_m < 1:
        raise VotingError(f"top_m must be a positive integer, got {top_m!r}")
    depth = np.arange(n, dtype=np.float64) if depths_m is None else np.asarray(depths_m, dtype=np.float64).reshape(-1)
    if depth.shape != (n,) or not np.all(np.isfinite(depth)):
        raise VotingError(f"depths_m must be {n} finite values, got shape {depth.shape}")
    names = [b.view for b in ballots]
    if len(set(names)) != len(names):
        raise VotingError(f"each view may cast one ballot, got views {names}")

    votes = np.zeros(n, dtype=int)
    weight = np.zeros(n)
    voters: list[list[str]] = [[] for _ in range(n)]
    rejected: list[RejectedVote] = []
    counted_views: list[str] = []
    counted_depths: list[float] = []
    for ballot in ballots:
        drawn = None if ballot.drawn_indices is None else set(ballot.drawn_indices)
        seen: set[int] = set()
        rank = 0
        for index in ballot.ranked_indices:
            if not 0 <= index < n:
                rejected.append(RejectedVote(ballot.view, index, "out_of_range"))
            elif drawn is not None and index not in drawn:
                rejected.append(RejectedVote(ballot.view, index, "not_drawn"))
            elif index in seen:
                rejected.append(RejectedVote(ballot.view, index, "duplicate"))
            elif rank >= top_m:
                rejected.append(RejectedVote(ballot.view, index, "beyond_top_m"))
            else:
                seen.add(index)
                votes[index] += 1
                weight[index] += rank_weight(rank, top_m)
                voters[index].append(ballot.view)
                counted_depths.append(float(depth[index]))
                rank += 1
        if seen:
            counted_views.append(ballot.view)

    if not counted_views:
        if not ballots:
            why = "no view cast a ballot"
        else:
            parts = []
            for ballot in ballots:
                mine = [r for r in rejected if r.view == ballot.view]
                if not ballot.ranked_indices:
                    parts.append(f"'{ballot.view}': no candidate named")
                else:
                    parts.append(f"'{ballot.view}': " + ", ".join(f"{r.index} {r.reason}" for r in mine))
            why = "; ".join(parts)
        raise NoVotesError(f"ray voting: no valid vote among {n} candidates ({why})")

    median = float(np.median(counted_depths))
    voted = np.flatnonzero(votes > 0)

    def key(i: int) -> tuple[float, float, float, int]:
        return (-float(votes[i]), -round(float(weight[i]), 12), round(abs(float(depth[i]) - median), 12), int(i))

    ranked = sorted(voted.tolist(), key=key)
    winner = ranked[0]
    decided_by = "votes"
    if len(ranked) > 1:
        a, b = key(ranked[0]), key(ranked[1])
        decided_by = next(rule for rule, x, y in zip(TIE_RULES, a, b) if x != y)
    tallies = tuple(
        CandidateTally(index=int(i), votes=int(votes[i]), rank_weight=float(weight[i]), views=tuple(voters[i]))
        for i in ranked
    )
    point = pts[winner].copy()
    point.setflags(write=False)
    return VoteResult(
        winner_index=int(winner),
        point_world=point,
        depth_m=float(depth[winner]),
        tallies=tallies,
        decided_by=decided_by,
        median_depth_m=median,
        ballots_counted=tuple(counted_views),
        rejected=tuple(rejected),
        top_m=int(top_m),
    )


def _int_tuple(values: Sequence[int], view: str, field_name: str) -> tuple[int, ...]:
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise VotingError(f"ballot of view '{view}': field '{field_name}' must hold integers, got {v!r}")
        out.append(int(v))
    return tuple(out)
