"""`zerodex robot replay PLAN.json`: replay a motion plan on the real xArm + Inspire hand, or dry.

The plan is the JSON `zerodex motion plan` writes (its `plan` object, `MotionPlan.to_json`). Every
sample passes the safety checks (joint ranges, the workspace box on the flange and the palm, the
joint speed caps) before anything is sent. `--dry-run` sends nothing: it prints what would be sent
and records it in the run folder. A real run needs --robot-ip and the hand's address, and a
confirmation before the first motion (`--yes` answers it).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import typer

from zerodex.cli.common import console, err_console, fail, print_json, run_dir_option

app = typer.Typer(help="The real robot: replay a motion plan (dry or real) through the drivers.", no_args_is_help=True)

REPORT_FILE = "replay.json"
COMMANDS_FILE = "commands.jsonl"


@app.command("replay")
def replay(
    plan_path: Path = typer.Argument(..., help="plan.json written by `zerodex motion plan` (or a bare MotionPlan.to_json object)."),
    dry_run: bool = typer.Option(False, "--dry-run", help="Send nothing: print and record what would be sent."),
    robot_ip: str | None = typer.Option(None, "--robot-ip", help="The xArm controller's IP address."),
    hand_ip: str | None = typer.Option(None, "--hand-ip", help="The hand over Modbus TCP: HOST or HOST:PORT (port 6000 by default)."),
    hand_port: str | None = typer.Option(None, "--hand-port", help="The hand over Modbus RTU: a serial device, e.g. /dev/ttyUSB0."),
    hand_baud: int = typer.Option(115200, "--hand-baud", help="Baud rate of --hand-port."),
    rate_hz: float = typer.Option(100.0, "--rate-hz", help="Servo stream rate (Hz, at most 250)."),
    speed_cap: float = typer.Option(1.0, "--max-joint-speed", help="Cap on every joint's speed (rad/s, at most pi)."),
    slow_to_cap: bool = typer.Option(False, "--slow-to-cap", help="Stretch a plan that is too fast in time until it fits the cap."),
    workspace: str | None = typer.Option(None, "--workspace", help="Workspace box in the base frame, metres: xmin,ymin,zmin,xmax,ymax,zmax."),
    collision_sensitivity: int = typer.Option(3, "--collision-sensitivity", help="xArm collision sensitivity 0-5."),
    from_home: bool = typer.Option(False, "--from-home", help="Dry run: start the arm at the home pose rather than at the plan's start."),
    yes: bool = typer.Option(False, "--yes", help="Answer the confirmation before the first motion with yes."),
    out: str | None = typer.Option(None, "--out", help="Run directory (default runs/replay-<plan folder>)."),
    force: bool = typer.Option(False, "--force", help="Write into a non-empty folder another command wrote."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a summary."),
) -> None:
    """Check a motion plan against the safety limits and stream it to the robot (or dry)."""
    from zerodex.atomic import write_json_atomic, write_text_atomic
    from zerodex.rig.driver_errors import DriverError
    from zerodex.rig.safety import slowed_to_caps
    from zerodex.robot import HOME_QPOS_ARM
    from zerodex.run_folder import RunFolder

    check_driver_options(dry_run, robot_ip, hand_ip, hand_port, "replay")
    plan = load_plan(plan_path)
    limits = safety_limits(speed_cap, workspace)
    box = limits.workspace
    trajectory = plan.robot_trajectory()
    slowed = 1.0
    if slow_to_cap:
        trajectory, slowed = slowed_to_caps(trajectory, limits.joint_speed_cap_rad_s)
    folder = run_dir_option(out, Path("runs") / f"replay-{plan_path.resolve().parent.name or 'plan'}")

    def echo(line: str) -> None:
        if not json_out:
            err_console.print(line, markup=False, highlight=False)

    q_start = np.asarray(HOME_QPOS_ARM) if from_home else trajectory.q_arm_rad[0]
    driver = make_driver(DriverOptions(dry_run, robot_ip, hand_ip, hand_port, hand_baud, rate_hz, collision_sensitivity, yes),
                         limits, q_start, echo)
    summary: dict[str, object] = {
        "plan": str(plan_path), "dry_run": dry_run, "object": plan.object_name, "segments": [s.kind for s in plan.segments],
        "plan_duration_s": plan.duration_s, "slowed_by": slowed, "rate_hz": rate_hz,
        "limits": {"joint_speed_cap_rad_s": speed_cap, "workspace_lo_m": list(box.lo_m), "workspace_hi_m": list(box.hi_m)},
    }
    t0 = time.perf_counter()
    with RunFolder.open(folder, "robot replay", force=force):
        try:
            if not dry_run:
                driver.connect()
            result = driver.move_joints(trajectory)
        except DriverError as exc:
            summary.update(completed=False, reason=exc.reason, error=str(exc))
            _write_report(folder, summary, driver, write_json_atomic, write_text_atomic)
            fail(f"{'dry run' if dry_run else 'replay'} stopped ({exc.reason}): {exc}")
        finally:
            if not dry_run:
                driver.close()
        summary.update(
            completed=result.completed, reason=result.stop_reason, samples_sent=result.samples_sent,
            samples_total=result.samples_total, duration_s=result.duration_s, moved_to_start=result.moved_to_start,
            max_tracking_error_rad=result.max_tracking_error_rad, hand_writes=result.hand_writes,
            check=result.check.to_json(),
        )
        summary["wall_s"] = time.perf_counter() - t0
        _write_report(folder, summary, driver, write_json_atomic, write_text_atomic)
    summary["run_dir"] = str(folder)
    if json_out:
        print_json(summary)
        return
    peak = max(result.check.peak_joint_speed_rad_s)
    verb = "would send" if dry_run else "sent"
    console.print(
        f"{'dry run' if dry_run else 'replay'}: {verb} {result.samples_sent} of {result.samples_total} servo targets at "
        f"{rate_hz:g} Hz ({result.duration_s:.2f} s{f', slowed {slowed:.2f}x' if slowed > 1 else ''}) and {result.hand_writes} hand "
        f"commands; peak joint speed {peak:.2f} rad/s (cap {speed_cap:g}); palm z {result.check.palm_extent_m[0][2]:.3f} .. "
        f"{result.check.palm_extent_m[1][2]:.3f} m" + ("" if result.completed else f"; stopped: {result.stop_reason}"),
        markup=False,
    )
    console.print(str(folder), markup=False)


def load_plan(path: Path):
    """A MotionPlan from `zerodex motion plan`'s plan.json (or the bare plan object)."""
    from zerodex.errors import ZeroDexError
    from zerodex.motion.plan import GraspCandidate, MotionPlan, Segment

    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        fail(f"{path}: cannot read: {exc.strerror or exc}")
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        fail(f"{path}: not a JSON file: {exc}")
    if isinstance(doc, dict) and "plan" in doc and "segments" not in doc:
        if doc["plan"] is None:
            fail(f"{path}: holds no plan (the motion stage found no feasible grasp)")
        doc = doc["plan"]
    if not isinstance(doc, dict) or doc.get("format") != "zerodex-motion-plan":
        fail(f"{path}: not a zerodex motion plan (expected format 'zerodex-motion-plan')")
    try:
        g = doc["grasp"]
        grasp = GraspCandidate(np.array(g["T_obj_palm"]), float(g["score"]), np.array(g["hand_closed_rad"]), None,
                               str(g.get("label", "")),
                               None if g.get("approach_palm") is None else np.array(g["approach_palm"], dtype=np.float64))
        segments = tuple(
            Segment(s["kind"], np.array(s["t_s"], dtype=np.float64), np.array(s["q_rad"], dtype=np.float64),
                    np.array(s["qd_rad_s"], dtype=np.float64), np.array(s["hand_start_rad"], dtype=np.float64),
                    np.array(s["hand_end_rad"], dtype=np.float64), bool(s.get("binding", False)), str(s.get("planner", "")),
                    float(s.get("plan_ms", 0.0)))
            for s in doc["segments"]
        )
        return MotionPlan(segments, grasp, str(doc["object"]), dict(doc.get("checks", {})))
    except (KeyError, TypeError, ValueError) as exc:
        fail(f"{path}: malformed motion plan: {type(exc).__name__}: {exc}")
    except ZeroDexError as exc:
        fail(f"{path}: {exc}")


def parse_workspace(text: str):
    from zerodex.rig.safety import WorkspaceBox

    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        fail(f"--workspace: expected six numbers xmin,ymin,zmin,xmax,ymax,zmax (metres), got {text!r}")
    if len(v) != 6:
        fail(f"--workspace: expected six numbers xmin,ymin,zmin,xmax,ymax,zmax (metres), got {len(v)}")
    return WorkspaceBox(lo_m=tuple(v[:3]), hi_m=tuple(v[3:]))


@dataclass(frozen=True)
class DriverOptions:
    """The driver connection options `zerodex robot replay` and `zerodex run --robot real` share."""

    dry_run: bool
    robot_ip: str | None = None
    hand_ip: str | None = None
    hand_port: str | None = None
    hand_baud: int = 115200
    rate_hz: float = 100.0
    collision_sensitivity: int = 3
    yes: bool = False


def check_driver_options(dry_run: bool, robot_ip: str | None, hand_ip: str | None, hand_port: str | None, what: str) -> None:
    """A real (not dry) run needs the arm's address and exactly one of the hand's."""
    if dry_run:
        return
    if not robot_ip:
        fail(f"a real {what} needs --robot-ip (or pass --dry-run)")
    if bool(hand_ip) == bool(hand_port):
        fail(f"a real {what} needs exactly one of --hand-ip (Modbus TCP) and --hand-port (Modbus RTU)")


def safety_limits(speed_cap: float, workspace: str | None):
    """SafetyLimits from --max-joint-speed and --workspace."""
    from zerodex.rig.safety import SafetyLimits, WorkspaceBox

    box = parse_workspace(workspace) if workspace else WorkspaceBox()
    return SafetyLimits(workspace=box, joint_speed_cap_rad_s=(speed_cap,) * 7)


def make_driver(opts: DriverOptions, limits, q_start_rad, echo):
    """The RobotDriver of `opts`: recording stand-ins starting at `q_start_rad` on a simulated clock
    (dry run, `echo(line)` prints what would be sent), or the xArm and the Inspire hand with a
    confirmation before the first motion (`--yes` answers it)."""
    from zerodex.rig.drivers.arm_xarm import XArmArm, XArmSettings
    from zerodex.rig.drivers.driver import RobotDriver
    from zerodex.rig.drivers.hand_inspire import MODBUS_TCP_PORT, InspireHand
    from zerodex.rig.safety import SafetyGuard

    if opts.dry_run:
        return RobotDriver.dry_run(np.asarray(q_start_rad, dtype=np.float64), SafetyGuard(limits, dry_run=True), echo=echo,
                                   rate_hz=opts.rate_hz)
    settings = XArmSettings(collision_sensitivity=opts.collision_sensitivity, tcp_boundary_mm=limits.workspace.tcp_boundary_mm(),
                            reduced_joint_speed_rad_s=max(limits.joint_speed_cap_rad_s))
    arm = XArmArm(opts.robot_ip, settings)
    if opts.hand_ip:
        host, _, port = opts.hand_ip.partition(":")
        hand = InspireHand.modbus_tcp(host, int(port) if port else MODBUS_TCP_PORT)
    else:
        hand = InspireHand.modbus_rtu(opts.hand_port, opts.hand_baud)

    def confirm(message: str) -> bool:
        if opts.yes:
            return True
        return typer.confirm(f"The robot will move: {message}", default=False, err=True)

    return RobotDriver(arm, hand, SafetyGuard(limits, confirm=confirm), rate_hz=opts.rate_hz)


def _write_report(folder, summary, driver, write_json_atomic, write_text_atomic) -> None:
    from zerodex.cli.common import json_safe

    write_json_atomic(folder / REPORT_FILE, json_safe(summary))
    if driver.log is not None:
        write_text_atomic(folder / COMMANDS_FILE, "".join(json.dumps(e) + "\n" for e in driver.log.events))
