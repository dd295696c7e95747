"""Scoring of one grounding-benchmark episode: the per-method samples and the episode's ground truth
(targets, the manipulated object and its grasp part) that turns a GroundingResult into a sample.
"""

from __future__ import annotations

from dataclasses import dataclass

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
        )

    def placement_penetration(self, point_world: np.ndarray | None) -> float | None:
        """Penetration of the manipulated object placed with its bottom centre at the placement point
        (the WAYPOINT that RELEASE follows, pick mode); None without a point or in tool mode, whose
        plans end in HOLD at the apply point and have no placement."""
        if point_world is None or self.mode == "tool":
            return None
        return placement_penetration_m(self.shape, point_world, self.scene_geometry)

    def ours_sample(self, result: GroundingResult, views: int, refine: bool, seed: int, compute: float, wall_1s: float | None) -> Sample:
        grasp = result.keypoint("GRASP")
        target_label = "APPLY_ACTION" if self.mode == "tool" else "WAYPOINT"
        kp = result.keypoint(target_label)
        point = None
        if kp is not None and kp.point_world is not None:
            point = result.refined_point(kp.target.name) if refine else kp.point_world
        s = Sample("ours", views, refine, self.scenario, seed, self.mode)
        s.grasp_err_m = point_error_m(None if grasp is None else grasp.point_world, self.grasp_world)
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

