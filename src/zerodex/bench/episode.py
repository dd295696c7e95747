"""One simulated episode of the single-step pipeline, judged by the simulator: what `zerodex run`
and `zerodex bench tasks` both run.

The pipeline (zerodex.execution) never sees simulator truth; here the scenario's success
conditions are evaluated after it, and the episode's outcome gets one failure key of the task
benchmark's breakdown: the pipeline's failure code (`grounding`, `no_trajectory`, `no_grasp`,
`motion_infeasible:<reason>`, `execution:<reason>`) or `condition_not_met` when every stage ran
but the task is not done.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

SIM_LABEL = "simulated VLM"
SINGLE_STEP_SCENARIOS = ("throw_away_trash", "place_pot_on_stove", "cluttered_precise_pick_place", "broom_clean",
                         "pour_kettle", "wok_toss", "hammer")
"""The single-step scenarios of the task benchmark (the issue's five, plus the wok_toss and hammer tasks)."""


EPISODE_FILE = "episode.json"
"""The episode's document in its run folder (`zerodex run` and `zerodex bench tasks` write it)."""


def run_sim_episode(
    settings: dict[str, Any],
    run_dir: str | Path,
    resume: bool = False,
    progress: Callable[[str, str], None] | None = None,
) -> dict[str, Any]:
    """One episode for `settings` (keys: scenario, seed, and optionally instruction, vlm, views,
    grounding, grasp_method, profile, model, base_url, video) in `run_dir`; the episode document
    (the pipeline's report, the simulator's evaluation, `success`, `failure_key`, timings)."""
    from zerodex.execution import PipelineSettings, run_single_step
    from zerodex.execution.pipeline import POWER_HOLD_SCALE
    from zerodex.sim.env import SimEnv
    from zerodex.vlm.calllog import CallLog

    run_dir = Path(run_dir)
    t0 = time.perf_counter()
    video_dir = run_dir / "video" if settings.get("video", False) else None
    env = SimEnv(settings["scenario"], int(settings["seed"]), views=settings.get("views"), record_video=video_dir)
    build_s = time.perf_counter() - t0
    backend = _backend(settings, env, CallLog(run_dir / "vlm_calls.jsonl"))
    simulated = backend.name == "sim"
    label = f"{SIM_LABEL} ({backend.model})" if simulated else f"{backend.name} {backend.model}"
    pipeline = PipelineSettings(grasp_method=settings.get("grasp_method", "auto"), seed=int(settings["seed"]),
                                grounding_method=settings.get("grounding", "ours"),
                                recover_after_failure=bool(settings.get("recover", True)),
                                power_hold_scale=float(settings.get("hold_scale", POWER_HOLD_SCALE)),
                                region_points=settings.get("region_points", "vertices"))
    recorded = _recorded_evaluation(run_dir) if resume else None
    try:
        report = run_single_step(env, backend, run_dir, settings.get("instruction"), pipeline, resume=resume, progress=progress)
        # a run resumed after its execution executed nothing now: the fresh scene says nothing of it,
        # the simulator's verdict recorded when it ran does
        reused = "execution" in report.resumed and recorded is not None
        evaluation = recorded if reused else env.evaluate()
    finally:
        env.close()
    success = bool(evaluation.get("success")) and report.completed
    if report.failure is not None:
        failure_key = report.failure.code
    else:
        failure_key = None if success else "condition_not_met"
    doc = report.to_json()
    doc.update({
        "scenario": settings["scenario"], "seed": int(settings["seed"]), "vlm": label, "simulated_vlm": simulated,
        "grounding_method": settings.get("grounding", "ours"), "views": settings.get("views"),
        "success": success, "failure_key": failure_key, "evaluation": jsonable(evaluation),
        "evaluation_recorded": reused,
        "build_s": build_s, "wall_s_total": time.perf_counter() - t0,
    })
    execution = report.execution
    if execution is None and report.failure is not None and report.failure.stage == "execution":
        execution = report.failed_value
    if execution is not None:
        doc["artefacts"] = dict(execution.artefacts)
        doc["execution_sim_only"] = jsonable({k: v for k, v in execution.sim_only.items() if k != "pose_history"})
    return doc


def _recorded_evaluation(run_dir: Path) -> dict[str, Any] | None:
    """The simulator's evaluation recorded in the run's episode document, if there is one."""
    import json

    try:
        doc = json.loads((Path(run_dir) / EPISODE_FILE).read_text())
    except (OSError, ValueError):
        return None
    evaluation = doc.get("evaluation") if isinstance(doc, dict) else None
    return evaluation if isinstance(evaluation, dict) and "success" in evaluation else None


def _backend(settings: dict[str, Any], env: Any, call_log: Any) -> Any:
    from zerodex.vlm.factory import make_backend

    if settings.get("vlm", "sim") == "sim":
        import zerodex.sim.sim_vlm  # noqa: F401  (registers the simulated VLM)
    return make_backend(settings.get("vlm", "sim"), model=settings.get("model"), base_url=settings.get("base_url"),
                        call_log=call_log, truth=env.scene, profile=settings.get("profile", "default"),
                        seed=int(settings["seed"]))


def jsonable(value: Any) -> Any:
    """`value` with numpy arrays and scalars turned into lists and Python numbers."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    return value
