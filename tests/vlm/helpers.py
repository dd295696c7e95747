"""Helpers of the VLM tests: small images and queries, fast retry policies, scripted stub replies."""

from __future__ import annotations

import json

import numpy as np

from zerodex.vlm.queries import PointTarget, QueryImage, ViewPointsQuery
from zerodex.vlm.reliability import RetryPolicy
from zerodex.vlm.stub_server import StubReply, StubRequest

FAKE_GEMINI_KEY = "AIzaFAKE-gemini-key-0123456789"
FAKE_OPENAI_KEY = "sk-FAKE-openai-key-0123456789"


def image(view: str = "left", w: int = 64, h: int = 48, seed: int = 0) -> QueryImage:
    rng = np.random.default_rng(seed)
    return QueryImage(view, rng.integers(0, 256, size=(h, w, 3), dtype=np.uint8))


def target(name: str = "step0_grasp", label: str = "GRASP", desc: str = "the middle of the broom handle") -> PointTarget:
    return PointTarget(name=name, step_index=0, label=label, description=desc)


def view_points_query(view: str = "left", w: int = 64, h: int = 48, seed: int = 0) -> ViewPointsQuery:
    return ViewPointsQuery(instruction="sweep the crumbs", images=(image(view, w, h, seed),), targets=(target(),), reference_view="front")


def points_json(point: list[float] | None = (100.0, 200.0), name: str = "step0_grasp") -> str:  # type: ignore[assignment]
    return json.dumps({"points": [{"name": name, "point": None if point is None else list(point)}]})


FAST_RETRY = RetryPolicy(max_retries=3, base_delay_s=0.001, max_delay_s=0.005, jitter=0.5, seed=7)


class Script:
    """A responder that plays back a list of replies, then repeats the last one."""

    def __init__(self, replies: list[StubReply]) -> None:
        self.replies = list(replies)
        self.calls = 0

    def __call__(self, req: StubRequest) -> StubReply:
        reply = self.replies[min(self.calls, len(self.replies) - 1)]
        self.calls += 1
        return reply


