"""The noise floor of the lift: the error it cannot go below when every view answers a point's exact
projection plus the simulated VLM's pointing noise.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from zerodex.bench.metrics import cm, mean_or_none, median_or_none
from zerodex.bench.view_sets import FULL_RIG_CAMERAS
from zerodex.grounding.grounder import GrounderConfig


def triangulation_floor(
    view_names: Sequence[str], sigma_px: float, n_points: int = 300, seed: int = 0
) -> dict[str, float | None]:
    """The error our lift cannot go below with a given pointing noise, on the benchmark's rig.

    Points are drawn uniformly on the workspace (x -0.05..0.20 m, y -0.25..0.25 m, z 0.80 m,
    where scenario objects stand); every view answers each point's exact projection plus
    isotropic Gaussian noise of `sigma_px` per coordinate (the simulated VLM's pointing noise, no
    occlusion, no confusion, no part-centre offsets), and the robust lift runs with the Grounder's
    default acceptance rule. Returns the mean and median error (cm) of the accepted points and the
    accepted fraction.
    """
    from zerodex.geometry.robust_lift import accepted, robust_lift
    from zerodex.sim.cameras import default_rig

    cfg = GrounderConfig()
    rig = default_rig(n_cameras=FULL_RIG_CAMERAS).subset(tuple(view_names))
    rng = np.random.default_rng(seed)
    errors = []
    n_accepted = 0
    for _ in range(n_points):
        point = np.array([rng.uniform(-0.05, 0.20), rng.uniform(-0.25, 0.25), 0.80])
        obs = {cam.name: cam.project(point[None, :]).uv_px[0] + rng.standard_normal(2) * sigma_px for cam in rig}
        lift = robust_lift(rig, obs, epsilon_px=cfg.epsilon_px)
        if accepted(lift, cfg.tau_frac, getattr(cfg, "min_triangulation_angle_deg", 0.0)):
            n_accepted += 1
            errors.append(float(np.linalg.norm(np.asarray(lift.point_world) - point)))
    return {
        "mean_cm": cm(mean_or_none(errors)),
        "median_cm": cm(median_or_none(errors)),
        "accepted_frac": n_accepted / n_points,
    }

