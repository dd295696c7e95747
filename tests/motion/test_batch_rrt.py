"""Batched RRT-Connect on a 2-D point in the unit square with a wall and a narrow gap."""

import numpy as np

from zerodex.motion import batch_rrt

LO, HI = np.zeros(2), np.ones(2)


def wall(q: np.ndarray) -> np.ndarray:
    """True where the point is free: a wall at x in [0.45, 0.55] with a gap at y in [0.8, 0.86]."""
    inside = (q[:, 0] > 0.45) & (q[:, 0] < 0.55) & ~((q[:, 1] > 0.8) & (q[:, 1] < 0.86))
    return ~inside


class Counter:
    def __init__(self):
        self.rows = 0

    def __call__(self, q):
        self.rows += len(q)
        bad = np.flatnonzero(~wall(q))
        return int(bad[0]) if len(bad) else None


def dense_free(path, step=1e-3):
    pts = np.concatenate([batch_rrt.motion_points(a, b, step, include_start=True) for a, b in zip(path[:-1], path[1:])])
    return bool(np.all(wall(pts)))


def test_motion_points_and_the_coarse_to_fine_order():
    pts = batch_rrt.motion_points(np.zeros(2), np.array([0.1, -0.05]), 0.03)
    assert len(pts) == 4 and np.allclose(pts[-1], [0.1, -0.05])
    assert np.max(np.abs(np.diff(np.vstack([[0, 0], pts]), axis=0))) <= 0.03 + 1e-12
    order = batch_rrt.coarse_to_fine(37)
    assert sorted(order.tolist()) == list(range(37)) and order[0] == 36 and order[1] == 7


def test_finds_a_path_through_the_gap_and_shortens_it():
    for seed in range(3):
        rng = np.random.default_rng(seed)
        check = Counter()
        start, goal = np.array([0.1, 0.1]), np.array([0.9, 0.1])
        settings = batch_rrt.BatchRrtSettings(time_limit_s=5.0, range_rad=0.2, step_rad=0.005, partial_extend=seed == 2)
        path = batch_rrt.rrt_connect(check, start, goal, LO, HI, rng, settings)
        assert path is not None
        assert np.allclose(path[0], start) and np.allclose(path[-1], goal)
        assert dense_free(path, 0.005)
        short = batch_rrt.shorten(check, path, 0.005, rng, tries=60)
        assert np.allclose(short[0], start) and np.allclose(short[-1], goal) and dense_free(short, 0.005)
        length = lambda p: float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))  # noqa: E731
        assert length(short) <= length(path) + 1e-9
        assert length(short) < 2.0  # up to the gap and down again is about 1.6
        assert check.rows > 0


def test_no_path_within_the_time_limit_when_the_goal_is_walled_in():
    def boxed(q):
        bad = np.flatnonzero((np.abs(q[:, 0] - 0.8) < 0.1) & (np.abs(q[:, 1] - 0.8) < 0.1) &
                            ~((np.abs(q[:, 0] - 0.8) < 0.05) & (np.abs(q[:, 1] - 0.8) < 0.05)))
        return int(bad[0]) if len(bad) else None

    rng = np.random.default_rng(0)
    settings = batch_rrt.BatchRrtSettings(time_limit_s=0.3, range_rad=0.2, step_rad=0.005)
    assert batch_rrt.rrt_connect(boxed, np.array([0.1, 0.1]), np.array([0.8, 0.8]), LO, HI, rng, settings) is None
