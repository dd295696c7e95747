"""The single-view RGB-D baseline of the grounding benchmark: the plan and the reference points asked
on the stereo pair's left camera alone, each point lifted with that view's depth (stereo or exact).
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable

import numpy as np

from zerodex.bench.grounding_scoring import Evaluation, Sample
from zerodex.bench.metrics import point_error_m, wall_at_latency
from zerodex.bench.wait_clock import WaitClock
from zerodex.capture import Capture
from zerodex.grounding.baseline_rgbd import lift_pixel_with_depth, stereo_depth_sgbm
from zerodex.grounding.errors import GroundingError
from zerodex.vlm.backend import VLMBackend
from zerodex.vlm.errors import VLMError
from zerodex.vlm.queries import (
    PointsAnswer,
    QueryImage,
    ReferencePointsQuery,
    RolesPlanAnswer,
    RolesPlanQuery,
    point_targets_from_plan,
)


def baseline_samples(
    capture: Capture,
    ev: Evaluation,
    backend: Callable[[float | None], VLMBackend],
    view: str,
    seed: int,
    latency_s: float | None,
) -> list[Sample]:
    """rgbd_stereo and rgbd_exact on `view` (the stereo pair's left camera): one plan query and one
    reference-points query on that view alone, each point lifted with that view's depth."""
    rig = capture.rig
    pair = rig.stereo_pairs[0]
    image = QueryImage(view, pixels=capture.images[view])

    async def ask(vlm: VLMBackend) -> tuple[RolesPlanAnswer, PointsAnswer | None, int]:
        plan = await vlm.ask(RolesPlanQuery(instruction=capture.instruction, images=(image,)))
        assert isinstance(plan, RolesPlanAnswer)
        targets = point_targets_from_plan(plan)
        if not targets:
            return plan, None, 1
        pts = await vlm.ask(ReferencePointsQuery(instruction=capture.instruction, images=(image,), targets=targets))
        assert isinstance(pts, PointsAnswer)
        return plan, pts, 2

    t0 = time.perf_counter()
    failures: list[str] = []
    try:
        plan, points, calls = asyncio.run(ask(backend(None)))
    except VLMError as exc:
        plan, points, calls = None, None, 2
        failures.append(f"baseline plan/points failed: {exc}")
    ask_s = time.perf_counter() - t0
    wall_1s_ask = None
    if latency_s is not None and plan is not None:
        clock = WaitClock(backend(latency_s))
        t0 = time.perf_counter()
        asyncio.run(ask(clock))
        wall_1s_ask = wall_at_latency(time.perf_counter() - t0, clock.waiting_s, latency_s)

    t0 = time.perf_counter()
    depth_exact = capture.depth.get(view)
    stereo = stereo_depth_sgbm(capture.images[pair.left], capture.images[pair.right], rig[pair.left], rig[pair.right])
    stereo_s = time.perf_counter() - t0
    out = []
    for method, depth, extra_s in (("rgbd_stereo", stereo.depth_m, stereo_s), ("rgbd_exact", depth_exact, 0.0)):
        s = Sample(method, 1, False, ev.scenario, seed, ev.mode)
        own_failures: list[str] = []
        lifted: dict[str, np.ndarray | None] = {}
        labels: dict[str, str] = {}
        if points is not None and plan is not None:
            by_name = points.by_name()
            for target in point_targets_from_plan(plan):
                labels[target.label] = target.name
                yx = by_name.get(target.name)
                if yx is None or depth is None:
                    lifted[target.name] = None
                    continue
                uv = rig[view].yx_1000_to_pixels(np.asarray(yx, dtype=np.float64).reshape(1, 2))[0]
                try:
                    lifted[target.name] = lift_pixel_with_depth(rig[view], uv, depth, method=method).point_world
                except GroundingError as exc:
                    lifted[target.name] = None
                    own_failures.append(f"{method} {target.name}: {exc}")

        def get(label: str, lifted=lifted, labels=labels) -> np.ndarray | None:
            return lifted.get(labels[label]) if label in labels else None

        s.grasp_err_m = point_error_m(get("GRASP"), ev.grasp_world)
        point = get("APPLY_ACTION" if ev.mode == "tool" else "WAYPOINT")
        if ev.mode == "tool":
            s.apply_err_m = point_error_m(point, ev.apply_world)  # type: ignore[arg-type]
        else:
            s.place_err_m = point_error_m(point, ev.place_world)  # type: ignore[arg-type]
        s.penetration_m = ev.placement_penetration(point)
        s.keypoints = len(lifted)
        s.failed = sum(v is None for v in lifted.values())
        s.vlm_calls = calls
        s.rounds = calls
        s.compute_s = ask_s + extra_s
        if wall_1s_ask is not None:
            s.wall_1s = wall_1s_ask + extra_s
        s.failures = tuple(failures + own_failures)
        targets = point_targets_from_plan(plan) if plan is not None else ()
        s.keypoint_errors = ev.keypoint_errors([(t.label, lifted.get(t.name)) for t in targets])
        out.append(s)
    return out

