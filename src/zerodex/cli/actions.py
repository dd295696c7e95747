"""`zerodex actions list|show NAME|record NAME --from FILE.npz|--from-sim SCENARIO|record-builtins`:
the Bag of Atomic Actions on the command line (a user adds their own from recorded tool poses).

`record --from-sim` scripts a demonstration in a simulated scene: the scenario's tool as the
settled scene places it, its functional tip and the points it acts on read from the scene (a
demonstration, as a person would stage it; the pipeline never reads them), then the category's
keyframe script of `zerodex.actions.demonstrations`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import typer

from zerodex.cli.common import console, fail, print_json

app = typer.Typer(help="Bag of Atomic Actions: list, show and record tool skills.", no_args_is_help=True)

#: Tool category -> skill category of its scripted demonstration.
SKILL_OF_TOOL = {"kettle": "pour", "broom": "sweep", "hammer": "hammer", "wok": "wok_toss", "pan": "wok_toss"}
#: The built-ins: name -> (scenario whose scene stages the demonstration, seed).
BUILTIN_SOURCES = {"pour": ("pour_kettle", 0), "sweep": ("broom_clean", 0), "hammer": ("hammer", 0), "wok_toss": ("wok_toss", 0)}


def _store(store: str | None):
    from zerodex.actions import ActionStore

    return ActionStore.default(store)


@app.command("list")
def list_cmd(
    store: str | None = typer.Option(None, "--store", help="User store folder (default $ZERODEX_ACTIONS or ./actions), searched before the built-ins."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """List the actions of the store and the built-ins."""
    from rich.table import Table

    from zerodex.actions import BUILTIN_DIR
    from zerodex.errors import ZeroDexError

    st = _store(store)
    try:
        actions = st.actions()
    except ZeroDexError as exc:
        fail(str(exc))
    rows = [{**a.summary(), "builtin": st.where(a.name).parent == BUILTIN_DIR} for a in actions]
    if json_out:
        print_json({"store": [str(f) for f in st.folders], "actions": rows})
        return
    table = Table(title="atomic actions")
    for col in ("name", "category", "tool", "samples", "rate Hz", "duration s", "anchors m", "source"):
        table.add_column(col)
    for r in rows:
        table.add_row(r["name"], r["category"], r["tool_category"], str(r["n_samples"]), f"{r['rate_hz']:g}",
                      f"{r['duration_s']:.2f}", f"{r['anchor_length_m']:.3f}", ("built-in: " if r["builtin"] else "") + r["source"])
    console.print(table)
    console.print(f"{len(rows)} actions in {', '.join(str(f) for f in st.folders)}")


@app.command("show")
def show_cmd(
    name: str = typer.Argument(..., help="Action name."),
    store: str | None = typer.Option(None, "--store", help="User store folder."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Show one action: metadata, anchors, and the tool's peak linear and angular speeds."""
    from zerodex.errors import ZeroDexError

    try:
        action = _store(store).get(name)
    except ZeroDexError as exc:
        fail(str(exc))
    info = {**action.summary(), **peak_speeds(action.poses, action.dt_s), "file": str(_store(store).where(name))}
    if json_out:
        print_json(info)
        return
    for key, value in info.items():
        console.print(f"[bold]{key}[/bold]: {value}")


@app.command("record")
def record_cmd(
    name: str = typer.Argument(..., help="Name of the new action."),
    from_file: str | None = typer.Option(None, "--from", help=".npz with 'poses' (N, 4, 4) tool poses in any fixed frame; optional 'Xs', 'Xe' (3,) in that frame and 'rate_hz'."),
    from_sim: str | None = typer.Option(None, "--from-sim", help="Scenario whose scene stages a scripted demonstration of its tool's skill."),
    seed: int = typer.Option(0, "--seed", help="Scene seed for --from-sim."),
    category: str | None = typer.Option(None, "--category", help="Skill category (required with --from; --from-sim: the tool's skill)."),
    tool_category: str | None = typer.Option(None, "--tool-category", help="Object category of the tool (required with --from)."),
    rate_hz: float | None = typer.Option(None, "--rate-hz", help="Sample rate of the poses (with --from, unless the file has 'rate_hz')."),
    xs: str | None = typer.Option(None, "--xs", help="Start anchor 'x,y,z' in the recording's frame (with --from, unless in the file)."),
    xe: str | None = typer.Option(None, "--xe", help="End anchor 'x,y,z' in the recording's frame."),
    single_anchor: str | None = typer.Option(None, "--single-anchor", help="'start' or 'end': the anchor one scene point takes."),
    stretch: bool = typer.Option(False, "--stretch", help="With two scene points, stretch the part beyond the apply point so that Xe lands on the terminal point (a stroke; default: placed rigidly)."),
    ends_held: bool = typer.Option(False, "--ends-held", help="The skill's effect is its last pose (a pour): a task ends there with the tool held (default: the tool is put back down and released)."),
    description: str = typer.Option("", "--description", help="The motion in words."),
    store: str | None = typer.Option(None, "--store", help="Store folder to write into (default $ZERODEX_ACTIONS or ./actions)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an action of that name in the store."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Record a new action into the store, from a file of tool poses or a scripted sim demonstration."""
    from zerodex.errors import ZeroDexError

    if (from_file is None) == (from_sim is None):
        fail("give exactly one of --from FILE.npz and --from-sim SCENARIO")
    st = _store(store)
    try:
        if from_file is not None:
            action = action_from_file(Path(from_file), name, category, tool_category, rate_hz, xs, xe, single_anchor, description,
                                      stretch=stretch, ends_held=ends_held)
        else:
            if stretch or ends_held:
                fail("--stretch and --ends-held are for --from: a scripted demonstration says itself whether it "
                     "stretches and how it ends")
            action = action_from_sim(from_sim, seed, name, category)
        path = st.add(action, overwrite=overwrite)
    except ZeroDexError as exc:
        fail(str(exc))
    info = {**action.summary(), **peak_speeds(action.poses, action.dt_s), "file": str(path)}
    if json_out:
        print_json(info)
        return
    console.print(f"recorded {action.name} ({action.category}, {action.n_samples} samples, {action.duration_s:.2f} s)")
    console.print(str(path))


@app.command("record-builtins")
def record_builtins_cmd(
    store: str | None = typer.Option(None, "--store", help="Folder to write into (default: the package's built-in folder)."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """(Re)make the four built-ins by their scripted sim demonstrations (BUILTIN_SOURCES)."""
    from zerodex.actions import BUILTIN_DIR, ActionStore
    from zerodex.errors import ZeroDexError

    st = ActionStore(store or BUILTIN_DIR)
    made = []
    try:
        for name, (scenario, seed) in BUILTIN_SOURCES.items():
            action = action_from_sim(scenario, seed, name, name)
            old = st.get(name) if name in st.names() else None
            unchanged = old is not None and same_action(old, action)
            path = st.where(name) if unchanged else st.add(action, overwrite=True)
            made.append({**action.summary(), **peak_speeds(action.poses, action.dt_s), "file": str(path),
                         "written": not unchanged})
    except ZeroDexError as exc:
        fail(str(exc))
    if json_out:
        print_json({"actions": made})
        return
    for m in made:
        console.print(f"{m['name']}: {m['n_samples']} samples, {m['duration_s']:.2f} s, peak {m['peak_speed_m_s']:.2f} m/s, "
                      f"{m['peak_turn_rad_s']:.2f} rad/s, from {m['source']}"
                      + ("" if m["written"] else " (unchanged: not rewritten)"))
    console.print(str(st.folders[0]))


# ------------------------------------------------------------------------------------ helpers
#: Poses and anchors that differ by less than this (m, or unitless for rotations) are the same
#: recording: re-running a script on the settled scene gives differences of up to 0.1 um (the
#: sweep's, measured), far below anything a skill can feel.
SAME_ACTION_TOLERANCE = 1e-6


def same_action(a: Any, b: Any, tol: float = SAME_ACTION_TOLERANCE) -> bool:
    """True when two actions are the same recording up to float noise: same name, category,
    description, tool, source, rate, anchor rule, sample count, and poses, anchors and up within `tol`."""
    fields = ("name", "category", "description", "tool_category", "source", "rate_hz", "single_anchor")
    if any(getattr(a, f) != getattr(b, f) for f in fields) or a.poses.shape != b.poses.shape:
        return False
    return all(np.allclose(getattr(a, f), getattr(b, f), rtol=0.0, atol=tol) for f in ("poses", "Xs", "Xe", "up_tool"))


def peak_speeds(poses: np.ndarray, dt_s: float) -> dict[str, float]:
    """Peak linear speed (m/s) of the tool frame's origin and peak turning rate (rad/s), by finite differences."""
    p = poses[:, :3, 3]
    v = np.linalg.norm(np.diff(p, axis=0), axis=1) / dt_s
    R = poses[:, :3, :3]
    rel = np.einsum("nji,njk->nik", R[:-1], R[1:])
    ang = np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1)) / dt_s
    return {"peak_speed_m_s": round(float(v.max()), 4), "peak_turn_rad_s": round(float(ang.max()), 4)}


def _vec_option(text: str | None, name: str) -> np.ndarray | None:
    if text is None:
        return None
    try:
        v = np.array([float(x) for x in text.split(",")])
    except ValueError:
        fail(f"{name} must be 'x,y,z' numbers, got {text!r}")
    if v.shape != (3,):
        fail(f"{name} must be three numbers 'x,y,z', got {text!r}")
    return v


def action_from_file(path: Path, name: str, category: str | None, tool_category: str | None, rate_hz: float | None,
                     xs: str | None, xe: str | None, single_anchor: str | None, description: str, stretch: bool = False,
                     ends_held: bool = False):
    """An AtomicAction from an .npz of tool poses in any fixed frame (made relative to the first)."""
    from zerodex.actions import ActionError, ActionFileError, AtomicAction, relative_to_start
    from zerodex.geometry.errors import GeometryError
    from zerodex.geometry.se3 import invert, transform_points

    if category is None or tool_category is None:
        fail("--from needs --category and --tool-category")
    try:
        with np.load(path, allow_pickle=False) as data:
            fields = {k: np.array(data[k]) for k in data.files}
    except (OSError, ValueError, EOFError) as exc:
        raise ActionFileError(f"{path}: cannot read: {exc}") from None
    if "poses" not in fields:
        raise ActionFileError(f"{path}: missing field 'poses' (has {', '.join(fields) or 'nothing'})")
    poses = fields["poses"]
    if poses.ndim != 3 or poses.shape[1:] != (4, 4) or poses.shape[0] < 2:
        raise ActionFileError(f"{path}: field 'poses' must have shape (N >= 2, 4, 4), got {poses.shape}")
    rate = rate_hz if rate_hz is not None else (float(fields["rate_hz"]) if "rate_hz" in fields else None)
    if rate is None:
        raise ActionFileError(f"{path}: missing field 'rate_hz' (or give --rate-hz)")
    anchors = {}
    for key, opt in (("Xs", xs), ("Xe", xe)):
        v = _vec_option(opt, f"--{key.lower()}")
        if v is None:
            if key not in fields:
                raise ActionFileError(f"{path}: missing field '{key}' (or give --{key.lower()})")
            v = np.asarray(fields[key], dtype=float).reshape(-1)
            if v.shape != (3,):
                raise ActionFileError(f"{path}: field '{key}' must have shape (3,), got {fields[key].shape}")
        anchors[key] = v
    try:
        T0_inv = invert(poses[0])
    except GeometryError as exc:
        raise ActionFileError(f"{path}: field 'poses'[0]: {exc}") from None
    try:
        return AtomicAction(
            name=name, category=category, description=description, rate_hz=rate,
            poses=relative_to_start(poses), Xs=transform_points(T0_inv, anchors["Xs"]), Xe=transform_points(T0_inv, anchors["Xe"]),
            tool_category=tool_category, source=f"file:{path.name}", up_tool=T0_inv[:3, :3] @ np.array([0.0, 0.0, 1.0]),
            single_anchor=single_anchor, stretch=stretch, ends_held=ends_held,
        )
    except ActionError as exc:
        raise ActionFileError(f"{path}: {exc}") from None


def action_from_sim(scenario: str, seed: int, name: str, category: str | None = None):
    """A scripted demonstration staged in `scenario`'s settled scene (seed), by the tool's skill."""
    from zerodex.actions import hammer_demo, pour_demo, sweep_demo, wok_toss_demo
    from zerodex.sim.scenarios import list_scenarios
    from zerodex.sim.scene import make_scene

    if scenario not in list_scenarios():
        if scenario in LIBRARY_STAGES:
            return _library_demo(scenario, name)
        fail(f"unknown scenario {scenario!r}; known: {', '.join(list_scenarios())}")
    scene = make_scene(scenario, seed, n_cameras=1, include_robot=False)
    try:
        truth = scene.ground_truth(views={}).objects
        roles = scene.roles
        tool_name = (roles.get("tool") or (None,))[0]
        if tool_name is None:
            fail(f"scenario {scenario!r} has no tool to demonstrate with")
        tool = truth[tool_name]
        skill = category or SKILL_OF_TOOL.get(tool.category)
        if skill not in SKILL_OF_TOOL.values():
            fail(f"no scripted demonstration for tool category {tool.category!r} (skills: {', '.join(SKILL_OF_TOOL.values())})")
        source = f"scripted:sim:{scenario} seed {seed}"
        model = tool.model
        tip = model.part_center_obj("functional_tip") if "functional_tip" in model.part_names else None
        table_z = _table_top(truth)
        if skill == "pour":
            dest = truth[roles["destination"][0]]
            return pour_demo(tool.T_world_obj, tip, dest.part_centers_world["opening"], source, name)
        if skill == "sweep":
            debris = np.mean([truth[n].center_world for n in roles["target"]], axis=0)
            pan = truth[roles["destination"][0]].part_centers_world["opening"]
            return sweep_demo(tool.T_world_obj, tip, debris, pan, table_z, source, name)
        if skill == "hammer":
            peg = truth[roles["target"][0]]
            top = peg.part_centers_world["top"] if "top" in peg.part_centers_world else peg.center_world
            top = np.array([top[0], top[1], peg.mesh_world().vertices[:, 2].max()])
            return hammer_demo(tool.T_world_obj, tip, top, source, name)
        centre = tip if tip is not None else model.part_center_obj("opening")
        return wok_toss_demo(tool.T_world_obj, centre, source, name, tool_category=tool.category)
    finally:
        scene.close()


#: Stand-in stagings for skills whose scenario is not in the library yet: the tool from the object
#: library (middle of its parameter ranges) at a stated pose on a table top at z = 0, and the point
#: it acts on. Used by `record --from-sim hammer|wok_toss` while those scenarios are missing.
LIBRARY_STAGES = {
    # tool category, tool position (x, y) and yaw (deg) on the table, the point acted on
    "hammer": ("hammer", (0.0, -0.25), 0.0, (0.10, 0.0, 0.10)),  # a peg top 10 cm above the table
    "wok_toss": ("pan", (0.10, 0.0), 0.0, None),  # the wok on the table
}


def _library_demo(stage: str, name: str):
    import dataclasses

    from zerodex.actions import hammer_demo, wok_toss_demo
    from zerodex.geometry.se3 import T_from_R_t
    from zerodex.sim.objects import build_object, default_params

    category, xy, yaw_deg, point = LIBRARY_STAGES[stage]
    params = default_params(category)
    if category == "pan":
        params = dataclasses.replace(params, style="wok")
    model = build_object(category, category, params)
    yaw = np.radians(yaw_deg)
    R = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    T = T_from_R_t(R, [xy[0], xy[1], model.rest_height_m])
    source = f"scripted:sim-library:{category} (stand-in staging, no {stage} scenario yet)"
    if stage == "hammer":
        return hammer_demo(T, model.part_center_obj("functional_tip"), np.array(point), source, name)
    return wok_toss_demo(T, model.part_center_obj("opening"), source, name, tool_category=category)


def _table_top(truth) -> float:
    table = next((o for o in truth.values() if o.category == "table" or o.name == "table"), None)
    if table is None:
        return 0.0
    return float(table.mesh_world().vertices[:, 2].max())
