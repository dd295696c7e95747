"""Which simulator evaluation target each grounded keypoint is measured against, and the errors."""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from zerodex.bench.metrics import point_error_m

#: Keypoint label -> the scenario evaluation targets it is measured against, first present wins
#: (sim/scenarios/data/*.toml; a pouring task's apply point is its destination, the mug opening).
TRUTH_TARGETS_OF_LABEL: dict[str, tuple[str, ...]] = {
    "GRASP": ("grasp",),
    "FUNCTIONAL_TIP": ("functional_tip",),
    "APPLY_ACTION": ("tool_action", "destination"),
    "WAYPOINT": ("destination",),
}


def truth_target(label: str, targets_world: Mapping[str, np.ndarray]) -> str | None:
    """Name of the evaluation target a keypoint of `label` is measured against, or None."""
    return next((t for t in TRUTH_TARGETS_OF_LABEL.get(label, ()) if t in targets_world), None)


def keypoint_errors(result: Any, targets_world: Mapping[str, np.ndarray]) -> list[dict[str, Any]]:
    """Per keypoint of a GroundingResult: the target it is compared with and the 3D error in metres.

    The error uses the refined point where refinement ran (`result.refined_point`), and also
    reports the unrefined error. A keypoint without a target or without a point has error None.
    """
    rows = []
    for k in result.keypoints:
        target = truth_target(k.target.label, targets_world)
        truth = None if target is None else targets_world[target]
        err = None if truth is None else point_error_m(result.refined_point(k.target.name), truth)
        raw = None if truth is None else point_error_m(k.point_world, truth)
        rows.append({"name": k.target.name, "label": k.target.label, "method": k.method, "support": k.lift.support,
                     "num_views": k.lift.num_views, "target": target if truth is not None else None,
                     "error_m": err, "error_unrefined_m": raw})
    return rows
