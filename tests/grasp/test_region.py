import numpy as np
import pytest
import trimesh

from zerodex.grasp.errors import GraspError
from zerodex.grasp.region import dense_region_samples, faces_of_vertices, sample_faces


def test_a_coarse_cans_rim_vertices_give_samples_all_over_its_side():
    can = trimesh.creation.cylinder(radius=0.033, height=0.12, sections=16)
    v = np.asarray(can.vertices)
    rims = np.flatnonzero(np.isclose(np.linalg.norm(v[:, :2], axis=1), 0.033, atol=1e-6))
    p, n = dense_region_samples(can, rims, 2000, seed=100)
    assert p.shape == (2000, 3) and n.shape == (2000, 3)
    # the side: samples between the rims, not only at them, with radial outward normals
    assert np.all(np.abs(n[:, 2]) < 1e-6)
    assert np.all(np.linalg.norm(p[:, :2], axis=1) <= 0.033 + 1e-9)
    heights = np.histogram(p[:, 2], bins=6, range=(-0.06, 0.06))[0]
    assert heights.min() > 2000 / 6 * 0.7  # area-weighted: even along the side
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)


def test_samples_follow_face_area_and_an_empty_region_is_an_error():
    box = trimesh.creation.box(extents=[0.2, 0.1, 0.02])
    top = box.face_normals[:, 2] > 0.9
    side = np.abs(box.face_normals[:, 0]) > 0.9
    p, n = sample_faces(box, top | side, 4000, seed=101)
    frac_top = np.mean(n[:, 2] > 0.9)
    expected = 0.02 / (0.02 + 2 * 0.1 * 0.02)  # top 0.2 x 0.1 against two 0.1 x 0.02 ends
    assert frac_top == pytest.approx(expected, abs=0.03)
    assert not faces_of_vertices(box, [0, 1]).any()
    with pytest.raises(GraspError, match="no area"):
        dense_region_samples(box, [0, 1])
    with pytest.raises(GraspError, match="vertex indices"):
        faces_of_vertices(box, [99])
