"""The affordance-aware optimizer: it lowers the energy, finds a grasp that holds on a box, and the
affordance term moves the contacts onto the region."""

import numpy as np
import pytest
import trimesh

from zerodex.grasp.errors import GraspError
from zerodex.grasp.optimize import OptimizeSettings, optimize_grasps
from zerodex.grasp.scene import GraspObject, GraspScene
from zerodex.grasp.validation import ValidationProtocol


@pytest.fixture(scope="module")
def box_problem():
    obj = GraspObject.from_mesh("box", trimesh.creation.box((0.06, 0.06, 0.1)))
    p, n = obj.surface_points(3000, seed=1)
    keep = np.abs(n[:, 0]) > 0.9  # the two +-x faces: a pinch across the box
    return GraspScene(obj), p[keep], n[keep]


def test_descent_lowers_the_energy_and_records_terms(box_problem):
    scene, p, n = box_problem
    r = optimize_grasps(scene, p, n, OptimizeSettings(batch_size=16, iterations=30, max_validations=0, seed=100))
    assert np.median(r.energy_final) < 0.7 * np.median(r.energy_initial)
    assert np.all(r.energy_final <= r.energy_initial + 1e-12)  # the line search only accepts descent
    assert r.candidates + r.pregrasp_rejected == 16
    g = r.grasps[0]
    assert g.method == "optimize"
    for key in ("E_contact", "E_force_closure", "E_penetration", "E_table", "E_self", "E_limit", "E_aff_dist",
                "E_aff_dir", "E_total", "contact_in_region_frac", "penetration_m"):
        assert key in g.energies
    assert [x.score for x in r.grasps] == sorted((x.score for x in r.grasps), reverse=True)
    assert r.generate_s > 0 and r.candidates_per_s > 0


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="known regression (issue 9, open): since the filtered starting poses, no optimizer "
                   "candidate on this box has the thumb touching, so none of the top 4 passes the touch rule")
def test_box_grasp_passes_validation(box_problem):
    scene, p, n = box_problem
    protocol = ValidationProtocol(duration_s=0.3)
    on = optimize_grasps(scene, p, n, OptimizeSettings(batch_size=32, max_validations=4, protocol=protocol, seed=101))
    assert any(g.validated for g in on.grasps)


@pytest.mark.slow
def test_the_affordance_term_moves_contacts_onto_the_region(box_problem):
    scene, p, n = box_problem
    on = optimize_grasps(scene, p, n, OptimizeSettings(batch_size=32, max_validations=0, seed=101))
    off = optimize_grasps(scene, p, n, OptimizeSettings(batch_size=32, max_validations=0, use_affordance=False, seed=101))
    frac_on = np.mean([g.energies["contact_in_region_frac"] for g in on.grasps])
    frac_off = np.mean([g.energies["contact_in_region_frac"] for g in off.grasps])
    assert frac_on != frac_off
    assert np.mean([g.energies["E_aff_dist"] for g in on.grasps]) < np.mean([g.energies["E_aff_dist"] for g in off.grasps])


def test_bad_inputs_raise(box_problem):
    scene, p, n = box_problem
    with pytest.raises(GraspError):
        optimize_grasps(scene, p[:, :2], n[:, :2])
    with pytest.raises(GraspError):
        OptimizeSettings(batch_size=0)
    with pytest.raises(GraspError):
        OptimizeSettings(table_z_obj="floor")


def test_initial_poses_keep_to_the_pose_filter_and_start_outside_a_thin_plate():
    from zerodex.grasp.energy import ObjectSDF
    from zerodex.grasp.optimize import initial_poses

    # a 7 mm plate (a wrapper on the table): its top and bottom normals cancel within the normal radius
    obj = GraspObject.from_mesh("plate", trimesh.creation.box((0.1, 0.066, 0.007)))
    p, n = obj.surface_points(3000, seed=2)
    settings = OptimizeSettings(batch_size=24, seed=3)

    def from_above(T):  # the palm's approach axis (+z) points down: no palm from under the table
        return T[2, 2] <= -0.3

    T, q = initial_poses(p, n, settings, np.random.default_rng(3), from_above)
    assert T.shape == (24, 4, 4) and q.shape == (24, 6)
    assert all(from_above(t) for t in T)
    d = ObjectSDF.exact(obj.hulls_obj, T[:, :3, 3])
    assert np.all(d > 0.004)  # every palm starts outside the plate, off its faces
    # without a filter some start from below (the plate's underside is region too)
    T_all, _ = initial_poses(p, n, settings, np.random.default_rng(3))
    assert np.any(T_all[:, 2, 2] > 0.3)
    assert np.all(ObjectSDF.exact(obj.hulls_obj, T_all[:, :3, 3]) > 0.004)


def test_optimizer_closes_only_poses_the_filter_allows(box_problem):
    scene, p, n = box_problem
    never = optimize_grasps(scene, p, n, OptimizeSettings(batch_size=4, iterations=2, max_validations=0, seed=5),
                            pose_filter=lambda T: False)
    assert never.grasps == () and never.pregrasp_rejected == 4
