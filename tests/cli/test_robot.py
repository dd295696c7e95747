"""`zerodex robot replay`: a dry run end to end on a plan JSON written here, and its refusals."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from zerodex.cli.app import app
from zerodex.motion.plan import GraspCandidate, MotionPlan, Segment
from zerodex.robot import HOME_QPOS_ARM, driver_ranges_rad

runner = CliRunner()


def small_plan(peak_scale: float = 1.0) -> MotionPlan:
    """Three segments from home: approach (joint 1 turns 0.2 rad), close (hand closes), carry (back)."""
    r = driver_ranges_rad()
    open_, closed = r[:, 0], r[:, 0] + 0.6 * (r[:, 1] - r[:, 0])
    home = np.asarray(HOME_QPOS_ARM)
    segs, t_start = [], 0.0
    for kind, dq, hand0, hand1, secs in (("approach", 0.2, open_, open_, 1.0), ("close", 0.0, open_, closed, 0.5),
                                         ("carry", -0.2, closed, closed, 1.0)):
        secs = secs / peak_scale
        n = int(round(secs * 100)) + 1
        t = np.linspace(0, secs, n)
        s = 0.5 - 0.5 * np.cos(np.pi * t / secs)
        q0 = segs[-1].q_rad[-1] if segs else home
        q = np.tile(q0, (n, 1))
        q[:, 0] += dq * s
        qd = np.zeros_like(q)
        qd[:, 0] = dq * 0.5 * np.pi / secs * np.sin(np.pi * t / secs)
        segs.append(Segment(kind, t + t_start, q, qd, hand0, hand1, planner="straight"))
        t_start += secs
    grasp = GraspCandidate(np.eye(4), 1.0, closed, None, "test")
    return MotionPlan(tuple(segs), grasp, "cup")


def write_plan(tmp_path, plan: MotionPlan, wrapped: bool = True):
    path = tmp_path / "motion" / "plan.json"
    path.parent.mkdir()
    doc = {"summary": {"feasible": True}, "plan": plan.to_json()} if wrapped else plan.to_json()
    path.write_text(json.dumps(doc))
    return path


def test_dry_run_replays_a_plan_and_records_what_would_be_sent(tmp_path):
    plan_path = write_plan(tmp_path, small_plan())
    out = tmp_path / "replay"
    res = runner.invoke(app, ["robot", "replay", str(plan_path), "--dry-run", "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    assert summary["completed"] and summary["dry_run"] and summary["object"] == "cup"
    assert summary["samples_sent"] == summary["samples_total"] == 251  # 2.5 s at 100 Hz
    assert summary["check"]["peak_joint_speed_rad_s"][0] == pytest.approx(0.1 * np.pi, rel=0.02)
    events = [json.loads(line) for line in (out / "commands.jsonl").read_text().splitlines()]
    servo = [e for e in events if e["call"] == "servo"]
    assert len(servo) == 251 and np.allclose(np.diff([e["t_s"] for e in servo]), 0.01)
    hand = [e for e in events if e["call"] == "angle_set"]
    assert hand[0]["units"] == [1000] * 6 and hand[-1]["units"] == [400] * 6
    assert json.loads((out / "replay.json").read_text())["completed"]


def test_dry_run_prints_the_commands_and_a_summary(tmp_path):
    plan_path = write_plan(tmp_path, small_plan(), wrapped=False)
    res = runner.invoke(app, ["robot", "replay", str(plan_path), "--dry-run", "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    assert "[dry run]" in res.stderr and "hand.angle_set units=[400,400,400,400,400,400]" in res.stderr
    assert "dry run: would send 251 of 251 servo targets at 100 Hz" in res.stdout


def test_a_plan_too_fast_for_the_cap_is_refused_or_slowed(tmp_path):
    plan_path = write_plan(tmp_path, small_plan(peak_scale=4.0))  # peak 1.26 rad/s
    res = runner.invoke(app, ["robot", "replay", str(plan_path), "--dry-run", "--out", str(tmp_path / "a")])
    assert res.exit_code == 2 and "exceeds its cap 1.000 rad/s" in res.stderr and "--slow-to-cap" in res.stderr
    res = runner.invoke(app, ["robot", "replay", str(plan_path), "--dry-run", "--slow-to-cap", "--out", str(tmp_path / "b"), "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    assert summary["slowed_by"] == pytest.approx(0.4 * np.pi, rel=0.02)
    assert max(summary["check"]["peak_joint_speed_rad_s"]) <= 1.0 + 1e-6


def test_a_workspace_the_plan_leaves_is_refused(tmp_path):
    plan_path = write_plan(tmp_path, small_plan())
    res = runner.invoke(app, ["robot", "replay", str(plan_path), "--dry-run", "--workspace", "-0.2,-0.05,0.02,0.8,0.05,0.9",
                              "--out", str(tmp_path / "w")])
    assert res.exit_code == 2 and "leaves the workspace box" in res.stderr


def test_a_real_replay_needs_the_robot_and_hand_addresses(tmp_path):
    plan_path = write_plan(tmp_path, small_plan())
    res = runner.invoke(app, ["robot", "replay", str(plan_path)])
    assert res.exit_code == 2 and "--robot-ip" in res.stderr
    res = runner.invoke(app, ["robot", "replay", str(plan_path), "--robot-ip", "10.0.0.2"])
    assert res.exit_code == 2 and "--hand-ip" in res.stderr


@pytest.mark.parametrize("doc,message", [({"plan": None}, "no feasible grasp"), ({"format": "x"}, "not a zerodex motion plan"),
                                         ({"format": "zerodex-motion-plan", "segments": []}, "malformed")])
def test_bad_plan_files_are_one_line_errors(tmp_path, doc, message):
    path = tmp_path / "p.json"
    path.write_text(json.dumps(doc))
    res = runner.invoke(app, ["robot", "replay", str(path), "--dry-run", "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and message in res.stderr
