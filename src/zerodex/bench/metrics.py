"""Metric functions of the grounding benchmark: point errors, summaries, placement penetration,
affordance-region accuracy and the conversion of a timed run to wall time at another latency.

Pure functions over arrays and the refinement module's geometry; nothing here reads the simulator.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from zerodex.grounding.refinement import (
    DEFAULT_TOLERANCE_M,
    PlacedShape,
    SceneGeometry,
    penetration,
)


def point_error_m(point_world: np.ndarray | None, target_world: np.ndarray) -> float | None:
    """Euclidean distance (metres) between a (3,) grounded point and a (3,) target; None when no point."""
    if point_world is None:
        return None
    p = np.asarray(point_world, dtype=np.float64).reshape(3)
    t = np.asarray(target_world, dtype=np.float64).reshape(3)
    return float(np.linalg.norm(p - t))


def mean_or_none(values: Iterable[float | None]) -> float | None:
    """Mean of the values that are not None (None when there are none)."""
    vals = [float(v) for v in values if v is not None]
    return float(np.mean(vals)) if vals else None


def median_or_none(values: Iterable[float | None]) -> float | None:
    """Median of the values that are not None (None when there are none)."""
    vals = [float(v) for v in values if v is not None]
    return float(np.median(vals)) if vals else None


def cm(value_m: float | None) -> float | None:
    """Metres to centimetres, None kept."""
    return None if value_m is None else 100.0 * value_m


def fraction(flags: Iterable[bool]) -> float | None:
    """Share of True among the flags (None for an empty sequence)."""
    vals = [bool(f) for f in flags]
    return float(np.mean(vals)) if vals else None


def placement_penetration_m(
    shape: PlacedShape,
    anchor_world: np.ndarray,
    scene: SceneGeometry,
) -> float:
    """Maximum penetration depth (metres) of `shape` with its anchor at (3,) `anchor_world` in `scene`."""
    return float(penetration(shape, np.asarray(anchor_world, dtype=np.float64), scene).max_m)


def collision_free(penetration_m: float, tolerance_m: float = DEFAULT_TOLERANCE_M) -> bool:
    """A placement is collision free when its penetration is at most `tolerance_m` (refinement's tolerance)."""
    return bool(penetration_m <= tolerance_m)


def region_accuracy(
    vertex_indices: Sequence[int] | np.ndarray,
    vertices_world: np.ndarray,
    on_part: np.ndarray,
    part_centre_world: np.ndarray,
    centroid_world: np.ndarray | None = None,
) -> tuple[float, float]:
    """(centroid distance in metres, fraction on the part) of an affordance region.

    vertex_indices: (K,) indices of the region's vertices into (V, 3) `vertices_world`; on_part:
    (V,) bool, which vertices lie on the part the region should cover; part_centre_world: (3,).
    centroid_world: the region's own centroid when it has one (else the mean of its vertices).
    """
    idx = np.asarray(vertex_indices, dtype=np.int64).reshape(-1)
    if idx.size == 0:
        raise ValueError("region_accuracy: the region has no vertices")
    verts = np.asarray(vertices_world, dtype=np.float64)
    centre = verts[idx].mean(axis=0) if centroid_world is None else np.asarray(centroid_world, dtype=np.float64)
    dist = float(np.linalg.norm(centre - np.asarray(part_centre_world, dtype=np.float64)))
    return dist, float(np.mean(np.asarray(on_part, dtype=bool)[idx]))


def wall_at_latency(wall_timed_s: float, waiting_s: float, latency_used_s: float, latency_s: float = 1.0) -> float:
    """Wall time of a run at `latency_s` per call, from the same run timed at `latency_used_s`.

    waiting_s: the part of `wall_timed_s` during which calls were in flight. It scales with the
    latency; the rest (the pipeline's own computation between rounds) does not:
    result = waiting_s * latency_s / latency_used_s + (wall_timed_s - waiting_s).
    """
    if not latency_used_s > 0:
        raise ValueError(f"wall_at_latency: latency_used_s must be positive, got {latency_used_s}")
    if not 0.0 <= waiting_s <= wall_timed_s + 1e-9:
        raise ValueError(f"wall_at_latency: waiting_s must be in [0, wall_timed_s], got {waiting_s} of {wall_timed_s}")
    compute = max(0.0, float(wall_timed_s) - float(waiting_s))
    return float(waiting_s) * (float(latency_s) / float(latency_used_s)) + compute
