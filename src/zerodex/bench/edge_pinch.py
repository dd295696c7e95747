"""The edge pinch in physics: a scenario's wrapper put over the table's edge at several poses, the
single-step pipeline's edge pinch run on each, judged by the simulator (in the bin or not).

The placement is a benchmark's set-up (the simulator's pose of the object is set and settled, as
the slide to the edge leaves it; `place_over_edge`), so that the pinch is measured apart from the
slide. What crosses into the pipeline is what a real robot has: the estimates, the images, the
simulated VLM's answers.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from zerodex.bench.episode import SIM_LABEL

#: (how far past the -y edge, m; the object's centre x, m): the poses `zerodex bench edge-pinch`
#: puts the wrapper at, around where seed 101's slide leaves it (2.7 cm past, x = -0.03 m).
PLACEMENTS: tuple[tuple[float, float], ...] = (
    (0.027, -0.03), (0.027, -0.025), (0.03, -0.03), (0.027, -0.05), (0.025, -0.03), (0.03, 0.0))


@dataclass(frozen=True)
class EdgePinchEpisode:
    past_m: float
    x_m: float
    success: bool
    failure: str | None
    detail: str
    grasp: str | None
    wall_s: float

    def to_json(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class EdgePinchReport:
    scenario: str
    seed: int
    settings: dict[str, Any]
    episodes: tuple[EdgePinchEpisode, ...]
    wall_s: float

    @property
    def successes(self) -> int:
        return sum(e.success for e in self.episodes)


def place_over_edge(env: Any, name: str, past_m: float, x_m: float) -> None:
    """Set-up: put the object `name` `past_m` over the table's -y edge with its centre at x = `x_m`
    (measured on its estimate's mesh), keep its orientation, and let it settle."""
    world = env.scene.world
    known = {k.name: k for k in env.known_objects()}
    V = known[name].mesh_world().vertices
    edge_y = float(known["table"].mesh_world().vertices[:, 1].min())
    T = world.T_world_obj(name).copy()
    T[0, 3] += x_m - 0.5 * (V[:, 0].min() + V[:, 0].max())
    T[1, 3] += (edge_y - past_m) - V[:, 1].min()
    world.set_object_pose(name, T)
    world.settle()


def run_edge_pinch_bench(scenario: str = "throw_away_trash", seed: int = 101,
                         placements: Sequence[tuple[float, float]] = PLACEMENTS, pinch: Any = None,
                         object_name: str = "trash",
                         progress: Callable[[int, int], None] | None = None) -> EdgePinchReport:
    """Each placement in a fresh scene of `scenario` / `seed`, the edge pinch with `pinch` (a
    `grasp.edge_pinch.EdgePinchSettings`, None: its defaults)."""
    import zerodex.sim.sim_vlm  # noqa: F401  (registers the simulated VLM)
    from zerodex.execution import PipelineSettings, run_single_step
    from zerodex.grasp.edge_pinch import EdgePinchSettings
    from zerodex.sim.env import SimEnv
    from zerodex.vlm.calllog import CallLog
    from zerodex.vlm.factory import make_backend

    pinch = pinch or EdgePinchSettings()
    t0 = time.perf_counter()
    out: list[EdgePinchEpisode] = []
    for i, (past, x) in enumerate(placements):
        t1 = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp, SimEnv(scenario, seed, views=3) as env:
            place_over_edge(env, object_name, past, x)
            backend = make_backend("sim", call_log=CallLog(Path(tmp) / "vlm_calls.jsonl"), truth=env.scene,
                                   profile="default", seed=seed)
            report = run_single_step(env, backend, tmp, None,
                                     PipelineSettings(grasp_method="edge_pinch", edge_pinch=pinch, seed=seed))
            success = bool(env.evaluate().get("success")) and report.completed
        motion = report.values.get("motion")
        grasp = None if motion is None or motion.grasp is None else motion.grasp.label
        failure = None if report.failure is None else report.failure.code
        out.append(EdgePinchEpisode(past, x, success, None if success else (failure or "condition_not_met"),
                                    "" if report.failure is None else report.failure.detail, grasp,
                                    time.perf_counter() - t1))
        if progress:
            progress(i + 1, len(placements))
    return EdgePinchReport(scenario, seed, {"pitches_deg": list(pinch.pitches_deg), "yaws_deg": list(pinch.yaws_deg),
                                            "inset_m": pinch.inset_m, "squeeze_rad": pinch.squeeze_rad,
                                            "thumb_squeeze_rad": pinch.thumb_squeeze_rad},
                           tuple(out), time.perf_counter() - t0)


def report_to_json(report: EdgePinchReport, machine: dict[str, Any]) -> dict[str, Any]:
    return {"machine": machine, "vlm": f"{SIM_LABEL} (sim:default)", "scenario": report.scenario, "seed": report.seed,
            "settings": report.settings, "successes": report.successes, "episodes_run": len(report.episodes),
            "wall_s": report.wall_s, "episodes": [e.to_json() for e in report.episodes]}


def report_table(report: EdgePinchReport) -> Any:
    from rich.table import Table

    table = Table(title=f"edge pinch in physics: {report.scenario} seed {report.seed}, {report.settings} "
                        f"({SIM_LABEL})")
    for col in ("past the edge (cm)", "x (m)", "in the bin", "failure", "grasp", "wall (s)"):
        table.add_column(col)
    for e in report.episodes:
        table.add_row(f"{100 * e.past_m:.1f}", f"{e.x_m:+.3f}", "yes" if e.success else "no",
                      e.failure or "-", e.grasp or "-", f"{e.wall_s:.1f}")
    return table
