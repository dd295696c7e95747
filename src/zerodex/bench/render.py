"""Rendering throughput of the simulated rig: camera-frames per second for RGB and for RGB + depth.

A camera-frame is one camera's image (and depth map) delivered as numpy arrays: scene update,
OpenGL render, read-back, flip and depth conversion to metres, as `SimScene.render` does it.
The scene is built and one warm-up round rendered before the clock starts.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

from zerodex.sim.scenarios import DEFAULT_SCENARIO

MODES = ("rgb", "rgbd")


@dataclass(frozen=True)
class RenderBenchResult:
    """One mode's throughput: `rounds` renders of every camera took `seconds` of wall time."""

    mode: str
    width: int
    height: int
    cameras: int
    rounds: int
    seconds: float
    camera_frames_per_s: float


@dataclass(frozen=True)
class RenderBenchReport:
    scenario: str
    seed: int
    shadows: bool
    gl_backend: str
    results: tuple[RenderBenchResult, ...]


def run_render_bench(
    scenario: str = DEFAULT_SCENARIO,
    seed: int = 0,
    width: int = 640,
    height: int = 480,
    n_cameras: int = 5,
    rounds: int = 10,
    shadows: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> RenderBenchReport:
    """Time `rounds` renders of all `n_cameras` cameras in each mode (RGB, RGB + depth)."""
    from zerodex.sim.render import gl_backend
    from zerodex.sim.scene import make_scene

    scene = make_scene(scenario, seed, n_cameras=n_cameras, width=width, height=height)
    try:
        renderer = scene.world.renderer(width, height, shadows=shadows)
        names = list(scene.rig.names)
        results = []
        total = len(MODES) * rounds
        done = 0
        for mode in MODES:
            depth = mode == "rgbd"
            for cam in names:  # warm-up: first draws upload textures and compile shaders
                renderer.render(scene.data, cam, rgb=True, depth=depth)
            start = time.perf_counter()
            for _ in range(rounds):
                for cam in names:
                    renderer.render(scene.data, cam, rgb=True, depth=depth)
                done += 1
                if progress is not None:
                    progress(done, total)
            seconds = time.perf_counter() - start
            frames = rounds * len(names)
            results.append(RenderBenchResult(mode, width, height, len(names), rounds, seconds, frames / seconds))
        return RenderBenchReport(scenario, seed, shadows, gl_backend(), tuple(results))
    finally:
        scene.close()


def report_to_json(report: RenderBenchReport, machine: dict[str, Any]) -> dict[str, Any]:
    """The `zerodex bench render --json` document."""
    return {
        "machine": machine,
        "scenario": report.scenario,
        "seed": report.seed,
        "shadows": report.shadows,
        "gl_backend": report.gl_backend,
        "results": [
            {k: v for k, v in asdict(r).items() if k in ("mode", "width", "height", "cameras", "camera_frames_per_s")}
            | {"seconds": round(r.seconds, 4), "rounds": r.rounds}
            for r in report.results
        ],
    }


def report_table(report: RenderBenchReport):
    from rich.table import Table

    table = Table(title=f"render throughput: {report.scenario} seed {report.seed}, shadows {'on' if report.shadows else 'off'}, {report.gl_backend}")
    for col in ("mode", "size", "cameras", "rounds", "seconds", "camera-frames/s"):
        table.add_column(col, justify="right")
    for r in report.results:
        table.add_row(r.mode, f"{r.width}x{r.height}", str(r.cameras), str(r.rounds), f"{r.seconds:.2f}", f"{r.camera_frames_per_s:.1f}")
    return table


def summary_line(report: RenderBenchReport, goal_rgbd_per_s: float = 40.0) -> str:
    rgbd = next(r for r in report.results if r.mode == "rgbd")
    verdict = "meets" if rgbd.camera_frames_per_s >= goal_rgbd_per_s else "misses"
    return (
        f"RGB+depth: {rgbd.camera_frames_per_s:.1f} camera-frames/s at {rgbd.width}x{rgbd.height} "
        f"({verdict} the goal of {goal_rgbd_per_s:.0f})"
    )
