"""Scoring of one grounding-benchmark episode: the per-method samples and the episode's ground truth
(targets, the manipulated object and its grasp part) that turns a GroundingResult into a sample.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from zerodex.bench.keypoint_truth import truth_target
from zerodex.bench.metrics import placement_penetration_m, point_error_m, region_accuracy
from zerodex.grounding.grounder import GroundingResult, scene_geometry
from zerodex.grounding.refinement import PlacedShape, SceneGeometry


@dataclass
class Sample:
    """One method's outcome on one episode (errors in metres, None where the point failed or does not apply)."""

    method: str
    views: int
    refine: bool
    scenario: str
    seed: int
    mode: str
    grasp_err_m: float | None = None
    apply_err_m: float | None = None
    place_err_m: float | None = None
    penetration_m: float | None = None
    keypoints: int = 0
    triangulated: int = 0
    voted: int = 0
    failed: int = 0
    vlm_calls: int = 0
    rounds: int = 0
    compute_s: float = 0.0
    wall_1s: float | None = None
    failures: tuple[str, ...] = ()
    #: (label, error in metres or None without a point) of every keypoint that has a target
    keypoint_errors: tuple[tuple[str, float | None], ...] = ()
    #: keypoints whose mesh-aware estimate replaced the free point (ours_mesh_aware rows)
    mesh_applied: int = 0

    @property
    def keypoints_scored(self) -> int:
        return len(self.keypoint_errors)

    @property
    def keypoints_failed(self) -> int:
        """Keypoints with no 3D point or more than GROSS_ERROR_M from their target."""
        return sum(e is None or e > GROSS_ERROR_M for _, e in self.keypoint_errors)

    @property
    def keypoints_gross(self) -> int:
        """Keypoints with a 3D point more than GROSS_ERROR_M from their target, whatever the method."""
        return sum(e is not None and e > GROSS_ERROR_M for _, e in self.keypoint_errors)


#: A keypoint counts as failed when it has no 3D point or lies farther than this from its target.
GROSS_ERROR_M = 0.05


@dataclass
class AffordanceSample:
    """One affordance variant on one episode: region accuracy and cost."""

    mode: str
    views: int
    scenario: str
    seed: int
    centroid_err_m: float | None
    on_part_frac: float | None
    region_vertices: int
    failure: str | None
    right_object: bool
    vlm_calls: int
    rounds: int
    compute_s: float
    wall_1s: float | None = None


@dataclass(frozen=True, eq=False)
class Evaluation:
    """Ground truth of one episode for scoring: targets, the manipulated object, its part labels."""

    scenario: str
    mode: str
    manipulated: str
    grasp_world: np.ndarray
    apply_world: np.ndarray | None
    place_world: np.ndarray | None
    scene_geometry: SceneGeometry
    shape: PlacedShape
    vertices_world: np.ndarray
    on_grasp_part: np.ndarray
    targets_world: Mapping[str, np.ndarray] = field(default_factory=dict)

    @staticmethod
    def of(scene, gt, truth, known) -> Evaluation:
        task = truth.task
        mode = scene.scenario.spec.mode
        manip = task.manipulated
        targets = gt.targets_world
        grasp = np.asarray(targets[truth_target("GRASP", targets)], dtype=np.float64)
        apply_pt = place = None
        if mode == "tool":
            apply_pt = np.asarray(targets[truth_target("APPLY_ACTION", targets)], dtype=np.float64)
        else:
            place = np.asarray(targets[truth_target("WAYPOINT", targets)], dtype=np.float64)
        obj = gt.objects[manip]
        model = obj.model
        mesh = model.mesh_obj()
        piece_of_face = np.asarray(mesh.face_attributes["piece_index"], dtype=np.int64)
        grasp_pieces = np.zeros(len(model.pieces), dtype=bool)
        grasp_pieces[list(model.piece_indices(task.grasp_part or "grasp"))] = True
        on_part = np.zeros(len(mesh.vertices), dtype=bool)
        faces = np.asarray(mesh.faces)
        on_part[faces[grasp_pieces[piece_of_face]].ravel()] = True
        known_manip = next(k for k in known if k.name == manip)
        mesh_world = known_manip.mesh_world()
        return Evaluation(
            scenario=scene.name,
            mode=mode,
            manipulated=manip,
            grasp_world=grasp,
            apply_world=apply_pt,
            place_world=place,
            scene_geometry=scene_geometry(known, exclude=(manip,)),
            shape=PlacedShape.from_mesh(mesh_world, anchor="bottom_centre"),
            vertices_world=np.asarray(mesh_world.vertices, dtype=np.float64),
            on_grasp_part=on_part,
            targets_world={k: np.asarray(v, dtype=np.float64) for k, v in targets.items()},
        )

    def keypoint_errors(self, labelled_points: list[tuple[str, np.ndarray | None]]) -> tuple[tuple[str, float | None], ...]:
        """(label, error in metres) of every (label, point) whose label has a target in this episode."""
        out = []
        for label, point in labelled_points:
            target = truth_target(label, self.targets_world)
            if target is not None:
                out.append((label, point_error_m(point, self.targets_world[target])))
        return tuple(out)

    def placement_penetration(self, point_world: np.ndarray | None) -> float | None:
        """Penetration of the manipulated object placed with its bottom centre at the placement point
        (the WAYPOINT that RELEASE follows, pick mode); None without a point or in tool mode, whose
        plans end in HOLD at the apply point and have no placement."""
        if point_world is None or self.mode == "tool":
            return None
        return placement_penetration_m(self.shape, point_world, self.scene_geometry)

    def ours_sample(
        self,
        result: GroundingResult,
        views: int,
        refine: bool,
        seed: int,
        compute: float,
        wall_1s: float | None,
        method: str = "ours",
        replaced: Mapping[str, np.ndarray] | None = None,
    ) -> Sample:
        """A sample of `result`; `replaced`: keypoint name -> a point that replaces the lifted one
        (the mesh-aware estimate; a replaced point is scored as it is, not refined)."""
        replaced = dict(replaced or {})

        def point_of(kp, refined: bool) -> np.ndarray | None:
            if kp is None or kp.point_world is None:
                return None
            if kp.target.name in replaced:
                return replaced[kp.target.name]
            return result.refined_point(kp.target.name) if refined else kp.point_world

        grasp = result.keypoint("GRASP")
        target_label = "APPLY_ACTION" if self.mode == "tool" else "WAYPOINT"
        point = point_of(result.keypoint(target_label), refine)
        s = Sample(method, views, refine, self.scenario, seed, self.mode)
        s.grasp_err_m = point_error_m(point_of(grasp, False), self.grasp_world)
        if self.mode == "tool":
            s.apply_err_m = point_error_m(point, self.apply_world)  # type: ignore[arg-type]
        else:
            s.place_err_m = point_error_m(point, self.place_world)  # type: ignore[arg-type]
        s.penetration_m = self.placement_penetration(point)
        s.keypoints = len(result.keypoints)
        s.triangulated = sum(k.method == "triangulation" for k in result.keypoints)
        s.voted = sum(k.method == "ray_voting" for k in result.keypoints)
        s.failed = sum(k.method == "failed" for k in result.keypoints)
        s.vlm_calls = result.vlm_calls
        s.rounds = len(result.rounds)
        s.compute_s = compute
        s.wall_1s = wall_1s
        s.failures = tuple(result.failures)
        s.keypoint_errors = self.keypoint_errors([(k.target.label, point_of(k, refine)) for k in result.keypoints])
        s.mesh_applied = sum(k.target.name in replaced for k in result.keypoints)
        return s

    def affordance_sample(self, result: GroundingResult, mode: str, views: int, seed: int, compute: float, wall_1s: float | None) -> AffordanceSample:
        aff = result.affordance
        region = None if aff is None else aff.region
        right = result.manipulated_object == self.manipulated
        centroid_err = on_part = None
        n_vertices = 0
        failure = None if aff is None else aff.failure
        if region is not None:
            n_vertices = len(region.vertex_indices)
            if right:
                centroid_err, on_part = region_accuracy(
                    region.vertex_indices, self.vertices_world, self.on_grasp_part, self.grasp_world, region.centroid_world
                )
            else:
                centroid_err = point_error_m(region.centroid_world, self.grasp_world)
                on_part = 0.0
        elif failure is None:
            failure = "no affordance result"
        return AffordanceSample(
            mode, views, self.scenario, seed, centroid_err, on_part, n_vertices, failure, right,
            result.vlm_calls, len(result.rounds), compute, wall_1s,
        )

