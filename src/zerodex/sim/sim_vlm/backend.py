"""`SimulatedVLM`: a `zerodex.vlm` backend that answers every query kind from simulator ground truth.

Its name is "sim" and its model "sim:<profile>" (e.g. "sim:default"), so logs, caches and
reports never mistake its answers for a real model's. Answers depend only on the ground truth,
the noise profile, the seed and the query; the optional latency model sleeps, seeded, per query.
"""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

from zerodex.sim.sim_vlm.answering import answer_query
from zerodex.sim.sim_vlm.errors import MissingGroundTruthError, SimVLMError
from zerodex.sim.sim_vlm.profile import DEFAULT_PROFILE_NAME, NoiseProfile, load_profile
from zerodex.sim.sim_vlm.rng import query_rng
from zerodex.sim.sim_vlm.truth import SimTruth
from zerodex.vlm.backend import VLMBackend, VLMReply
from zerodex.vlm.calllog import CallLog
from zerodex.vlm.errors import VLMConfigError, VLMQueryError
from zerodex.vlm.queries import VLMQuery


class SimulatedVLM(VLMBackend):
    """Simulated VLM over `truth` (a `SimTruth`, or a simulator scene / ground truth it can convert).

    profile: a shipped profile name ("default", "perfect", "hard"), a TOML path or a `NoiseProfile`.
    seed: non-negative integer; the same seed gives the same answers to the same queries.
    A capture without simulator ground truth is refused with `MissingGroundTruthError`.
    """

    name = "sim"

    def __init__(
        self,
        truth: Any,
        profile: str | Path | NoiseProfile = DEFAULT_PROFILE_NAME,
        seed: int = 0,
        *,
        max_concurrency: int = 8,
        call_log: CallLog | None = None,
    ) -> None:
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise VLMConfigError(f"sim: seed must be a non-negative integer, got {seed!r}")
        try:
            self.profile = load_profile(profile)
        except SimVLMError as exc:
            raise VLMConfigError(f"sim: {exc}") from None
        super().__init__(model=f"sim:{self.profile.name}", max_concurrency=max_concurrency, call_log=call_log)
        self.seed = seed
        self._truth = coerce_truth(truth)

    @property
    def truth(self) -> SimTruth:
        """The ground truth answered from; assign a new one when the simulated scene changes."""
        return self._truth

    @truth.setter
    def truth(self, value: Any) -> None:
        self._truth = coerce_truth(value)

    def settings(self) -> dict[str, Any]:
        """Everything that changes answers: the full profile and the seed (keys the response cache)."""
        return {"profile": self.profile.model_dump(mode="json"), "seed": self.seed}

    async def respond(self, query: VLMQuery) -> VLMReply:
        truth = self._truth
        latency = self.profile.latency
        if latency.enabled and (latency.mean_s > 0 or latency.jitter_s > 0):
            u = query_rng(self.seed, "latency", query.kind, query.view_names, _query_identity(query)).random()
            await asyncio.sleep(max(0.0, latency.mean_s + latency.jitter_s * (2.0 * u - 1.0)))
        try:
            answer = answer_query(truth, self.profile, self.seed, query)
        except SimVLMError as exc:
            raise VLMQueryError(f"sim {query.kind} query: {exc}") from None
        return VLMReply(answer=answer, raw_text=answer.model_dump_json())


def coerce_truth(source: Any) -> SimTruth:
    """A `SimTruth` from itself, or from a simulator scene / ground truth (see `from_world`).

    Anything else, in particular a capture from a real rig or a saved capture without the
    simulator's ground truth, raises `MissingGroundTruthError`.
    """
    if isinstance(source, SimTruth):
        return source
    from zerodex.sim.sim_vlm import from_world

    truth = from_world.truth_from_source(source)
    if truth is None:
        raise MissingGroundTruthError(
            f"sim: {type(source).__name__} carries no simulator ground truth; the simulated VLM answers only "
            "for simulated scenes (use a real backend, gemini or openai, for real captures)"
        )
    return truth


def _query_identity(query: VLMQuery) -> str:
    """A stable text of the query's structured fields (images excluded), for the latency stream."""
    return query.model_dump_json(exclude={"images"})
