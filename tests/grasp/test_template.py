import numpy as np
import pytest
import trimesh

from tests.grasp.helpers import CAN_RADIUS_M, can_object, can_side_region
from zerodex.grasp.errors import GraspError
from zerodex.grasp.hand_model import HandModel
from zerodex.grasp.scene import GraspObject, GraspScene
from zerodex.grasp.template import THIN_HANDLE_RADIUS_M, TemplateSettings, fit_cylinder, sample_template_grasps, template_poses
from zerodex.grasp.validation import ValidationProtocol


def _handle(radius, length, axis, seed=100):
    rng = np.random.default_rng(seed)
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    u = np.cross(a, [1, 0, 0] if abs(a[0]) < 0.9 else [0, 1, 0])
    u /= np.linalg.norm(u)
    v = np.cross(a, u)
    th = rng.uniform(0, 2 * np.pi, 400)
    t = rng.uniform(-length / 2, length / 2, 400)
    n = np.outer(np.cos(th), u) + np.outer(np.sin(th), v)
    return np.array([0.1, -0.2, 0.3]) + radius * n + np.outer(t, a), n


@pytest.mark.parametrize("radius,axis", [(0.015, (0, 0, 1)), (0.03, (1, 1, 0)), (0.045, (0.2, -1, 0.4))])
def test_fit_recovers_axis_radius_and_calls_it_handle_like(radius, axis):
    p, n = _handle(radius, 0.08, axis)
    # without normals the axis is the points' principal direction: only for long handles
    for normals in (n, None) if radius < 0.02 else (n,):
        fit = fit_cylinder(p, normals)
        a = np.asarray(axis, float) / np.linalg.norm(axis)
        assert abs(fit.axis_obj @ a) > 0.999
        assert fit.radius_m == pytest.approx(radius, rel=1e-3)
        assert fit.extent_m == pytest.approx(0.08, abs=0.005)
        assert fit.handle_like and fit.quality > 0.9 and fit.coverage == 1.0


def test_a_flat_face_or_a_thick_drum_is_not_handle_like():
    box = trimesh.creation.box(extents=[0.2, 0.15, 0.02])
    p, fi = trimesh.sample.sample_surface(box, 500, seed=100)
    n = box.face_normals[fi]
    top = n[:, 2] > 0.9
    assert not fit_cylinder(p[top], n[top]).handle_like
    p, n = _handle(0.12, 0.1, (0, 0, 1))
    assert not fit_cylinder(p, n).handle_like  # too wide for the hand to wrap
    with pytest.raises(GraspError, match="at least 6"):
        fit_cylinder(p[:3], n[:3])


def test_template_poses_face_the_surface_from_outside_at_the_stated_offsets():
    obj = can_object()
    p, n = can_side_region(obj)
    fit = fit_cylinder(p, n)
    s = TemplateSettings(surface_points=2)
    poses = template_poses(fit, p, n, s)
    assert len(poses) == 2 * (len(s.offsets_m) + 1) * len(s.rotations_deg) * 2  # + the seated pose
    for T, label in poses:
        z = T[:3, 2]
        radial = fit.radial_obj(T[:3, 3])[0]
        assert z @ radial == pytest.approx(-1.0, abs=1e-9)  # approach along -n
        turn = float(label.split(" r")[1])
        assert T[:3, 1] @ fit.axis_obj == pytest.approx(np.cos(np.radians(turn)), abs=1e-9)  # lateral axis turned about n
        r = np.linalg.norm(T[:2, 3])
        assert any(r == pytest.approx(CAN_RADIUS_M + d, abs=1e-3) for d in s.offsets_m), label


def test_template_finds_a_validated_wrap_on_a_can():
    obj = can_object()
    scene = GraspScene(obj, HandModel.load())
    p, n = can_side_region(obj)
    settings = TemplateSettings(surface_points=1, offsets_m=(0.01, 0.02), rotations_deg=(30.0, 60.0, 90.0),
                                mirrored=False, thumb_rotations_01=(0.3,), max_validations=3,
                                protocol=ValidationProtocol(duration_s=0.3))
    result = sample_template_grasps(scene, p, n, settings)
    assert result.fit.handle_like
    assert result.poses_tried == 9  # 2 offsets + the seated pose, x 3 turns
    assert len(result.validated) >= 1
    best = result.validated[0]
    assert best.object_name == "can" and best.method == "template"
    assert {c.finger for c in best.contacts} >= {"thumb", "index"}
    assert best.q_grasp_12.shape == (12,) and np.all(best.q_squeeze_rad >= best.q_grasp_rad)
    scores = [g.score for g in result.grasps]
    assert scores == sorted(scores, reverse=True)
    # the seated palm ranks first: it touches (the seat term) where the 1 and 2 cm offsets do not
    assert "dseat" in result.grasps[0].label and "palm" in {c.finger for c in result.grasps[0].contacts}


def test_template_on_an_object_out_of_reach_yields_no_validated_grasp():
    # a drum far wider than the hand: the fit says not handle-like and nothing holds
    drum = GraspObject.from_mesh("drum", trimesh.creation.cylinder(radius=0.15, height=0.1, sections=48))
    scene = GraspScene(drum, HandModel.load())
    p, n = drum.surface_points(2000, seed=100)
    side = np.abs(n[:, 2]) < 0.1
    settings = TemplateSettings(surface_points=1, offsets_m=(0.01,), rotations_deg=(60.0,), mirrored=False,
                                thumb_rotations_01=(0.3,), max_validations=2, protocol=ValidationProtocol(duration_s=0.3))
    result = sample_template_grasps(scene, p[side], n[side], settings)
    assert not result.fit.handle_like
    assert result.validated == ()
    assert all(g.validation.reason for g in result.grasps[:2])


def test_a_thin_handle_is_wrapped_with_the_lateral_axis_along_it():
    p, n = _handle(0.012, 0.08, (1, 0, 0))
    fit = fit_cylinder(p, n)
    assert fit.handle_like and fit.radius_m <= THIN_HANDLE_RADIUS_M
    s = TemplateSettings(surface_points=2)
    poses = template_poses(fit, p, n, s)
    assert len(poses) == 2 * (len(s.offsets_m) + 1) * len(s.thin_rotations_deg) * 2
    for T, _ in poses:  # within 15 degrees of the handle: the power wrap, never the diagonal one
        assert abs(T[:3, 1] @ fit.axis_obj) >= np.cos(np.radians(15.0)) - 1e-9
    # a can is no thin handle: it keeps the full set of turns
    can = can_object()
    cp, cn = can_side_region(can)
    assert len(template_poses(fit_cylinder(cp, cn), cp, cn, s)) == 2 * (len(s.offsets_m) + 1) * len(s.rotations_deg) * 2


def test_the_region_term_is_the_share_of_contacts_near_the_region_and_lifts_the_grasps_touching_it():
    from zerodex.grasp.template import IN_REGION_M, REGION_WEIGHT

    obj = can_object()
    scene = GraspScene(obj, HandModel.load())
    p, n = can_side_region(obj)
    upper = p[:, 2] > np.median(p[:, 2])  # half the can's side: contacts below it are outside
    settings = TemplateSettings(surface_points=2, offsets_m=(0.01,), rotations_deg=(60.0, 90.0), mirrored=False,
                                thumb_rotations_01=(0.3,), max_validations=0)
    result = sample_template_grasps(scene, p[upper], n[upper], settings)
    shares = []
    for g in result.grasps:
        pts = np.array([c.p_obj for c in g.contacts])
        near = np.linalg.norm(pts[:, None, :] - p[upper][None, :, :], axis=2).min(axis=1) <= IN_REGION_M
        shares.append(float(np.mean(near)))
        assert g.energies["region"] == pytest.approx(REGION_WEIGHT * shares[-1])
    assert 0.0 < min(shares) < 1.0 or max(shares) > min(shares)  # the half region splits the contacts
    others = [g.score - g.energies["region"] for g in result.grasps]
    for i in range(len(result.grasps) - 1):  # the order is by the score, region term included
        assert others[i] + REGION_WEIGHT * shares[i] >= others[i + 1] + REGION_WEIGHT * shares[i + 1] - 1e-9


def test_the_protocol_gate_outranks_every_other_term():
    from zerodex.grasp.grasp import GraspContact
    from zerodex.grasp.template import PROTOCOL_GATE, _score_terms

    def contact(finger, p, nrm):
        return GraspContact(finger, tuple(p), tuple(nrm), 0.0)

    # four fingers and the palm on one side, well balanced by the palm: no thumb, fails the touch rule
    many = tuple(contact(f, (0.03, 0.01 * i, 0), (1, 0, 0)) for i, f in enumerate(("index", "middle", "ring", "little")))
    many += (contact("palm", (-0.03, 0, 0), (-1, 0, 0)),)
    no_thumb = _score_terms(["index", "middle", "ring", "little"], 0.0, many, 0.0, np.zeros(3), 0.05)
    # the thumb and two fingers: meets it
    few = (contact("thumb", (-0.03, 0, 0), (-1, 0, 0)), contact("index", (0.03, 0, 0), (1, 0, 0)),
           contact("middle", (0.03, 0.01, 0), (1, 0, 0)))
    meets = _score_terms(["thumb", "index", "middle"], 0.02, few, 0.0, np.zeros(3), 0.05)
    assert meets["gate"] == PROTOCOL_GATE and no_thumb["gate"] == 0.0
    assert sum(meets.values()) > sum(no_thumb.values()) + 2 * 2 * 1.5  # more than the arm prior's swing
    # a link 1.2 cm deep fails the protocol's penetration rule: no gate
    assert _score_terms(["thumb", "index", "middle"], 0.0, few, 0.012, np.zeros(3), 0.05)["gate"] == 0.0


def _loop_handle_pieces():
    """A pot-like loop handle as three convex pieces, beside a box body: two arms along x and an
    outer bar along y (radius 0.01 m, 0.09 m long) at x = 0.16."""
    body = trimesh.creation.box(extents=[0.2, 0.2, 0.1])
    arms = []
    for y in (-0.04, 0.04):
        arm = trimesh.creation.cylinder(radius=0.01, height=0.06, sections=24)
        arm.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
        arm.apply_translation([0.13, y, 0.03])
        arms.append(arm)
    bar = trimesh.creation.cylinder(radius=0.01, height=0.09, sections=24)
    bar.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    bar.apply_translation([0.16, 0.0, 0.03])
    return (body, arms[0], bar, arms[1])


def test_handle_piece_finds_the_bar_of_a_loop_handle_that_fits_no_single_cylinder():
    from zerodex.grasp.template import handle_piece

    pieces = _loop_handle_pieces()
    loop = trimesh.util.concatenate(pieces[1:])
    p, fi = trimesh.sample.sample_surface(loop, 600, seed=3)
    n = loop.face_normals[fi]
    outer = p[:, 0] > 0.115  # the region: the loop's visible outside, not its inner faces on the body
    whole = fit_cylinder(p[outer], n[outer])
    piece = handle_piece(pieces, p[outer], n[outer])
    assert piece is not None and piece.index == 2
    assert abs(piece.fit.axis_obj @ np.array([0.0, 1.0, 0.0])) > 0.999
    assert piece.fit.radius_m == pytest.approx(0.01, abs=1e-3)
    assert piece.fit.handle_like and piece.fit.radius_m <= THIN_HANDLE_RADIUS_M
    assert piece.mask.sum() < outer.sum()  # only the bar's points
    assert not (whole.handle_like and abs(whole.radius_m - 0.01) < 2e-3)  # the loop as one cylinder is not the bar
    # a region on a single body piece (no handle under it) gives none
    top = trimesh.sample.sample_surface(pieces[0], 300, seed=4)
    assert handle_piece(pieces, top[0], pieces[0].face_normals[top[1]]) is None
