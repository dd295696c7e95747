import numpy as np
import pytest

from zerodex.geometry.errors import GeometryError
from zerodex.geometry.surface_sampling import farthest_point_indices


def test_farthest_point_sampling_from_a_given_start_takes_the_extremes_of_a_line():
    points = np.linspace(0.0, 1.0, 11)[:, None] * np.array([[1.0, 0.0, 0.0]])
    assert farthest_point_indices(points, 3, start=0).tolist() == [0, 10, 5]
    assert farthest_point_indices(points, 3, start=0).tolist() == farthest_point_indices(points, 3, start=0).tolist()


def test_farthest_point_sampling_from_a_drawn_start_spreads_the_points():
    rng = np.random.default_rng(1)
    corners = np.array([[x, y, 0.0] for x in (0.0, 1.0) for y in (0.0, 1.0)])
    cloud = np.concatenate([corners, 0.4 + 0.2 * rng.random((50, 3)) * [1, 1, 0]])
    idx = farthest_point_indices(cloud, 4, np.random.default_rng(0))
    assert len(set(idx.tolist())) == 4
    assert sum(i < 4 for i in idx.tolist()) >= 3  # the spread set reaches the far corners
    with pytest.raises(GeometryError, match="rng or start"):
        farthest_point_indices(cloud, 2)
