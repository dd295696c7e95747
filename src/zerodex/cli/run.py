"""`zerodex run`: one task from the instruction to the executed plan, on a simulated scenario.

Stages (capture, grounding, trajectory, grasps, motion, execution, observation) are shown live,
each one's value is written under the run directory as it completes (`stages/`), and
`--resume RUN` continues a run from its last completed stage. In simulation the scenario's
success conditions are evaluated at the end from the simulator (`episode.json`).
`--robot real` runs the same pipeline on the real rig instead (`zerodex.cli.run_real`): its
cameras, pose estimator and drivers, or with --dry-run recording stand-ins that send nothing.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import typer
from rich.markup import escape
from rich.table import Table

from zerodex.bench.episode import EPISODE_FILE
from zerodex.cli.common import console, err_console, print_json, run_dir_option
from zerodex.errors import ZeroDexError

RUN_SETTINGS_FILE = "run_settings.json"
#: `--hold-scale`'s default: `zerodex.execution.pipeline.POWER_HOLD_SCALE` (a test holds them equal;
#: not imported here, so that the command line starts without loading the pipeline).
HOLD_SCALE_DEFAULT = 4.0 / 3.0


def run(
    scenario: str | None = typer.Option(None, "--scenario", help="Simulated scenario (zerodex sim list; default: the embedded default scene)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Scene seed (and the simulated VLM's noise seed)."),
    instruction: str | None = typer.Option(None, "--instruction", help="Task in words (default: the scenario's)."),
    vlm: str = typer.Option("sim", "--vlm", help="sim, gemini or openai."),
    views: int | None = typer.Option(None, "--views", min=2, max=6, help="Cameras of the rig (default 5)."),
    grounding: str = typer.Option("ours", "--grounding", help="ours (multi-view, mesh-aware), rgbd_stereo (the single-view RGB-D baseline, StereoSGBM depth) or rgbd_exact (the same with the renderer's exact depth)."),
    grasp_method: str = typer.Option("auto", "--grasp-method", help="template, optimize or auto."),
    profile: str = typer.Option("default", "--profile", help="sim: the simulated VLM's noise profile."),
    model: str | None = typer.Option(None, "--model", help="Model name for gemini/openai."),
    base_url: str | None = typer.Option(None, "--base-url", help="Server URL for openai or gemini."),
    out: str | None = typer.Option(None, "--out", help="Run directory (default runs/run-<scenario>-<seed>)."),
    resume: Path | None = typer.Option(None, "--resume", help="A run directory to continue from its last completed stage."),
    video: bool = typer.Option(True, "--video/--no-video", help="Record the execution as an MP4 with a contact sheet of key frames."),
    recover: bool = typer.Option(True, "--recover/--no-recover", help="After an execution that stops part-way (a lost grasp, a "
                                 "collision, a tracking error, a timeout; never after a stop or a driver fault): open the hand, "
                                 "lift it and go home."),
    hold_scale: float = typer.Option(HOLD_SCALE_DEFAULT, "--hold-scale", min=1.0, max=2.0,
                                     help="How firmly a power grasp (a wrap) is held: its squeeze margin times this "
                                     "(4/3: each finger presses with its drive's torque limit; 1: at the validated squeeze)."),
    perturb: bool = typer.Option(False, "--perturb", help="Long tasks: a seeded person moves, adds or removes objects between steps."),
    force: bool = typer.Option(False, "--force", help="Write into a non-empty --out another command wrote (deletes nothing in it)."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object (episode.json) instead of tables."),
    robot: str = typer.Option("sim", "--robot", help="sim (a simulated scenario) or real (the rig of --rig, its cameras and drivers)."),
    rig: Path | None = typer.Option(None, "--rig", help="real: the calibrated rig.json (with a 'source' per camera unless --sources)."),
    sources: Path | None = typer.Option(None, "--sources", help="real: TOML file naming each camera's source."),
    objects: Path | None = typer.Option(None, "--objects", help="real: folder with objects/objects.json (a marker per movable object)."),
    estimator: str = typer.Option("aruco", "--estimator", help="real: pose estimator, aruco or a pose service's URL."),
    robot_base: Path | None = typer.Option(None, "--robot-base", help="real: robot.json of `zerodex rig register` (T_world_base)."),
    dry_run: bool = typer.Option(False, "--dry-run", help="real: send nothing; record what would be sent (commands.jsonl)."),
    robot_ip: str | None = typer.Option(None, "--robot-ip", help="real: the xArm controller's IP address."),
    hand_ip: str | None = typer.Option(None, "--hand-ip", help="real: the hand over Modbus TCP, HOST or HOST:PORT (port 6000 by default)."),
    hand_port: str | None = typer.Option(None, "--hand-port", help="real: the hand over Modbus RTU, a serial device (/dev/ttyUSB0) or pyserial URL."),
    hand_baud: int = typer.Option(115200, "--hand-baud", help="real: baud rate of --hand-port."),
    rate_hz: float = typer.Option(100.0, "--rate-hz", help="real: servo stream rate (Hz, at most 250)."),
    speed_cap: float = typer.Option(1.0, "--max-joint-speed", help="real: cap on every joint's speed (rad/s, at most pi)."),
    slow_to_cap: bool = typer.Option(False, "--slow-to-cap", help="real: stretch a plan too fast for the cap in time until it fits."),
    workspace: str | None = typer.Option(None, "--workspace", help="real: workspace box in the base frame, metres: xmin,ymin,zmin,xmax,ymax,zmax."),
    collision_sensitivity: int = typer.Option(3, "--collision-sensitivity", help="real: xArm collision sensitivity 0-5."),
    yes: bool = typer.Option(False, "--yes", help="real: answer the confirmation before the first motion with yes."),
) -> None:
    """Run one task end to end in simulation: ground the instruction with the VLM, build the object
    trajectory, generate and select grasps, plan the arm, execute it in physics, judge success.
    A scenario with steps (organize_objects, cooking, clear_and_sweep) runs as a long task through
    the closed loop, its decisions shown live (docs/long-horizon.md)."""
    from zerodex.atomic import write_json_atomic
    from zerodex.run_folder import RunFolder

    if robot not in ("sim", "real"):
        raise ZeroDexError(f"--robot {robot!r}: choose sim or real")
    real = robot == "real" if resume is None else _read_settings(resume).get("robot") == "real"
    if real:
        driver = {"dry_run": dry_run, "robot_ip": robot_ip, "hand_ip": hand_ip, "hand_port": hand_port, "hand_baud": hand_baud,
                  "rate_hz": rate_hz, "max_joint_speed": speed_cap, "slow_to_cap": slow_to_cap, "workspace": workspace,
                  "collision_sensitivity": collision_sensitivity, "yes": yes}
        settings = {"robot": "real", "scenario": None, "seed": seed, "instruction": instruction, "vlm": vlm, "grounding": grounding,
                    "grasp_method": grasp_method, "model": model, "base_url": base_url, "recover": recover,
                    "hold_scale": hold_scale, "rig": None if rig is None else str(rig), "sources": None if sources is None else str(sources),
                    "objects": None if objects is None else str(objects), "estimator": estimator,
                    "robot_base": None if robot_base is None else str(robot_base), "driver": driver}
        _run_real(settings, out, resume, force, json_out)
        return
    if resume is not None:
        settings = _read_settings(resume)
        run_dir = resume
        folder = RunFolder.resume(resume, "run")
    else:
        if scenario is None:
            from zerodex.sim.scenarios import DEFAULT_SCENARIO

            scenario = DEFAULT_SCENARIO
        settings = {"scenario": scenario, "seed": seed, "instruction": instruction, "vlm": vlm, "views": views,
                    "grounding": grounding, "grasp_method": grasp_method, "profile": profile, "model": model,
                    "base_url": base_url, "video": video, "recover": recover, "hold_scale": hold_scale}
        _check_settings(settings)
        run_dir = run_dir_option(out, Path("runs") / f"run-{scenario}-{seed}")
        if _has_steps(scenario):  # a long task: the closed loop of zerodex.execution.closed_loop
            from zerodex.cli.long_horizon import run_long_horizon_cmd

            with RunFolder.open(run_dir, "run", force=force):
                write_json_atomic(Path(run_dir) / RUN_SETTINGS_FILE, {**settings, "perturb": perturb})
                run_long_horizon_cmd(scenario, seed, Path(run_dir), perturb=perturb, vlm=vlm, views=views or 5,
                                     json_out=json_out, recover=recover, hold_scale=hold_scale)
            return
        folder = RunFolder.open(run_dir, "run", force=force)
    with folder:
        if resume is None:
            write_json_atomic(run_dir / RUN_SETTINGS_FILE, settings)
        doc = run_episode(settings, Path(run_dir), resume=resume is not None, show=not json_out)
        write_json_atomic(Path(run_dir) / EPISODE_FILE, doc)
    if json_out:
        print_json({**doc, "run_dir": str(run_dir)})
        return
    _print_human(doc)
    console.print(str(run_dir), markup=False)


def _run_real(settings: dict[str, Any], out: str | None, resume: Path | None, force: bool, json_out: bool) -> None:
    from zerodex.atomic import write_json_atomic
    from zerodex.cli.run_real import check_real_settings, print_real, run_real
    from zerodex.run_folder import RunFolder

    if resume is not None:
        # the run's settings, with this command line's driver options (a dry run resumed for real needs them)
        settings = {**_read_settings(resume), "driver": settings["driver"]}
        run_dir, folder = resume, RunFolder.resume(resume, "run")
    else:
        run_dir = run_dir_option(out, Path("runs") / f"run-real-{time.strftime('%Y%m%d-%H%M%S')}")
    check_real_settings(settings)
    if resume is None:
        folder = RunFolder.open(run_dir, "run", force=force)
    with folder:
        if resume is None:
            write_json_atomic(Path(run_dir) / RUN_SETTINGS_FILE, {**settings, "driver": {**settings["driver"], "yes": False}})
        doc = run_real(settings, Path(run_dir), resume=resume is not None, show=not json_out)
        write_json_atomic(Path(run_dir) / EPISODE_FILE, doc)
    if json_out:
        print_json({**doc, "run_dir": str(run_dir)})
        return
    print_real(doc)
    console.print(str(run_dir), markup=False)


def run_episode(settings: dict[str, Any], run_dir: Path, resume: bool = False, show: bool = True) -> dict[str, Any]:
    """One episode for `settings` (as `run` records them) in `run_dir`, with the stages shown live."""
    from zerodex.bench.episode import run_sim_episode

    status: dict[str, Any] = {"s": None}

    def progress(stage: str, state: str) -> None:
        if not show:
            return
        if status["s"] is not None:
            status["s"].stop()
            status["s"] = None
        if state == "start":
            status["s"] = err_console.status(f"{stage} ...")
            status["s"].start()
            return
        mark = {"done": "[green]done[/]", "resumed": "[cyan]resumed[/]", "failed": "[red]failed[/]"}[state]
        err_console.print(f"{stage}: {mark}")

    if show:
        err_console.print(f"building scenario {settings['scenario']!r} seed {settings['seed']} ...")
    try:
        return run_sim_episode(settings, run_dir, resume=resume, progress=progress)
    finally:
        if status["s"] is not None:
            status["s"].stop()


def stage_table(doc: dict[str, Any], title: str) -> Table:
    """The stages of an episode document (`EpisodeReport.to_json()`): done, resumed, failed or not reached."""
    from zerodex.execution.stages import STAGES

    table = Table(title=escape(title))
    for col in ("stage", "status", "wall (s)"):
        table.add_column(col)
    failure = doc.get("failure")
    prep = doc.get("preparation")
    if prep:  # a flat object no grasp held: slid to the table's edge, the subtask run again (edge_pinch/)
        first = prep.get("first_failure")
        table.add_row("first attempt", escape(f"failed: {first['code']}" if first else "-"),
                      "-" if not prep.get("first_wall_s") else f"{sum(prep['first_wall_s'].values()):.1f}")
        slid = prep.get("slide") or {}
        past = slid.get("past_edge_m")
        table.add_row("slide to the edge", escape(("done" if slid.get("done") else "not there") +
                                                  ("" if past is None else f", {100 * past:.1f} cm past it")),
                      "-" if prep.get("slide_wall_s") is None else f"{prep['slide_wall_s']:.1f}")
    for stage in STAGES:
        if stage in doc["stages_done"]:
            state = "resumed" if stage in doc["resumed"] else "done"
        elif failure and failure["stage"] == stage:
            state = f"failed: {failure['code']}"
        else:
            state = "-"
        wall = doc["wall_s"].get(stage)
        table.add_row(stage, escape(state), "-" if wall is None else f"{wall:.1f}")
    return table


def _print_human(doc: dict[str, Any]) -> None:
    console.print(stage_table(doc, f"zerodex run: {doc['scenario']} seed {doc['seed']} ({doc['vlm']})"))
    failure = doc.get("failure")
    if failure:
        console.print(f"failure at {failure['stage']}: {failure['code']}: {failure['detail']}", markup=False)
    verdict = "SUCCESS" if doc["success"] else "not achieved"
    conditions = "; ".join(f"{c.get('description', c.get('kind'))}: {'yes' if c.get('satisfied') else 'no'}"
                           for c in doc["evaluation"].get("conditions", []))
    recorded = " (nothing executed now: the verdict recorded when it ran)" if doc.get("evaluation_recorded") else ""
    console.print(f"task {verdict}{recorded} ({conditions}) [{doc['vlm']}], {doc['wall_s_total']:.0f} s", markup=False)
    if doc.get("artefacts"):
        console.print("video: " + ", ".join(f"{k} {v}" for k, v in doc["artefacts"].items()), markup=False)


def _has_steps(scenario: str) -> bool:
    from zerodex.sim.scenarios import get_scenario

    return bool(get_scenario(scenario).spec.steps)


def _check_settings(settings: dict[str, Any]) -> None:
    from zerodex.execution.pipeline import GROUNDING_METHODS
    from zerodex.sim.scenarios import get_scenario

    get_scenario(settings["scenario"])
    if settings["vlm"] not in ("sim", "gemini", "openai"):
        raise ZeroDexError(f"--vlm {settings['vlm']!r}: choose sim, gemini or openai")
    if settings["grounding"] not in GROUNDING_METHODS:
        raise ZeroDexError(f"--grounding {settings['grounding']!r}: choose {', '.join(GROUNDING_METHODS)}")
    if settings["grasp_method"] not in ("template", "optimize", "auto"):
        raise ZeroDexError(f"--grasp-method {settings['grasp_method']!r}: choose template, optimize or auto")
    if settings["instruction"] is not None and not settings["instruction"].strip():
        raise ZeroDexError("--instruction: empty; say the task in words or leave it out")


def _read_settings(run_dir: Path) -> dict[str, Any]:
    path = Path(run_dir) / RUN_SETTINGS_FILE
    try:
        settings = json.loads(path.read_text())
    except FileNotFoundError:
        raise ZeroDexError(f"--resume {run_dir}: no {RUN_SETTINGS_FILE}; name a folder `zerodex run` wrote") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise ZeroDexError(f"{path}: cannot read the run's settings ({exc})") from None
    if not isinstance(settings, dict) or "scenario" not in settings or "seed" not in settings:
        raise ZeroDexError(f"{path}: not a run settings file (needs scenario and seed)")
    return settings
