"""RRT-Connect in numpy with batched motion checks.

OMPL's RRTConnect from Python calls the validity checker once per configuration through its
Python callback; here every motion (an extension, a greedy connection, a shortcut) is
discretised at once and handed to the checker as one (N, J) batch, which a vectorised checker
(`zerodex.motion.spheres`) answers in one call. The checker's contract,
`first_invalid(q_rad (N, J)) -> int | None`: the index of the first invalid row in the given
order (rows after it need not be evaluated), or None when all are valid.

Extensions are checked in a coarse-to-fine order (a collision anywhere on the motion rejects
it, and a coarse pass finds most of them early); connections in order from the tree outwards
(the tree grows up to the last valid step). The path is then shortened: a greedy pass that
joins each vertex to the farthest later vertex it sees in a straight line, then random
shortcuts between points on the path, each shortcut one batched check.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

FirstInvalid = Callable[[np.ndarray], "int | None"]


@dataclass(frozen=True)
class BatchRrtSettings:
    """range_rad: longest extension (L2, joint space); step_rad: motion resolution (the largest
    joint change between checked configurations); shortcut_tries: random shortcuts tried after
    the greedy pass."""

    time_limit_s: float = 5.0
    range_rad: float = 1.0
    step_rad: float = 0.03
    shortcut_tries: int = 40
    partial_extend: bool = False
    """Keep the valid part of a blocked extension (checked in order from the tree) instead of
    rejecting it (checked coarse to fine)."""


def motion_points(q_a: np.ndarray, q_b: np.ndarray, step_rad: float, include_start: bool = False) -> np.ndarray:
    """Configurations (n, J) along the straight line a -> b at most `step_rad` apart on every
    joint, ending at b (and starting at a when `include_start`)."""
    span = float(np.max(np.abs(q_b - q_a)))
    n = max(1, int(math.ceil(span / step_rad)))
    t = np.arange(0 if include_start else 1, n + 1) / n
    return q_a + (q_b - q_a) * t[:, None]


def coarse_to_fine(n: int) -> np.ndarray:
    """A permutation of range(n) visiting every 8th, then every 4th, 2nd, then the rest (the end,
    index n-1, first: in RRT extensions it is the new node)."""
    seen = np.zeros(n, dtype=bool)
    order = [n - 1]
    seen[n - 1] = True
    for stride in (8, 4, 2, 1):
        idx = np.arange(stride - 1, n, stride)
        idx = idx[~seen[idx]]
        seen[idx] = True
        order.extend(idx.tolist())
    return np.array(order, dtype=int)


def motion_valid(first_invalid: FirstInvalid, q_a: np.ndarray, q_b: np.ndarray, step_rad: float) -> bool:
    """Every configuration on a -> b (a excluded) valid, checked coarse to fine in one batch."""
    pts = motion_points(q_a, q_b, step_rad)
    return first_invalid(pts[coarse_to_fine(len(pts))]) is None


class _Tree:
    def __init__(self, root: np.ndarray, capacity: int = 1024):
        self.q = np.empty((capacity, len(root)))
        self.parent = np.empty(capacity, dtype=int)
        self.q[0], self.parent[0], self.n = root, -1, 1

    def add(self, q: np.ndarray, parent: int) -> int:
        if self.n == len(self.q):
            self.q = np.concatenate([self.q, np.empty_like(self.q)])
            self.parent = np.concatenate([self.parent, np.empty_like(self.parent)])
        self.q[self.n], self.parent[self.n] = q, parent
        self.n += 1
        return self.n - 1

    def nearest(self, q: np.ndarray) -> int:
        d = self.q[:self.n] - q
        return int(np.argmin(np.einsum("ij,ij->i", d, d)))

    def branch(self, i: int) -> list[np.ndarray]:
        out = []
        while i >= 0:
            out.append(self.q[i])
            i = int(self.parent[i])
        return out


def rrt_connect(first_invalid: FirstInvalid, q_start: np.ndarray, q_goal: np.ndarray,
                lower: np.ndarray, upper: np.ndarray, rng: np.random.Generator,
                settings: BatchRrtSettings = BatchRrtSettings()) -> np.ndarray | None:
    """A path (N, J) from q_start to q_goal, both assumed valid, or None within the time limit."""
    t_end = time.perf_counter() + settings.time_limit_s
    trees = [_Tree(np.asarray(q_start, float)), _Tree(np.asarray(q_goal, float))]
    start_tree = trees[0]
    step, reach = settings.step_rad, settings.range_rad
    while time.perf_counter() < t_end:
        a, b = trees
        target = rng.uniform(lower, upper)
        i = a.nearest(target)
        delta = target - a.q[i]
        dist = float(np.linalg.norm(delta))
        q_new = target if dist <= reach else a.q[i] + delta * (reach / dist)
        if settings.partial_extend:
            pts = motion_points(a.q[i], q_new, step)
            bad = first_invalid(pts)
            if bad is None:
                k = a.add(q_new, i)
            elif bad >= 2:
                q_new = pts[bad - 1]
                k = a.add(q_new, i)
            else:
                k = None
        elif motion_valid(first_invalid, a.q[i], q_new, step):
            k = a.add(q_new, i)
        else:
            k = None
        if k is not None:
            # Greedy connection of the other tree towards the new node, in one batch.
            j = b.nearest(q_new)
            pts = motion_points(b.q[j], q_new, step)
            bad = first_invalid(pts)
            if bad is None:
                path = b.branch(j)[::-1] + a.branch(k)
                if b is start_tree:
                    return np.array(path)
                return np.array(path[::-1])
            # Keep the valid part of the connection as nodes about `reach` apart.
            if bad > 0:
                last = pts[bad - 1]
                length = float(np.linalg.norm(last - b.q[j]))
                parts = max(1, int(math.ceil(length / reach)))
                parent = j
                for s in range(1, parts + 1):
                    parent = b.add(b.q[j] + (last - b.q[j]) * (s / parts), parent)
        trees.reverse()
    return None


def shorten(first_invalid: FirstInvalid, path: np.ndarray, step_rad: float, rng: np.random.Generator,
            tries: int = 40, deadline: float | None = None) -> np.ndarray:
    """A shorter valid path with the same ends: greedy farthest-visible vertex jumps, then random
    shortcuts between points on two different segments."""
    path = np.asarray(path, float)
    out = [path[0]]
    i = 0
    while i < len(path) - 1:
        j = len(path) - 1
        while j > i + 1 and not motion_valid(first_invalid, path[i], path[j], step_rad):
            j -= 1
        out.append(path[j])
        i = j
    path = np.array(out)
    for _ in range(tries):
        if len(path) < 3 or (deadline is not None and time.perf_counter() > deadline):
            break
        seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        s1, s2 = np.sort(rng.uniform(0, cum[-1], 2))
        k1 = int(np.searchsorted(cum, s1, side="right") - 1)
        k2 = int(np.searchsorted(cum, s2, side="right") - 1)
        k1, k2 = min(k1, len(seg) - 1), min(k2, len(seg) - 1)
        if k1 == k2:
            continue
        p1 = path[k1] + (path[k1 + 1] - path[k1]) * ((s1 - cum[k1]) / max(seg[k1], 1e-12))
        p2 = path[k2] + (path[k2 + 1] - path[k2]) * ((s2 - cum[k2]) / max(seg[k2], 1e-12))
        old = (cum[k1 + 1] - s1) + (s2 - cum[k2]) + (cum[k2] - cum[k1 + 1])
        if np.linalg.norm(p2 - p1) >= old - 1e-9:
            continue
        if motion_valid(first_invalid, p1, p2, step_rad):
            path = np.concatenate([path[:k1 + 1], [p1, p2], path[k2 + 1:]])
    # Drop vertices that are (nearly) collinear repeats.
    keep = [0] + [k for k in range(1, len(path)) if np.linalg.norm(path[k] - path[k - 1]) > 1e-9]
    return path[keep]
