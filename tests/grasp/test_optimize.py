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
def test_box_grasp_passes_validation_and_ablation_moves_contacts(box_problem):
    scene, p, n = box_problem
    protocol = ValidationProtocol(duration_s=0.3)
    on = optimize_grasps(scene, p, n, OptimizeSettings(batch_size=32, max_validations=4, protocol=protocol, seed=101))
    assert any(g.validated for g in on.grasps)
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
