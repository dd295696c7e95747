"""`zerodex run --robot real`: the single-step pipeline on the real rig (or dry: nothing is sent).

The environment is a `zerodex.rig.RealEnv`: the rig's cameras (each camera's source from --sources
or rig.json), the known objects' poses estimated on every capture (--objects, ArUco markers or a
pose service), the robot base from `zerodex rig register`'s robot.json, and the drivers (xArm and
Inspire hand, or with --dry-run the recording stand-ins on a simulated clock). There is no
simulator to judge success: the run prints the pipeline's stages and the execution report, and
writes episode.json (and in a dry run commands.jsonl, what would have been sent).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


from zerodex.cli.common import console, err_console, json_safe
from zerodex.errors import ZeroDexError

COMMANDS_FILE = "commands.jsonl"


def check_real_settings(settings: dict[str, Any]) -> None:
    """One line for what a real run lacks or gets wrong, before anything is opened."""
    from zerodex.cli.robot import check_driver_options

    if settings["vlm"] not in ("gemini", "openai"):
        raise ZeroDexError(f"--vlm {settings['vlm']!r}: a real rig needs a real VLM (gemini or openai); the simulated VLM "
                           "answers from a simulated scene")
    for key, option in (("rig", "--rig"), ("objects", "--objects"), ("robot_base", "--robot-base")):
        if not settings.get(key):
            raise ZeroDexError(f"--robot real needs {option} ({_NEEDS[key]})")
    if not (settings.get("instruction") or "").strip():
        raise ZeroDexError("--robot real needs --instruction (the task in words)")
    if settings["grounding"] not in ("ours", "rgbd_stereo"):
        raise ZeroDexError(f"--grounding {settings['grounding']!r}: choose ours or rgbd_stereo")
    if settings["grasp_method"] not in ("template", "optimize", "auto"):
        raise ZeroDexError(f"--grasp-method {settings['grasp_method']!r}: choose template, optimize or auto")
    d = settings["driver"]
    check_driver_options(d["dry_run"], d["robot_ip"], d["hand_ip"], d["hand_port"], "run")


_NEEDS = {"rig": "the calibrated rig.json of `zerodex rig calibrate`",
          "objects": "a folder with objects/objects.json, a marker per movable object",
          "robot_base": "robot.json of `zerodex rig register`"}


def run_real(settings: dict[str, Any], run_dir: Path, resume: bool = False, show: bool = True) -> dict[str, Any]:
    """One episode of the pipeline on the real rig for `settings` (as `zerodex run` records them)."""
    import numpy as np

    from zerodex.atomic import write_text_atomic
    from zerodex.cli.backends import make_backend
    from zerodex.cli.capture import load_objects, make_estimator
    from zerodex.cli.robot import DriverOptions, make_driver, safety_limits
    from zerodex.execution import PipelineSettings, run_single_step
    from zerodex.execution.pipeline import POWER_HOLD_SCALE
    from zerodex.geometry.rig_io import load_rig
    from zerodex.rig.real_env import RealEnv
    from zerodex.rig.sources import load_sources
    from zerodex.robot import HOME_QPOS_ARM
    from zerodex.vlm.calllog import CallLog

    d = settings["driver"]
    rig = load_rig(settings["rig"])
    sources = load_sources(rig, settings.get("sources"), None if settings.get("sources") else settings["rig"])
    catalog = load_objects(Path(settings["objects"]))
    estimator = make_estimator(settings.get("estimator") or "aruco")
    T_world_base = load_robot_base(Path(settings["robot_base"]))
    limits = safety_limits(d["max_joint_speed"], d.get("workspace"))

    opts = DriverOptions(d["dry_run"], d["robot_ip"], d["hand_ip"], d["hand_port"], d["hand_baud"], d["rate_hz"],
                         d["collision_sensitivity"], d["yes"])
    driver = make_driver(opts, limits, np.asarray(HOME_QPOS_ARM), None)  # a dry run records to commands.jsonl
    env = RealEnv(rig, sources, driver, estimator, catalog, settings["instruction"], T_world_base=T_world_base,
                  slow_to_cap=d["slow_to_cap"])
    backend = make_backend(settings["vlm"], model=settings.get("model"), base_url=settings.get("base_url"),
                           call_log=CallLog(run_dir / "vlm_calls.jsonl"))
    pipeline = PipelineSettings(grasp_method=settings["grasp_method"], grounding_method=settings["grounding"],
                                seed=int(settings["seed"]), recover_after_failure=bool(settings.get("recover", True)),
                                power_hold_scale=float(settings.get("hold_scale", POWER_HOLD_SCALE)))
    progress, stop_progress = live_progress(show, spinner_in_execution=d["dry_run"])
    if show:
        err_console.print(f"real rig: {len(rig)} camera(s), {len(catalog)} known object(s), "
                          + ("dry run (nothing is sent)" if d["dry_run"] else f"xArm {d['robot_ip']}"))
    try:
        if not d["dry_run"]:
            driver.connect()
        report = run_single_step(env, backend, run_dir, settings["instruction"], pipeline, resume=resume, progress=progress)
    finally:
        stop_progress()
        if not d["dry_run"]:
            driver.close()
    doc = report.to_json()
    execution = report.execution
    if execution is None and report.failure is not None and report.failure.stage == "execution":
        execution = report.failed_value
    doc.update({"robot": "real", "dry_run": d["dry_run"], "rig": str(settings["rig"]),
                "vlm": f"{backend.name} {backend.model}", "simulated_vlm": False,
                "grounding_method": settings["grounding"], "success": None,
                "known_objects": [o.name for o in env.last_estimate.objects] if env.last_estimate else [],
                "objects_missing": list(env.last_estimate.missing) if env.last_estimate else [],
                "slowed_by": env.last_slowed_by})
    if execution is not None:
        doc["execution"] = json_safe({
            "completed": execution.completed, "reason": execution.reason, "failed_span": execution.failed_span,
            "failed_at_s": execution.failed_at_s, "detail": execution.detail, "duration_s": execution.duration_s,
            "max_tracking_error_rad": execution.max_tracking_error_rad, "hand_stalled": execution.hand_stalled,
            "hand_fully_closed": execution.hand_fully_closed})
    if (run_dir / "motion_plan.json").is_file():
        doc["motion_plan"] = str(run_dir / "motion_plan.json")
    if driver.log is not None:
        write_text_atomic(run_dir / COMMANDS_FILE, "".join(json.dumps(e) + "\n" for e in driver.log.events))
        doc["commands"] = {"file": str(run_dir / COMMANDS_FILE), "servo_targets": driver.log.count("arm", "servo"),
                           "hand_commands": driver.log.count("hand", "angle_set")}
    return json_safe(doc)


def load_robot_base(path: Path):
    """T_world_base (4, 4) from `zerodex rig register`'s robot.json."""
    import numpy as np

    from zerodex.geometry.se3 import rigid_transform

    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ZeroDexError(f"--robot-base {path}: cannot read: {exc.strerror or exc}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ZeroDexError(f"--robot-base {path}: not a JSON file: {exc}") from None
    if not isinstance(doc, dict) or "T_world_base" not in doc:
        raise ZeroDexError(f"--robot-base {path}: no T_world_base (write it with `zerodex rig register`)")
    try:
        return rigid_transform(np.asarray(doc["T_world_base"], dtype=np.float64), f"{path}: T_world_base")
    except (TypeError, ValueError) as exc:
        raise ZeroDexError(f"--robot-base {path}: T_world_base is not a 4x4 matrix of numbers ({exc})") from None


def live_progress(show: bool, spinner_in_execution: bool = True):
    """(progress(stage, state), stop()): stages shown on stderr as they start and end. No spinner
    while a real robot executes (the confirmation prompt is asked then)."""
    status: dict[str, Any] = {"s": None}

    def stop() -> None:
        if status["s"] is not None:
            status["s"].stop()
            status["s"] = None

    def progress(stage: str, state: str) -> None:
        if not show:
            return
        stop()
        if state == "start":
            if stage == "execution" and not spinner_in_execution:
                err_console.print("execution: the robot moves after your confirmation ...")
                return
            status["s"] = err_console.status(f"{stage} ...")
            status["s"].start()
            return
        mark = {"done": "[green]done[/]", "resumed": "[cyan]resumed[/]", "failed": "[red]failed[/]"}[state]
        err_console.print(f"{stage}: {mark}")

    return progress, stop


def print_real(doc: dict[str, Any]) -> None:
    """The stages, the failure if any, and the execution report, for a person."""
    title = f"zerodex run --robot real{' --dry-run' if doc['dry_run'] else ''}: {doc['instruction']!r} ({doc['vlm']})"
    from zerodex.cli.run import stage_table

    console.print(stage_table(doc, title))
    failure = doc.get("failure")
    if failure:
        console.print(f"failure at {failure['stage']}: {failure['reason']}: {failure['detail']}", markup=False)
    ex = doc.get("execution")
    if ex is not None:
        verb = "would run" if doc["dry_run"] else "ran"
        line = (f"execution: {verb} {ex['duration_s']:.2f} s of motion" + (f" (slowed {doc['slowed_by']:.2f}x to the caps)" if doc["slowed_by"] > 1 else "")
                + (", completed" if ex["completed"] else f", stopped: {ex['reason']} ({ex['detail']})"))
        if doc.get("commands"):
            line += f"; {doc['commands']['servo_targets']} servo targets and {doc['commands']['hand_commands']} hand commands recorded"
        console.print(line, markup=False)
    if doc.get("motion_plan"):
        console.print(f"motion plan: {doc['motion_plan']} (zerodex robot replay {doc['motion_plan']} --dry-run)", markup=False)
    console.print("no simulator judges a real run: look at capture_after/ to see what happened", markup=False)
