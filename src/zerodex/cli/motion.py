"""`zerodex motion plan`: plan a scenario's pick-and-place for the xArm7 + Inspire and picture it.
`zerodex motion slide`: press an object's top with the fingertips and drag it along the table, in
physics (`motion.press_slide`).

The planner sees only the scene's known objects (meshes and poses, the table as its slab); the
simulator is used to draw the scene and, afterwards, to replay the plan kinematically for the
contact sheet of key frames (no physics).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import typer

from zerodex.cli.common import console, err_console, fail, print_json, run_dir_option

app = typer.Typer(help="Arm-hand motion: plan a scenario's pick-and-place and picture it; slide a flat object.",
                  no_args_is_help=True)

PLAN_FILE = "plan.json"
REPLAY_FILE = "replay.mp4"
REPLAY_GIF_FILE = "replay.gif"
REPLAY_FPS = 10
CONTACT_SHEET_FILE = "contact_sheet.png"
#: Cameras of the default rig that show the arm best in the contact sheet.
SHEET_CAMERAS = ("front_left", "left")


@app.command("plan")
def plan_cmd(
    scenario: str = typer.Option(..., "--scenario", help="Scenario name (see `zerodex sim list`)."),
    seed: int = typer.Option(0, "--seed", help="Scene seed."),
    out: str | None = typer.Option(None, "--out", help="Run directory (default runs/motion-<scenario>-<seed>)."),
    force: bool = typer.Option(False, "--force", help="Write into a non-empty folder another command wrote."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
    video: bool = typer.Option(False, "--video", help="Also write replay.mp4: the plan replayed kinematically at 10 frames/s."),
    gif: bool = typer.Option(False, "--gif", help="Also write replay.gif (half size, 10 frames/s)."),
    grasp: str | None = typer.Option(None, "--grasp", help="grasps.json of `zerodex grasp generate` for this object "
                                                            "(default: stand-in grasps from above)."),
) -> None:
    """Plan picking the scenario's target (or tool) and placing it above its destination, with the
    grasps of a grasps.json or stand-in grasps from above; write plan.json and a contact sheet of
    key frames (and a replay)."""
    from zerodex.atomic import write_json_atomic
    from zerodex.capture import save_png
    from zerodex.bench.motion_problems import scenario_problem
    from zerodex.errors import ZeroDexError
    from zerodex.motion import build_planning_model, select_grasp
    from zerodex.run_folder import RunFolder
    from zerodex.sim.scenarios import list_scenarios
    from zerodex.sim.scene import make_scene

    if scenario not in list_scenarios():
        fail(f"unknown scenario {scenario!r}; known: {', '.join(list_scenarios())}")
    folder = run_dir_option(out, Path("runs") / f"motion-{scenario}-{seed}")
    t0 = time.perf_counter()
    try:
        scene = make_scene(scenario, seed, n_cameras=3)
        problem = scenario_problem(scenario, seed, scene=scene)
        candidates = problem.candidates if grasp is None else candidates_from_grasps_json(Path(grasp), problem.object_name)
        model = build_planning_model(problem.known, problem.T_world_base)
        selection = select_grasp(candidates, model, problem.object_name, problem.T_world_obj_traj, problem.dt_s)
    except ZeroDexError as exc:
        fail(str(exc))
    summary = {
        "scenario": scenario,
        "seed": seed,
        "object": problem.object_name,
        "destination": problem.destination,
        "feasible": selection.feasible,
        "grasp": selection.grasp.label if selection.grasp else None,
        "candidates": len(candidates),
        "grasps_from": str(grasp) if grasp else "stand-in (top-down)",
        "rejected": [{"grasp": g.label, **why.to_json()} for g, why in selection.rejected],
        "select_ms": selection.select_ms,
        "wall_s": None,
    }
    with RunFolder.open(folder, "motion plan", force=force):
        if selection.plan is not None:
            plan = selection.plan
            summary["duration_s"] = plan.duration_s
            summary["segments"] = [
                {"kind": s.kind, "planner": s.planner, "duration_s": s.duration_s, "samples": len(s.t_s)} for s in plan.segments
            ]
            summary["checks"] = plan.checks
            write_json_atomic(folder / PLAN_FILE, {"summary": summary, "plan": plan.to_json()})
            sheet = _contact_sheet(scene, plan, f"{scenario} seed {seed}: {problem.object_name} with {plan.grasp.label}")
            save_png(folder / CONTACT_SHEET_FILE, sheet)
            if video or gif:
                _write_replay(scene, plan, problem.T_world_obj_traj[0], folder / REPLAY_FILE if video else None,
                              folder / REPLAY_GIF_FILE if gif else None)
        else:
            write_json_atomic(folder / PLAN_FILE, {"summary": summary, "plan": None})
    summary["wall_s"] = time.perf_counter() - t0
    summary["run_dir"] = str(folder)
    if json_out:
        print_json(summary)
        return
    _print_human(summary)
    console.print(str(folder))


SLIDE_FILE = "slide.json"


@app.command("slide")
def slide_cmd(
    scenario: str = typer.Option("throw_away_trash", "--scenario", help="Scenario name (see `zerodex sim list`)."),
    seed: int = typer.Option(1, "--seed", help="Scene seed (throw_away_trash seed 1: a snack wrapper)."),
    obj: str | None = typer.Option(None, "--object", help="Known object to slide (default: the scenario's target)."),
    direction: str = typer.Option("0,-1", "--direction", help="Horizontal world direction x,y of the drag "
                                                              "(default 0,-1: towards the table edge on the robot's right)."),
    distance: float = typer.Option(0.12, "--distance", min=0.01, max=0.5, help="How far to drag it (m)."),
    fingers: str = typer.Option("1,0", "--fingers", help="Horizontal world direction x,y the fingers point "
                                                         "(default 1,0: away from the robot)."),
    out: str | None = typer.Option(None, "--out", help="Run directory (default runs/slide-<scenario>-<seed>)."),
    force: bool = typer.Option(False, "--force", help="Write into a non-empty folder another command wrote."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
    video: bool = typer.Option(False, "--video", help="Also record the execution's MP4 and key frames."),
    to_edge: bool = typer.Option(False, "--to-edge", help="Drag it to a long edge of the table instead, 3 cm over it: "
                                                          "the shortest drag the arm can plan (--direction and "
                                                          "--distance unused)."),
    near_arm: bool = typer.Option(False, "--near-arm", help="With --to-edge: the drags that end nearest the arm's "
                                                            "base first (where a pinch of the overhang is in reach)."),
) -> None:
    """Press the object's top with three fingertips and drag it along the table in physics: plan
    the press, the drag, the release and the way back, execute it in the simulator and report how
    far the object came (simulator truth). Writes slide.json."""
    from zerodex.atomic import write_json_atomic
    from zerodex.errors import ZeroDexError
    from zerodex.execution.slide import past_edge_m, slide_object, slide_to_edge
    from zerodex.known_objects import KnownObject
    from zerodex.run_folder import RunFolder
    from zerodex.sim.env import SimEnv
    from zerodex.sim.scenarios import list_scenarios

    if scenario not in list_scenarios():
        fail(f"unknown scenario {scenario!r}; known: {', '.join(list_scenarios())}")
    d_world, f_world = _xy(direction, "--direction"), _xy(fingers, "--fingers")
    folder = run_dir_option(out, Path("runs") / f"slide-{scenario}-{seed}")
    t0 = time.perf_counter()
    with RunFolder.open(folder, "motion slide", force=force):
        env = SimEnv(scenario, seed, views=1, record_video=folder / "video" if video else None)
        try:
            roles = env.scene.roles
            name = obj or next(iter(roles.get("target", ()) or roles.get("tool", ())), None)
            T0 = env.scene.world.T_world_obj(name).copy() if name in env.scene.world.objects else None
            if to_edge:
                result = slide_to_edge(env, name, f_world, seed=seed, near_arm=near_arm)
            else:
                result = slide_object(env, name, d_world, distance, f_world, seed=seed)
            summary = {"scenario": scenario, "seed": seed, "to_edge": to_edge, "near_arm": near_arm, **result.to_json(),
                       "drags_executed": len(result.executed)}
            if T0 is not None:  # what happened to it, from the simulator (a real robot has only its estimate)
                T1 = env.scene.world.T_world_obj(name)
                moved = T1[:3, 3] - T0[:3, 3]
                sim: dict = {"moved_m": [float(v) for v in moved]}
                if not to_edge:
                    u = np.array([*d_world, 0.0]) / np.linalg.norm(d_world)
                    sim.update(along_m=float(moved @ u), across_m=float(np.linalg.norm(moved - (moved @ u) * u)))
                elif result.edge_y_m is not None:
                    est = next(k for k in env.known_objects() if k.name == name)  # its mesh is exact, its pose not
                    side = result.executed[-1].direction[1] if result.executed else result.edge_y_m
                    sim["past_edge_m"] = past_edge_m(KnownObject(name, est.category, est.mesh_obj, T1), result.edge_y_m, side)
                    sim["on_table"] = bool(T1[2, 3] > T0[2, 3] - 0.01)
                summary["sim_only"] = sim
        except ZeroDexError as exc:
            fail(str(exc))
        finally:
            env.close()
        summary["wall_s"] = time.perf_counter() - t0
        write_json_atomic(folder / SLIDE_FILE, summary)
    summary["run_dir"] = str(folder)
    if json_out:
        print_json(summary)
        return
    for a in summary["attempts"]:
        ex = a["execution"]
        what = f"refused: {a['refused']}" if ex is None else ("completed" if ex["completed"] else f"{ex['reason']}: {ex['detail']}")
        if "recovery" in a:
            what += "; back home" if a["recovery"]["done"] else f"; not back home ({a['recovery']['detail']})"
        console.print(f"drag {a['distance_m'] * 100:.1f} cm towards ({a['direction'][0]:.2f}, {a['direction'][1]:.2f}): {what}",
                      markup=False)
    sim = summary.get("sim_only", {})
    if to_edge:
        est = summary["past_edge_m"]
        console.print(f"{summary['object']}: {'at' if summary['done'] else 'not at'} the edge; estimated "
                      f"{'-' if est is None else f'{est * 100:.1f} cm'} past it, "
                      f"{sim.get('past_edge_m', float('nan')) * 100:.1f} cm in the simulator", markup=False)
    elif "along_m" in sim:
        console.print(f"{summary['object']} dragged {sim['along_m'] * 100:.1f} of {distance * 100:.1f} cm "
                      f"({sim['across_m'] * 1000:.0f} mm off the line; simulator truth)", markup=False)
    console.print(str(folder))


def _xy(text: str, option: str) -> tuple[float, float]:
    """A horizontal direction "x,y" from an option, or a user error naming it."""
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        fail(f"{option} must be two numbers x,y, got {text!r}")
    if not (np.isfinite(x) and np.isfinite(y)) or x * x + y * y < 1e-12:
        fail(f"{option} must be a non-zero direction x,y, got {text!r}")
    return x, y


def _print_human(summary: dict) -> None:
    from rich.table import Table

    if summary["feasible"]:
        table = Table(title=f"motion plan: {summary['scenario']} seed {summary['seed']}")
        for col in ("segment", "planner", "duration (s)", "samples"):
            table.add_column(col)
        for s in summary["segments"]:
            table.add_row(s["kind"], s["planner"], f"{s['duration_s']:.2f}", str(s["samples"]))
        console.print(table)
    for r in summary["rejected"]:
        err_console.print(f"rejected {r['grasp']}: {r['segment']} {r['reason']} at waypoint {r['waypoint']}", markup=False)
    verdict = f"feasible with {summary['grasp']}" if summary["feasible"] else "no feasible grasp"
    console.print(
        f"{summary['object']} -> {summary['destination']}: {verdict} "
        f"({len(summary['rejected'])} of {summary['candidates']} candidates rejected, {summary['select_ms']:.0f} ms)",
        markup=False,
    )


def _contact_sheet(scene, plan, title: str) -> np.ndarray:
    """Key frames of the plan replayed kinematically in the scene: start, pregrasp, grasp,
    mid-carry, release, after the retreat; the carried object follows the palm."""
    from zerodex.contact_sheet import contact_sheet

    robot = scene.robot
    obj = plan.object_name
    T_obj_palm = plan.grasp.T_obj_palm
    T_obj_start = scene.world.T_world_obj(obj)
    carry = plan.segment("carry")
    frames = [
        ("start", plan.segments[0], 0, False),
        ("pregrasp", plan.segment("approach"), 0, False),
        ("grasp", plan.segment("close"), -1, True),
        ("carry", carry, len(carry.t_s) // 2, True),
        ("release", plan.segment("release"), 0, True),
        ("retreat", plan.segment("retreat"), -1, False),
    ]
    images = {}
    T_obj_placed = None
    for label, seg, k, carried in frames:
        q = seg.q_rad[k]
        hand = np.clip(seg.hand_at(seg.t_s[k])[0], robot.hand_limits[:, 0], robot.hand_limits[:, 1])
        robot.set_configuration(q, hand)
        if carried:
            T_world_obj = robot.T_world_palm() @ np.linalg.inv(T_obj_palm)
            T_obj_placed = T_world_obj
        else:
            T_world_obj = T_obj_start if T_obj_placed is None else T_obj_placed
        scene.world.set_object_pose(obj, T_world_obj)
        views = scene.render(cameras=[c for c in SHEET_CAMERAS if c in scene.rig.names][:1], depth=False, segmentation=False)
        for name, view in views.items():
            images[f"{label} ({name})"] = view.rgb
    return contact_sheet(images, columns=3, title=title)


def candidates_from_grasps_json(path: Path, object_name: str) -> list:
    """The grasps of a `zerodex grasp generate` grasps.json as motion candidates: palm pose in the
    object frame, score, squeeze command closed, pregrasp command open, approach direction (validated ones that held
    first: their score is raised above every other's, keeping their order)."""
    import json

    from zerodex.motion import GraspCandidate, MotionError

    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        fail(f"{path}: cannot read: {exc}")
    if not isinstance(doc, dict) or not isinstance(doc.get("grasps"), list) or not doc["grasps"]:
        fail(f"{path}: no 'grasps' list (written by `zerodex grasp generate`)")
    if doc.get("object") not in (None, object_name):
        fail(f"{path}: grasps for {doc.get('object')!r}, but the scenario moves {object_name!r}")
    entries = doc["grasps"]
    top = max(float(g.get("score", 0.0)) for g in entries)
    bottom = min(float(g.get("score", 0.0)) for g in entries)
    out = []
    for i, g in enumerate(entries):
        try:
            passed = bool((g.get("validation") or {}).get("passed"))
            score = float(g.get("score", 0.0)) + ((top - bottom) + 1.0 if passed else 0.0)
            out.append(GraspCandidate(np.asarray(g["T_obj_palm"], dtype=np.float64), score,
                                      np.asarray(g["q_squeeze_rad"], dtype=np.float64),
                                      np.asarray(g["q_pregrasp_rad"], dtype=np.float64),
                                      label=str(g.get("label") or f"{g.get('method', 'grasp')}_{i}"),
                                      approach_palm=None if g.get("approach_palm") is None
                                      else np.asarray(g["approach_palm"], dtype=np.float64)))
        except (KeyError, TypeError, ValueError, MotionError) as exc:
            fail(f"{path}: grasps[{i}]: {exc}")
    return out


def _write_replay(scene, plan, T_obj_start: np.ndarray, path: Path | None, gif_path: Path | None = None) -> None:
    """Every 1 / REPLAY_FPS s of the plan, replayed kinematically, as an MP4 (imageio-ffmpeg)
    and/or a half-size GIF."""
    import imageio.v2 as imageio

    from zerodex.motion.plan import HOLDING_KINDS

    robot = scene.robot
    obj = plan.object_name
    T_palm_obj = np.linalg.inv(plan.grasp.T_obj_palm)
    camera = [c for c in SHEET_CAMERAS if c in scene.rig.names][:1]
    carrying = HOLDING_KINDS
    T_placed = None
    writer = imageio.get_writer(str(path), fps=REPLAY_FPS, codec="libx264", macro_block_size=8) if path else None
    gif_frames = []
    try:
        for seg in plan.segments:
            times = np.arange(seg.t_s[0], seg.t_s[-1], 1.0 / REPLAY_FPS)
            for t in times:
                k = int(np.clip(np.searchsorted(seg.t_s, t), 0, len(seg.t_s) - 1))
                hand = np.clip(seg.hand_at(seg.t_s[k])[0], robot.hand_limits[:, 0], robot.hand_limits[:, 1])
                robot.set_configuration(seg.q_rad[k], hand)
                if seg.kind in carrying:
                    T_placed = robot.T_world_palm() @ T_palm_obj
                    scene.world.set_object_pose(obj, T_placed)
                else:
                    scene.world.set_object_pose(obj, T_obj_start if T_placed is None else T_placed)
                view = next(iter(scene.render(cameras=camera, depth=False, segmentation=False).values()))
                if writer is not None:
                    writer.append_data(view.rgb)
                if gif_path is not None:
                    gif_frames.append(view.rgb[::2, ::2])
    finally:
        if writer is not None:
            writer.close()
    if gif_path is not None and gif_frames:
        import io

        from PIL import Image

        from zerodex.atomic import write_bytes_atomic

        images = [Image.fromarray(f).convert("P", palette=Image.ADAPTIVE, colors=128) for f in gif_frames]
        buf = io.BytesIO()
        images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / REPLAY_FPS), loop=0)
        write_bytes_atomic(gif_path, buf.getvalue())
