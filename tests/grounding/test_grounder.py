"""The Grounder end to end against an oracle backend that answers from known 3D points."""

import numpy as np
import pytest
import trimesh

from zerodex.capture import Capture
from zerodex.geometry import Camera, Rig, T_world_cam_look_at, intrinsics_from_vertical_fov
from zerodex.grounding.errors import LiftError, PlanError
from zerodex.grounding.grounder import CONFIDENCE, FALLBACKS, Grounder, GrounderConfig, match_object, scene_geometry
from zerodex.known_objects import KnownObject
from zerodex.vlm.backend import VLMBackend, VLMReply
from zerodex.vlm.queries import (
    GraspAffordanceAnswer,
    GraspAffordanceQuery,
    LocatedPoint,
    PlanStep,
    PointsAnswer,
    RayVoteAnswer,
    RayVoteQuery,
    ReferencePointsQuery,
    RoleObject,
    RolesPlanAnswer,
    RolesPlanQuery,
    ViewDescription,
    ViewPointsQuery,
)

TABLE_Z = 0.0
MUG_POS = np.array([0.0, 0.0, TABLE_Z])
HANDLE_WORLD = MUG_POS + np.array([0.065, 0.0, 0.05])
PLACE_WORLD = np.array([0.15, 0.1, TABLE_Z - 0.01])  # 1 cm into the table


def _rig(n=5):
    cams = []
    K = intrinsics_from_vertical_fov(640, 480, np.deg2rad(60))
    for i in range(n):
        a = 2 * np.pi * i / n
        eye = np.array([0.8 * np.cos(a), 0.8 * np.sin(a), 0.6])
        cams.append(Camera(f"cam{i}", K, 640, 480, T_world_cam_look_at(eye, np.array([0.0, 0.0, 0.05]))))
    return Rig(tuple(cams))


def _mug_mesh_obj():
    body = trimesh.creation.cylinder(radius=0.04, height=0.1)
    body.apply_translation([0, 0, 0.05])
    handle = trimesh.creation.box((0.03, 0.012, 0.05))
    handle.apply_translation([0.055, 0, 0.05])
    return trimesh.util.concatenate([body, handle])


def _known():
    T_mug = np.eye(4)
    T_mug[:3, 3] = MUG_POS
    T_table = np.eye(4)
    T_table[:3, 3] = [0, 0, TABLE_Z - 0.025]
    return [
        KnownObject("mug_0", "mug", _mug_mesh_obj(), T_mug),
        KnownObject("table", "table", trimesh.creation.box((1.2, 1.2, 0.05)), T_table, fixed=True),
    ]


def _capture(rig):
    images = {c.name: np.full((480, 640, 3), 90, np.uint8) for c in rig}
    return Capture(rig=rig, images=images, instruction="put the mug on the right")


class OracleVLM(VLMBackend):
    """Answers by projecting known 3D points; `null_views` answer null, `wrong_views` answer far off."""

    name = "oracle"

    def __init__(self, rig, points_world, null_views=(), wrong_views=(), best_view="cam0", vote=True, tool=False, null_labels=(),
                 offsets_px=None, decline_views=(), decline_first_only=False):
        super().__init__(model="oracle")
        self.offsets_px = dict(offsets_px or {})
        self.decline_views, self.decline_first_only = set(decline_views), decline_first_only
        self.vote_queries = []
        self.tool = tool
        self.null_labels = set(null_labels)
        self.rig, self.points_world = rig, points_world
        self.null_views, self.wrong_views, self.best_view, self.vote = set(null_views), set(wrong_views), best_view, vote
        self.kinds = []

    def _yx(self, view, point):
        uv = self.rig[view].project_points(point[None])[0:1] + np.asarray(self.offsets_px.get(view, (0.0, 0.0)))
        return [float(v) for v in self.rig[view].pixels_to_yx_1000(uv)[0]]

    async def respond(self, query):
        self.kinds.append(query.kind)
        if isinstance(query, RolesPlanQuery) and self.tool:
            plan = [
                PlanStep(label="GRASP", moving_ref_kind="FUNCTIONAL_TIP", moving_ref_description="the stick's tip", geometric_meaning="the stick's handle"),
                PlanStep(label="APPLY_ACTION", moving_ref_kind="FUNCTIONAL_TIP", moving_ref_description="the stick's tip", geometric_meaning="the spot to press"),
                PlanStep(label="HOLD", moving_ref_kind="FUNCTIONAL_TIP", moving_ref_description="the stick's tip", geometric_meaning="keep holding"),
            ]
            views = list(query.view_names)
            ans = RolesPlanAnswer(
                view_descriptions=[ViewDescription(view=v, description="a stick") for v in views], need_tool=True,
                tool=RoleObject(name="stick", visible_in=views), target=RoleObject(name="spot", visible_in=views), destination=None,
                best_view=self.best_view, best_view_reason="clear", recipe=None, plan=plan,
            )
        elif isinstance(query, RolesPlanQuery):
            plan = [
                PlanStep(label="GRASP", moving_ref_kind="TARGET_BODY_REF", moving_ref_description="mug body", geometric_meaning="the mug handle"),
                PlanStep(label="WAYPOINT", moving_ref_kind="TARGET_BODY_REF", moving_ref_description="mug bottom", geometric_meaning="free table spot"),
                PlanStep(label="RELEASE", moving_ref_kind="TARGET_BODY_REF", moving_ref_description="mug", geometric_meaning="open the hand"),
            ]
            ans = RolesPlanAnswer(
                view_descriptions=[ViewDescription(view=v, description="a mug") for v in query.view_names],
                need_tool=False, tool=None, target=RoleObject(name="mug", visible_in=list(query.view_names)), destination=None,
                best_view=self.best_view, best_view_reason="clear", recipe=None, plan=plan,
            )
        elif isinstance(query, (ReferencePointsQuery, ViewPointsQuery)):
            v = query.view
            pts = []
            for t in query.targets:
                p = self.points_world[t.label]
                if isinstance(query, ViewPointsQuery) and v in self.null_views and (not self.null_labels or t.label in self.null_labels):
                    pts.append(LocatedPoint(name=t.name, point=None))
                elif v in self.wrong_views:
                    pts.append(LocatedPoint(name=t.name, point=[100.0, 900.0]))
                else:
                    pts.append(LocatedPoint(name=t.name, point=self._yx(v, p)))
            ans = PointsAnswer(points=pts)
        elif isinstance(query, RayVoteQuery):
            truth = self._yx(query.view, self.points_world[query.target.label])
            d = [np.hypot(m.yx_1000[0] - truth[0], m.yx_1000[1] - truth[1]) for m in query.markers]
            asked_before = any(q.view == query.view and q.target.name == query.target.name for q in self.vote_queries)
            self.vote_queries.append(query)
            declines = query.view in self.decline_views and not (self.decline_first_only and asked_before)
            order = np.argsort(d)[: query.top_m] if self.vote and not declines else []
            ans = RayVoteAnswer(reasoning="nearest markers to the handle", candidates=[query.markers[i].index for i in order])
        elif isinstance(query, GraspAffordanceQuery):
            cam = self.rig[query.view]
            corners = np.array([[x, y, z] for x in (0.05, 0.07) for y in (-0.01, 0.01) for z in (0.025, 0.075)]) + MUG_POS
            yx = cam.pixels_to_yx_1000(cam.project_points(corners))
            lo, hi = np.clip(yx.min(0), 0, 1000), np.clip(yx.max(0), 0, 1000)
            ans = GraspAffordanceAnswer(description="handle", point=[float(x) for x in (lo + hi) / 2], box_2d=[float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])])
        else:
            raise AssertionError(query.kind)
        return VLMReply(answer=ans)


POINTS = {"GRASP": HANDLE_WORLD, "WAYPOINT": PLACE_WORLD}


def test_triangulation_is_accepted_when_views_agree():
    rig = _rig()
    vlm = OracleVLM(rig, POINTS)
    result = Grounder(vlm, GrounderConfig(affordance="off", mesh_aware=False, refine=False)).ground_sync(_capture(rig), _known())
    grasp = result.keypoint("GRASP")
    assert grasp.method == "triangulation" and grasp.lift.support == 5
    assert np.linalg.norm(grasp.point_world - HANDLE_WORLD) < 1e-6
    assert "ray_vote" not in vlm.kinds
    assert [r["round"] for r in result.rounds] == [1, 2]


def test_outlier_views_are_rejected_by_consensus():
    rig = _rig()
    result = Grounder(OracleVLM(rig, POINTS, wrong_views={"cam3", "cam4"}), GrounderConfig(affordance="off", mesh_aware=False, refine=False)).ground_sync(_capture(rig), _known())
    grasp = result.keypoint("GRASP")
    assert grasp.method == "triangulation" and set(grasp.lift.outlier_views) == {"cam3", "cam4"}
    assert np.linalg.norm(grasp.point_world - HANDLE_WORLD) < 1e-6


def test_voting_is_used_and_correct_when_most_views_are_occluded():
    rig = _rig()
    vlm = OracleVLM(rig, POINTS, null_views={"cam2", "cam3", "cam4"})
    result = Grounder(vlm, GrounderConfig(affordance="off", refine=False)).ground_sync(_capture(rig), _known())
    grasp = result.keypoint("GRASP")
    assert not grasp.accepted_triangulation and grasp.method == "ray_voting"
    # Candidates are 5 cm apart along the ray: the winner is the one nearest the truth.
    assert np.linalg.norm(grasp.point_world - HANDLE_WORLD) < 0.03
    assert "ray_vote" in vlm.kinds and result.marked_views[grasp.target.name]


def test_affordance_region_lies_on_the_mug_handle():
    rig = _rig()
    result = Grounder(OracleVLM(rig, POINTS), GrounderConfig(affordance="conditioned", refine=False)).ground_sync(_capture(rig), _known())
    region = result.affordance.region
    assert result.manipulated_object == "mug_0" and region is not None
    assert region.centroid_world[0] > 0.045, "the region's centroid sits on the handle side"
    assert np.all(region.points_world[:, 0] > 0.03)


def test_plan_only_affordance_goes_out_with_the_points():
    rig = _rig()
    vlm = OracleVLM(rig, POINTS)
    result = Grounder(vlm, GrounderConfig(affordance="plan_only", refine=False)).ground_sync(_capture(rig), _known())
    assert [r["round"] for r in result.rounds] == [1, 2] and "grasp_affordance" in result.rounds[1]["queries"]
    assert result.affordance.region is not None


def test_refinement_lifts_a_placement_out_of_the_table():
    rig = _rig()
    result = Grounder(OracleVLM(rig, POINTS), GrounderConfig(affordance="off", mesh_aware=False, refine=True)).ground_sync(_capture(rig), _known())
    (ref,) = result.refinements
    assert ref.kind == "placement" and ref.refinement is not None
    assert ref.refinement.penetration_before_m > 0.005
    assert ref.refinement.move_m[2] > 0 and ref.refinement.move_m[0] == 0 and ref.refinement.move_m[1] == 0
    assert ref.refinement.penetration_after_m <= 0.001


def test_unknown_reference_view_is_a_plan_error():
    rig = _rig()
    with pytest.raises(PlanError, match="best_view 'nope' is not one of"):
        Grounder(OracleVLM(rig, POINTS, best_view="nope"), GrounderConfig(affordance="off")).ground_sync(_capture(rig), _known())


def test_failed_voting_is_reported_not_raised():
    rig = _rig()
    vlm = OracleVLM(rig, POINTS, null_views={"cam1", "cam2", "cam3", "cam4"}, vote=False)
    result = Grounder(vlm, GrounderConfig(affordance="off", refine=False)).ground_sync(_capture(rig), _known())
    grasp = result.keypoint("GRASP")
    assert grasp.method == "failed" and grasp.point_world is None and grasp.failure
    assert any("ray voting found no winner" in f for f in result.failures)


def test_object_match_and_scene_geometry():
    known = _known()
    assert match_object(known, HANDLE_WORLD, 0.05).name == "mug_0"
    scene = scene_geometry(known, exclude=("mug_0",))
    assert scene.table_height_m == pytest.approx(TABLE_Z) and scene.obstacles == ()


STICK_TIP = np.array([0.0, -0.12, 0.01])
TOOL_POINTS = {"GRASP": np.array([0.0, -0.02, 0.01]), "FUNCTIONAL_TIP": STICK_TIP, "APPLY_ACTION": np.array([0.1, 0.1, 0.0])}


def _known_tool():
    stick = trimesh.creation.box((0.02, 0.26, 0.02))
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, 0.01]
    table = _known()[1]
    return [KnownObject("stick", "stick", stick, T), table]


@pytest.mark.parametrize("refine_terminal", [False, True])
def test_tool_terminal_points_are_refined_only_when_asked(refine_terminal):
    rig = _rig()
    vlm = OracleVLM(rig, TOOL_POINTS, tool=True)
    cfg = GrounderConfig(affordance="off", refine_terminal=refine_terminal, mesh_aware=False)
    result = Grounder(vlm, cfg).ground_sync(_capture(rig), _known_tool())
    assert result.mode == "tool" and result.manipulated_object == "stick"
    tip = result.keypoint("FUNCTIONAL_TIP")
    assert np.linalg.norm(tip.point_world - STICK_TIP) < 1e-6
    if not refine_terminal:
        assert result.refinements == ()
        return
    (ref,) = result.refinements
    # The stick moved so that its tip is at the apply point pokes 1 cm into the table: lifted 2 cm.
    assert ref.kind == "terminal" and ref.refinement.penetration_before_m == pytest.approx(0.01, abs=1e-3)
    assert np.allclose(ref.refinement.move_m, [0.0, 0.0, 0.02])


def test_conditioned_boxes_go_out_with_the_votes_when_the_grasp_point_was_triangulated():
    rig = _rig()
    vlm = OracleVLM(rig, POINTS, null_views={"cam2", "cam3", "cam4"}, null_labels={"WAYPOINT"})
    result = Grounder(vlm, GrounderConfig(affordance="conditioned", refine=False)).ground_sync(_capture(rig), _known())
    assert result.keypoint("GRASP").method == "triangulation" and result.keypoint("WAYPOINT").method == "ray_voting"
    assert [r["round"] for r in result.rounds] == [1, 2, 3]
    assert result.rounds[2]["queries"] == ["ray_vote", "grasp_affordance"]
    assert result.affordance.region is not None


def test_conditioned_boxes_wait_for_a_voted_grasp_point():
    rig = _rig()
    vlm = OracleVLM(rig, POINTS, null_views={"cam2", "cam3", "cam4"})
    result = Grounder(vlm, GrounderConfig(affordance="conditioned", refine=False)).ground_sync(_capture(rig), _known())
    assert result.keypoint("GRASP").method == "ray_voting"
    assert [r["queries"] for r in result.rounds[2:]] == [["ray_vote"], ["grasp_affordance"]]
    assert [r["round"] for r in result.rounds] == [1, 2, 3, 4]


def test_ground_keypoint_regrounds_one_point_as_ground_does():
    rig = _rig()
    vlm = OracleVLM(rig, POINTS, null_views={"cam2", "cam3", "cam4"})
    grounder = Grounder(vlm, GrounderConfig(affordance="off", mesh_aware=False, refine=False))
    full = grounder.ground_sync(_capture(rig), _known())
    grasp = full.keypoint("GRASP")
    vlm.kinds.clear()
    import asyncio

    again = asyncio.run(grounder.ground_keypoint(_capture(rig), grasp.target, full.reference_view))
    assert again.keypoint.method == grasp.method == "ray_voting"
    assert np.allclose(again.keypoint.point_world, grasp.point_world)
    assert sorted(set(vlm.kinds)) == ["ray_vote", "reference_points", "view_points"]
    assert [r["round"] for r in again.rounds] == [1, 2] and again.marked_views


def _stereo_rig():
    """A stereo pair (cam0, cam0b: 10 cm apart, parallel) and one side view (cam1) 90 degrees around."""
    K = intrinsics_from_vertical_fov(640, 480, np.deg2rad(60))
    target = np.array([0.0, 0.0, 0.05])
    eye = np.array([0.8, 0.0, 0.6])
    T0 = T_world_cam_look_at(eye, target)
    shift = 0.10 * T0[:3, 0]  # along the left camera's x axis
    return Rig((
        Camera("cam0", K, 640, 480, T0),
        Camera("cam0b", K, 640, 480, T_world_cam_look_at(eye + shift, target + shift)),
        Camera("cam1", K, 640, 480, T_world_cam_look_at(np.array([0.0, 0.8, 0.6]), target)),
    ))


def test_a_stereo_pair_tie_is_won_by_the_wide_pair():
    # The partner's answer is 25 px off along the baseline and the side view's 8 px off: every pair
    # of views is supported by 2 of 3, and the stereo pair's near-parallel rays meet with the
    # smallest error, 1.1 m from the handle; the wide pair (cam0, cam1) is 2.7 cm off.
    rig = _stereo_rig()
    vlm = OracleVLM(rig, POINTS, offsets_px={"cam0b": (25.0, 0.0), "cam1": (8.0, 8.0)})
    result = Grounder(vlm, GrounderConfig(affordance="off", refine=False)).ground_sync(_capture(rig), _known())
    grasp = result.keypoint("GRASP")
    assert grasp.lift.support == 2 and set(grasp.lift.support_views) == {"cam0", "cam1"}
    assert grasp.method == "triangulation" and grasp.accepted_triangulation
    assert np.linalg.norm(grasp.point_world - HANDLE_WORLD) < 0.04
    assert "ray_vote" not in vlm.kinds


# ------------------------------------------------------------------------------- fallbacks
def _cfg(**kw):
    # the fallbacks are tested on the free points (the mesh-aware step: tests/grounding/test_mesh_aware.py)
    return GrounderConfig(**{"affordance": "off", "refine": False, "mesh_aware": False, **kw})


def test_a_declining_voter_re_asked_with_renumbered_markers_grounds_the_point():
    # cam1 is the only view asked to vote (the partner sees the ray end-on) and did not see the
    # handle in round 2; it names no marker the first time, then votes when asked again.
    rig = _stereo_rig()
    vlm = OracleVLM(rig, POINTS, null_views={"cam1"}, null_labels={"GRASP"}, decline_views={"cam1"}, decline_first_only=True)
    result = Grounder(vlm, _cfg()).ground_sync(_capture(rig), _known())
    grasp = result.keypoint("GRASP")
    assert grasp.method == "ray_voting" and grasp.fallback == "revote_renumbered" and grasp.flagged
    assert grasp.confidence == CONFIDENCE["revote_renumbered"] < CONFIDENCE["ray_voting"]
    assert np.linalg.norm(grasp.point_world - HANDLE_WORLD) < 0.03
    assert grasp.renumbered_views == ("cam1",) and grasp.fallback_trail[-1] == "revote_renumbered: point found"
    first, again = [q for q in vlm.vote_queries if q.view == "cam1" and q.target.label == "GRASP"]
    assert not set(first.candidate_indices) & set(again.candidate_indices), "the re-ask shows other numbers"
    assert result.rounds[-1]["fallback"] is True
    assert "cam1.renumbered" in result.marked_views[grasp.target.name]
    assert any("fell back to revote_renumbered" in f for f in result.failures)


def test_when_the_only_wide_voter_declines_the_stereo_partner_votes():
    rig = _stereo_rig()
    vlm = OracleVLM(rig, POINTS, null_views={"cam1"}, null_labels={"GRASP"}, decline_views={"cam1"})
    result = Grounder(vlm, _cfg()).ground_sync(_capture(rig), _known())
    grasp = result.keypoint("GRASP")
    assert [q.view for q in vlm.vote_queries if q.target.label == "GRASP"] == ["cam1", "cam1", "cam0b"]
    assert grasp.method == "ray_voting" and grasp.fallback == "stereo_partner_vote"
    assert grasp.partner_views == ("cam0b",) and grasp.confidence == CONFIDENCE["stereo_partner_vote"]
    assert [t.split(":")[0] for t in grasp.fallback_trail] == ["revote_renumbered", "triangulation_below_tau", "reference_depth", "stereo_partner_vote"]
    assert grasp.point_world is not None and grasp.votes.ballots_counted == ("cam0b",)


def test_a_wide_triangulation_below_tau_is_the_fallback_and_affordance_runs_on_it():
    # Only cam0 and cam1 see the handle: support 2 of 5 is below tau, and every voter declines.
    rig = _rig()
    vlm = OracleVLM(rig, POINTS, null_views={"cam2", "cam3", "cam4"}, null_labels={"GRASP"}, vote=False)
    result = Grounder(vlm, _cfg(affordance="plan_only")).ground_sync(_capture(rig), _known())
    grasp = result.keypoint("GRASP")
    assert not grasp.accepted_triangulation and grasp.lift.support == 2
    assert grasp.method == "triangulation" and grasp.fallback == "triangulation_below_tau" and grasp.flagged
    assert np.linalg.norm(grasp.point_world - HANDLE_WORLD) < 1e-6
    assert result.manipulated_object == "mug_0"
    assert result.affordance.object_name == "mug_0" and result.affordance.region is not None


def _capture_with_reference_depth(rig, point_world):
    cap = _capture(rig)
    z = float((np.linalg.inv(rig["cam0"].T_world_cam) @ np.append(point_world, 1.0))[2])
    return Capture(rig=rig, images=cap.images, depth={"cam0": np.full((480, 640), z, np.float32)}, instruction=cap.instruction)


def test_the_reference_depth_image_is_used_when_no_view_votes_and_no_pair_agrees():
    rig = _rig(3)
    vlm = OracleVLM(rig, POINTS, null_views={"cam1", "cam2"}, null_labels={"GRASP"}, vote=False)
    result = Grounder(vlm, _cfg()).ground_sync(_capture_with_reference_depth(rig, HANDLE_WORLD), _known())
    grasp = result.keypoint("GRASP")
    assert grasp.method == "depth" and grasp.fallback == "reference_depth"
    assert grasp.confidence == CONFIDENCE["reference_depth"]
    assert np.linalg.norm(grasp.point_world - HANDLE_WORLD) < 1e-3


def test_a_keypoint_fails_with_a_typed_reason_only_after_every_fallback():
    rig = _rig(3)
    vlm = OracleVLM(rig, POINTS, null_views={"cam1", "cam2"}, null_labels={"GRASP"}, vote=False)
    result = Grounder(vlm, _cfg()).ground_sync(_capture(rig), _known())
    grasp = result.keypoint("GRASP")
    assert grasp.method == "failed" and grasp.point_world is None and not grasp.flagged
    assert grasp.failure_reason == LiftError.reason and grasp.confidence == 0.0
    assert [t.split(":")[0] for t in grasp.fallback_trail] == list(FALLBACKS)
    assert any("no fallback found a point" in f for f in result.failures)
