"""Where the mesh helps: the mesh-aware estimate on the grounding benchmark's own VLM answers, per
keypoint label, and its noise floor (exact projections + pointing noise, lifted mesh-aware).

Per episode the free keypoints of the one `ours` run are re-estimated with the object meshes and
poses under two priors applied to every label ("solid", "surface"; movable objects only for the
rule's movable labels), and under the default rule (`MeshAwareConfig()`: its labels, each
label's prior). The comparison is paired: same answers, same free points. (The benchmark's
`ours_mesh_aware` rows are the default pipeline itself, `GrounderConfig(mesh_aware=True)`, on the
same answers.)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from zerodex.bench.grounding_scoring import Evaluation
from zerodex.bench.keypoint_truth import TRUTH_TARGETS_OF_LABEL, truth_target
from zerodex.bench.metrics import point_error_m
from zerodex.geometry.rig import Rig
from zerodex.geometry.robust_lift import accepted, robust_lift
from zerodex.grounding.grounder import GrounderConfig, GroundingResult
from zerodex.grounding.mesh_aware import MeshAwareConfig, MeshAwarePoint, mesh_aware_points, observations_from_answers
from zerodex.known_objects import KnownObject

ALL_LABELS = tuple(TRUTH_TARGETS_OF_LABEL)
#: The priors measured on every label; the default rule's prior is one of them.
PRIORS = ("solid", "surface")
#: Noise draws per target and episode for the floors.
FLOOR_DRAWS = 3


@dataclass
class LabelSample:
    """One keypoint of one episode: the free error and each prior's error (metres; None: no point).

    kind: "answers" (the VLM's answers of the ours run) or "floor" (exact projections + noise).
    applied: prior -> whether the estimate replaced the free point; default_err_m: the error
    under the default rule (mesh-aware where its labels and checks allow, else free).
    """

    kind: str
    views: int
    scenario: str
    seed: int
    label: str
    target: str
    free_err_m: float | None
    err_m: dict[str, float | None] = field(default_factory=dict)
    applied: dict[str, bool] = field(default_factory=dict)
    default_err_m: float | None = None


def default_config(sigma_px: float | None = None) -> MeshAwareConfig:
    """The default rule, with the profile's pointing noise where given."""
    cfg = MeshAwareConfig()
    return cfg if sigma_px is None else replace(cfg, sigma_px=float(sigma_px))


def study_result(
    result: GroundingResult,
    rig: Rig,
    known: Sequence[KnownObject],
    ev: Evaluation,
    views: int,
    seed: int,
    rule: MeshAwareConfig,
) -> tuple[dict[str, np.ndarray], list[LabelSample]]:
    """(keypoint name -> the default rule's mesh-aware point where applied, the label samples)."""
    replaced: dict[str, np.ndarray] = {}
    out: list[LabelSample] = []
    for k in result.keypoints:
        target = truth_target(k.target.label, ev.targets_world)
        obs = observations_from_answers(rig, k.answers_yx_1000)
        outcomes = _outcomes(rig, obs, k.point_world, known, rule, k.target.label)
        default = outcomes.get(rule.prior_of(k.target.label))
        if default is not None and default.applied and rule.applies_to(k.target.label):
            replaced[k.target.name] = default.best_point_world
        if target is None:
            continue
        truth = ev.targets_world[target]
        s = LabelSample("answers", views, ev.scenario, seed, k.target.label, target, point_error_m(k.point_world, truth))
        _fill(s, outcomes, truth, k.point_world, rule)
        out.append(s)
    return replaced, out


def floor_samples(
    rig: Rig,
    known: Sequence[KnownObject],
    ev: Evaluation,
    views: int,
    seed: int,
    sigma_px: float,
    rule: MeshAwareConfig,
    draws: int = FLOOR_DRAWS,
) -> list[LabelSample]:
    """The noise floor per label on this episode: every view whose image holds the target's
    projection answers it exactly plus isotropic noise of `sigma_px` (scaled with the image
    diagonal); accepted free lifts are re-estimated mesh-aware. Seeded by the episode seed."""
    cfg = GrounderConfig()
    labels = ("GRASP", "FUNCTIONAL_TIP", "APPLY_ACTION") if ev.mode == "tool" else ("GRASP", "WAYPOINT")
    rng = np.random.default_rng([seed, views, 7])
    out: list[LabelSample] = []
    for label in labels:
        target = truth_target(label, ev.targets_world)
        if target is None:
            continue
        truth = ev.targets_world[target]
        for _ in range(draws):
            obs: dict[str, np.ndarray | None] = {}
            for cam in rig:
                proj = cam.project(truth[None, :])
                noise = rng.standard_normal(2) * sigma_px * cam.diagonal_px / 800.0
                obs[cam.name] = proj.uv_px[0] + noise if bool(proj.in_image[0]) else None
            lift = robust_lift(rig, obs, epsilon_px=cfg.epsilon_px)
            if not accepted(lift, cfg.tau_frac, cfg.min_triangulation_angle_deg):
                continue
            free = np.asarray(lift.point_world, dtype=np.float64)
            s = LabelSample("floor", views, ev.scenario, seed, label, target, point_error_m(free, truth))
            _fill(s, _outcomes(rig, obs, free, known, rule, label), truth, free, rule)
            out.append(s)
    return out


def _outcomes(rig, obs, free_point, known, rule: MeshAwareConfig, label: str) -> dict[str, MeshAwarePoint]:
    if free_point is None:
        return {}
    return mesh_aware_points(rig, obs, free_point, known, replace(rule, labels=ALL_LABELS), PRIORS, rule.movable_only(label))


def _fill(s: LabelSample, outcomes: dict[str, MeshAwarePoint], truth: np.ndarray, free_point, rule: MeshAwareConfig) -> None:
    for prior in PRIORS:
        o = outcomes.get(prior)
        s.err_m[prior] = None if o is None else point_error_m(o.best_point_world, truth)
        s.applied[prior] = bool(o is not None and o.applied)
    s.default_err_m = s.err_m.get(rule.prior_of(s.label)) if rule.applies_to(s.label) else point_error_m(free_point, truth)
