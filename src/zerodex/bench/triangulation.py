"""The triangulation benchmark: our robust lift against plain DLT, OpenCV and pycolmap on seeded
synthetic rigs around a table, with Gaussian pixel noise and gross outlier views.

Setup (all seeded): for each view count, `RIGS_PER_VIEW_COUNT` rigs of 640x480 cameras on a
240-degree arc around a table (0.9-1.4 m from its centre, 0.35-0.9 m above it, 50-65 degree
vertical field of view, each looking at a jittered point near the table centre). Points lie on the
table top or up to 0.3 m above it and are inside every image. Each observation gets N(0, sigma^2)
noise per pixel coordinate; then round(outlier_frac * views) views per point, drawn at random, are
replaced by a uniform random pixel of the image (a gross outlier: the VLM pointed elsewhere).

Methods, each called once per point; the time per point is the median over points of the wall
time of that one call (per-rig setup excluded; the median keeps other processes' bursts on a
shared machine out of it):
- ours: `robust_lift` (epsilon 20 px), reporting its point whatever its support;
- ours_batched: `robust_lift_batch`, the same lift over all of a rig's points of the configuration
  in one call (points equal ours's to rounding). Its time per point is, per rig, the fastest of
  `BATCH_REPEATS` calls divided by the rig's points, then the median over the rigs: one call lasts
  milliseconds, long enough that other processes on a shared machine interrupt most calls, where
  the median over short single calls sees mostly uninterrupted ones;
- dlt: all-view normalized DLT + Gauss-Newton (`triangulate`, cheirality not enforced);
- opencv: `cv2.triangulatePoints` on the pair of views whose optical axes make the widest angle
  (a rule that uses only the rig, never the observations or the truth);
- pycolmap: `pycolmap.estimate_triangulation` (LO-RANSAC), reprojection residual with the same
  20 px threshold, fixed RANSAC seed; skipped with a note when pycolmap is not installed.
A method that returns no point counts as an infinite error for that point.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
from rich.table import Table

from zerodex.geometry.camera import (
    Camera,
    T_world_cam_look_at,
    intrinsics_from_vertical_fov,
)
from zerodex.geometry.batched_lift import robust_lift_batch
from zerodex.geometry.errors import GeometryError
from zerodex.geometry.rig import Rig
from zerodex.geometry.robust_lift import DEFAULT_EPSILON_PX_AT_640X480, robust_lift
from zerodex.geometry.triangulation import triangulate

METHODS = ("ours", "ours_batched", "dlt", "opencv", "pycolmap")
#: Calls of the batched lift per rig and configuration; the fastest one is timed.
BATCH_REPEATS = 5
DEFAULT_VIEWS = (2, 3, 4, 5, 6)
DEFAULT_SIGMAS_PX = (1.0, 3.0, 6.0)
DEFAULT_OUTLIER_FRACS = (0.0, 0.2, 0.4)
DEFAULT_POINTS = 500
RIGS_PER_VIEW_COUNT = 8
IMAGE_SIZE = (640, 480)
ARC_RAD = np.deg2rad(240.0)
MIN_SEPARATION_RAD = np.deg2rad(25.0)
#: Stand-in error for a point a method failed on, so percentiles stay defined (reported as None).
_FAILED_MM = 1e30


@dataclass(frozen=True)
class BenchRow:
    """One method on one configuration; errors in millimetres, None where undefined (failures)."""

    method: str
    views: int
    sigma_px: float
    outlier_frac: float
    median_mm: float | None
    p90_mm: float | None
    us_per_point: float
    failed_frac: float
    outlier_views: int
    points: int

    def to_json(self) -> dict[str, object]:
        return {
            "method": self.method,
            "views": self.views,
            "sigma_px": self.sigma_px,
            "outlier_frac": self.outlier_frac,
            "median_mm": self.median_mm,
            "p90_mm": self.p90_mm,
            "us_per_point": self.us_per_point,
        }


@dataclass(frozen=True)
class BenchReport:
    rows: tuple[BenchRow, ...]
    notes: tuple[str, ...] = field(default_factory=tuple)
    methods: tuple[str, ...] = METHODS

    def row(self, method: str, views: int, sigma_px: float, outlier_frac: float) -> BenchRow | None:
        for r in self.rows:
            if (r.method, r.views, r.sigma_px, r.outlier_frac) == (method, views, sigma_px, outlier_frac):
                return r
        return None


@dataclass(frozen=True)
class _Case:
    """One point: its rig index, truth and per-view observations."""

    rig_index: int
    point_world: np.ndarray
    uv_px: np.ndarray  # (V, 2)


def run_triangulation_bench(
    *,
    points: int = DEFAULT_POINTS,
    seed: int = 0,
    views: Sequence[int] = DEFAULT_VIEWS,
    sigmas_px: Sequence[float] = DEFAULT_SIGMAS_PX,
    outlier_fracs: Sequence[float] = DEFAULT_OUTLIER_FRACS,
    methods: Sequence[str] = METHODS,
    epsilon_px: float = DEFAULT_EPSILON_PX_AT_640X480,
    progress: Callable[[int, int], None] | None = None,
) -> BenchReport:
    """Run every method on every (views, sigma, outlier fraction) with `points` points each."""
    if points < 1:
        raise GeometryError(f"benchmark needs at least one point per configuration, got {points}")
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise GeometryError(f"unknown benchmark method(s) {unknown}; known: {', '.join(METHODS)}")
    notes: list[str] = []
    methods = list(methods)
    pycolmap = None
    if "pycolmap" in methods:
        try:
            import pycolmap
        except ImportError:
            methods.remove("pycolmap")
            notes.append("pycolmap is not installed: its rows are skipped (pip install pycolmap)")
    configs = [(v, s, f) for v in views for s in sigmas_px for f in outlier_fracs]
    total = len(configs)
    rows: list[BenchRow] = []
    rigs_by_views = {
        v: [make_table_rig(v, np.random.default_rng([seed, v, r])) for r in range(RIGS_PER_VIEW_COUNT)] for v in views
    }
    solvers_by_views = {
        v: [_Solvers(rig, epsilon_px, pycolmap, seed) for rig in rigs_by_views[v]] for v in views
    }
    for done, (v, sigma, frac) in enumerate(configs):
        rng = np.random.default_rng([seed, v, round(sigma * 1000), round(frac * 1000), 7])
        rigs = rigs_by_views[v]
        cases = [_make_case(rigs, i % len(rigs), sigma, frac, rng) for i in range(points)]
        n_out = outlier_count(v, frac)
        for method in methods:
            errors_m = np.empty(points)
            if method == "ours_batched":
                seconds = _solve_batched(solvers_by_views[v], cases, errors_m)
                rows.append(_row(method, v, sigma, frac, errors_m, seconds, n_out))
                continue
            seconds = np.empty(points)
            for i, case in enumerate(cases):
                solver = solvers_by_views[v][case.rig_index]
                t0 = time.perf_counter()
                estimate = solver.solve(method, case.uv_px)
                seconds[i] = time.perf_counter() - t0
                errors_m[i] = np.inf if estimate is None else float(np.linalg.norm(estimate - case.point_world))
            rows.append(_row(method, v, sigma, frac, errors_m, seconds, n_out))
        if progress is not None:
            progress(done + 1, total)
    notes.append(
        "opencv uses the two views whose optical axes are furthest apart; dlt uses every view; "
        "ours, ours_batched and pycolmap use a 20 px consensus threshold"
    )
    if 2 in views and any(outlier_count(2, f) >= 1 for f in outlier_fracs):
        notes.append(
            "with 2 views at 40 % one of the two answers is wrong: no consensus exists, so every method "
            "returns a wrong point (hundreds of mm) or none (failed); no method can recover there"
        )
    return BenchReport(tuple(rows), tuple(notes), tuple(methods))


def outlier_count(views: int, outlier_frac: float) -> int:
    """Outlier views per point: outlier_frac * views rounded half up (2 views at 40 %: 1)."""
    return int(np.floor(outlier_frac * views + 0.5))


def make_table_rig(views: int, rng: np.random.Generator) -> Rig:
    """A rig of `views` 640x480 cameras on a 240-degree arc around a table whose top is z = 0."""
    while True:
        azimuths = np.sort(rng.uniform(0.0, ARC_RAD, views))
        if views < 2 or np.min(np.diff(azimuths)) >= MIN_SEPARATION_RAD:
            break
    azimuths += rng.uniform(0.0, 2 * np.pi)
    cams = []
    width, height = IMAGE_SIZE
    for i, azimuth in enumerate(azimuths):
        radius = rng.uniform(0.9, 1.4)
        eye = np.array([radius * np.cos(azimuth), radius * np.sin(azimuth), rng.uniform(0.35, 0.9)])
        target = np.array([rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), rng.uniform(0.05, 0.15)])
        K = intrinsics_from_vertical_fov(width, height, np.deg2rad(rng.uniform(50.0, 65.0)))
        cams.append(Camera(f"cam{i}", K, width, height, T_world_cam_look_at(eye, target)))
    return Rig(tuple(cams), source="<bench>")


def widest_axis_pair(rig: Rig) -> tuple[int, int]:
    """Indices of the two cameras whose optical axes make the widest angle (rig geometry only)."""
    axes = np.stack([cam.forward_world for cam in rig])
    cos = axes @ axes.T
    i, j = np.triu_indices(len(axes), k=1)
    k = int(np.argmin(cos[i, j]))
    return int(i[k]), int(j[k])


def summarize(report: BenchReport) -> dict[str, object]:
    """The issue's goals, measured: ours vs pycolmap under outliers, ours vs DLT, speed at six views."""
    out: dict[str, object] = {}
    ratios_colmap, ratios_dlt, us6 = [], [], []
    for method in ("ours_batched", "pycolmap"):
        at6 = [r.us_per_point for r in report.rows if r.method == method and r.views == 6]
        if at6:
            out[f"{method}_us_per_point_6_views_max"] = float(np.max(at6))
            out[f"{method}_us_per_point_6_views_median"] = float(np.median(at6))
    for r in report.rows:
        if r.method != "ours":
            continue
        if r.views == 6:
            us6.append(r.us_per_point)
        if r.outlier_frac <= 0 or r.views < 3 or r.median_mm is None:
            continue
        colmap = report.row("pycolmap", r.views, r.sigma_px, r.outlier_frac)
        if colmap is not None and colmap.median_mm:
            ratios_colmap.append(r.median_mm / colmap.median_mm)
        dlt = report.row("dlt", r.views, r.sigma_px, r.outlier_frac)
        if dlt is not None and dlt.median_mm:
            ratios_dlt.append(r.median_mm / dlt.median_mm)
    if ratios_colmap:
        out["ours_over_pycolmap_median_max"] = float(np.max(ratios_colmap))
        out["ours_over_pycolmap_median_mean"] = float(np.mean(ratios_colmap))
    if ratios_dlt:
        out["ours_over_dlt_median_max"] = float(np.max(ratios_dlt))
    if us6:
        out["ours_us_per_point_6_views_max"] = float(np.max(us6))
    return out


def report_to_json(report: BenchReport, machine: dict[str, object]) -> dict[str, object]:
    """The benchmark's JSON object: {"machine": {...}, "results": [{method, views, sigma_px, ...}, ...]}."""
    return {"machine": machine, "results": [row.to_json() for row in report.rows]}


def report_table(report: BenchReport) -> Table:
    """A rich table: one row per (configuration, method), a rule between configurations."""
    table = Table(title="Triangulation: 3D error (mm) and time per point", min_width=78)
    for name, justify in (
        ("views", "right"), ("sigma px", "right"), ("outliers", "right"), ("method", "left"),
        ("median mm", "right"), ("p90 mm", "right"), ("failed", "right"), ("us/pt", "right"),
    ):
        table.add_column(name, justify=justify)
    previous = None
    for row in report.rows:
        config = (row.views, row.sigma_px, row.outlier_frac)
        if previous is not None and config != previous:
            table.add_section()
        previous = config
        table.add_row(
            str(row.views),
            f"{row.sigma_px:g}",
            f"{row.outlier_views} ({row.outlier_frac:.0%})",
            row.method,
            _mm(row.median_mm),
            _mm(row.p90_mm),
            f"{row.failed_frac:.0%}",
            f"{row.us_per_point:.0f}",
        )
    return table


def summary_line(report: BenchReport, *, points: int, seed: int) -> str:
    """One line: the goals of the issue, measured."""
    s = summarize(report)
    configs = len({(r.views, r.sigma_px, r.outlier_frac) for r in report.rows})
    parts = [f"{configs} configurations x {points} points, seed {seed}"]
    if "ours_over_pycolmap_median_max" in s:
        parts.append(
            "ours/pycolmap median under outliers (3-6 views): "
            f"max {s['ours_over_pycolmap_median_max']:.3f}, mean {s['ours_over_pycolmap_median_mean']:.3f}"
        )
    if "ours_over_dlt_median_max" in s:
        parts.append(f"ours/dlt median under outliers: max {s['ours_over_dlt_median_max']:.3f}")
    if "ours_us_per_point_6_views_max" in s:
        parts.append(f"ours at 6 views: {s['ours_us_per_point_6_views_max']:.0f} us/point (max)")
    if "ours_batched_us_per_point_6_views_max" in s:
        batched = (
            f"ours_batched at 6 views: {s['ours_batched_us_per_point_6_views_median']:.1f} us/point (median), "
            f"{s['ours_batched_us_per_point_6_views_max']:.1f} (max)"
        )
        if "pycolmap_us_per_point_6_views_max" in s:
            batched += (
                f" against pycolmap's {s['pycolmap_us_per_point_6_views_median']:.1f} (median), "
                f"{s['pycolmap_us_per_point_6_views_max']:.1f} (max)"
            )
        parts.append(batched)
    return "; ".join(parts)


# ------------------------------------------------------------------------------ private
def _mm(value: float | None) -> str:
    return "fail" if value is None else f"{value:.1f}"


class _Solvers:
    """Per-rig precomputation for every method (kept out of the timed calls)."""

    def __init__(self, rig: Rig, epsilon_px: float, pycolmap_module, seed: int) -> None:
        self.rig = rig
        self.cameras = tuple(rig)
        self.names = rig.names
        self.epsilon_px = epsilon_px
        a, b = widest_axis_pair(rig)
        self.pair = (a, b)
        self.P_pair = (self.cameras[a].projection_matrix, self.cameras[b].projection_matrix)
        self.pycolmap = pycolmap_module
        if pycolmap_module is not None:
            self.colmap_cams = [
                pycolmap_module.Camera(
                    model="PINHOLE",
                    width=cam.width,
                    height=cam.height,
                    params=[cam.K[0, 0], cam.K[1, 1], cam.K[0, 2], cam.K[1, 2]],
                )
                for cam in self.cameras
            ]
            self.colmap_poses = [pycolmap_module.Rigid3d(cam.T_cam_world[:3, :]) for cam in self.cameras]
            options = pycolmap_module.EstimateTriangulationOptions()
            options.residual_type = pycolmap_module.TriangulationResidualType.REPROJECTION_ERROR
            options.ransac.max_error = self.cameras[0].scaled_threshold_px(epsilon_px)
            options.ransac.random_seed = int(seed)
            self.colmap_options = options

    def solve_batch(self, uv_px: np.ndarray) -> np.ndarray:
        """(K, V, 2) pixels -> (K, 3) points of the batched lift (NaN where none)."""
        return robust_lift_batch(self.cameras, uv_px, epsilon_px=self.epsilon_px).points_world

    def solve(self, method: str, uv_px: np.ndarray) -> np.ndarray | None:
        if method == "ours":
            result = robust_lift(self.cameras, dict(zip(self.names, uv_px)), epsilon_px=self.epsilon_px)
            return result.point_world
        if method == "dlt":
            try:
                return triangulate(self.cameras, uv_px, require_in_front=False).point_world
            except GeometryError:
                return None
        if method == "opencv":
            a, b = self.pair
            X = cv2.triangulatePoints(self.P_pair[0], self.P_pair[1], uv_px[a].reshape(2, 1), uv_px[b].reshape(2, 1))
            w = X[3, 0]
            return None if abs(w) < 1e-15 else X[:3, 0] / w
        if method == "pycolmap":
            out = self.pycolmap.estimate_triangulation(uv_px, self.colmap_poses, self.colmap_cams, self.colmap_options)
            return None if out is None else np.asarray(out["xyz"], dtype=np.float64)
        raise GeometryError(f"unknown benchmark method '{method}'")


def _solve_batched(solvers: Sequence["_Solvers"], cases: Sequence[_Case], errors_m: np.ndarray) -> np.ndarray:
    """Lift each rig's cases in one `robust_lift_batch` call; fills `errors_m` (inf where no point)
    and returns the seconds per point of each rig (the fastest of `BATCH_REPEATS` calls)."""
    seconds = []
    rig_of = np.array([case.rig_index for case in cases])
    for r, solver in enumerate(solvers):
        idx = np.flatnonzero(rig_of == r)
        if idx.size == 0:
            continue
        uv = np.stack([cases[i].uv_px for i in idx])
        fastest = np.inf
        for _ in range(BATCH_REPEATS):
            t0 = time.perf_counter()
            points = solver.solve_batch(uv)
            fastest = min(fastest, time.perf_counter() - t0)
        seconds.append(fastest / idx.size)
        truth = np.stack([cases[i].point_world for i in idx])
        err = np.linalg.norm(points - truth, axis=1)
        errors_m[idx] = np.where(np.isfinite(err), err, np.inf)
    return np.array(seconds)


def _make_case(rigs: Sequence[Rig], rig_index: int, sigma: float, frac: float, rng: np.random.Generator) -> _Case:
    rig = rigs[rig_index]
    cams = tuple(rig)
    for _ in range(1000):
        point = np.array(
            [rng.uniform(-0.25, 0.25), rng.uniform(-0.2, 0.2), 0.0 if rng.random() < 0.3 else rng.uniform(0.0, 0.3)]
        )
        projections = [cam.project(point) for cam in cams]
        if all(bool(p.in_image[0]) for p in projections):
            break
    else:  # pragma: no cover - the rigs look at the table centre, so this cannot happen
        raise GeometryError("benchmark: no table point is visible in every view of a rig")
    uv = np.stack([p.uv_px[0] for p in projections]) + rng.normal(0.0, sigma, (len(cams), 2))
    n_out = outlier_count(len(cams), frac)
    if n_out:
        for k in rng.choice(len(cams), size=n_out, replace=False):
            cam = cams[int(k)]
            uv[k] = rng.uniform([-0.5, -0.5], [cam.width - 0.5, cam.height - 0.5])
    return _Case(rig_index, point, uv)


def _row(method: str, views: int, sigma: float, frac: float, errors_m: np.ndarray, seconds: np.ndarray, n_out: int) -> BenchRow:
    errors_mm = np.where(np.isfinite(errors_m), errors_m * 1000.0, _FAILED_MM)
    median = float(np.percentile(errors_mm, 50))
    p90 = float(np.percentile(errors_mm, 90))
    median, p90 = (value if value < _FAILED_MM / 10 else np.inf for value in (median, p90))
    return BenchRow(
        method=method,
        views=views,
        sigma_px=float(sigma),
        outlier_frac=float(frac),
        median_mm=median if np.isfinite(median) else None,
        p90_mm=p90 if np.isfinite(p90) else None,
        us_per_point=float(np.median(seconds)) * 1e6,
        failed_frac=float(np.mean(~np.isfinite(errors_m))),
        outlier_views=n_out,
        points=len(errors_m),
    )
