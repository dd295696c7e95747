"""`zerodex run --robot real`: the pipeline on a RealEnv of video-file cameras, the ArUco estimator,
a loopback Gemini stand-in, and the drivers' doubles (the xArm SDK client's double and the Inspire
Modbus emulator) or the dry-run recorders."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from zerodex.cli.app import app
from zerodex.geometry.rig_io import save_rig
from zerodex.vlm.stub_server import StubReply, StubServer

from tests.rig import guide_scene as scene
from tests.rig.arm_scene import TRUE_T_WORLD_BASE
from tests.rig.doubles import FakeXArmAPI, InspireEmulator

runner = CliRunner()
INSTRUCTION = "move the box to the left"


@pytest.fixture
def rig_folder(tmp_path, monkeypatch):
    """A rig as `zerodex rig calibrate` and `register` leave it (the true rig here), its video
    sources and the objects, in the working folder."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("GEMINI_API_KEY", "run-real-test-key-0123456789")
    rig = scene.true_rig()
    save_rig(rig, tmp_path / "rig.json")
    (tmp_path / "sources.toml").write_text(scene.sources_toml(scene.write_videos(tmp_path / "videos", rig)))
    scene.write_objects(tmp_path / "scene")
    (tmp_path / "robot.json").write_text(json.dumps({"format": "zerodex-robot-registration", "version": 1,
                                                     "T_world_base": TRUE_T_WORLD_BASE.tolist()}))
    return rig


def real_args(*extra: str) -> list[str]:
    return ["run", "--robot", "real", "--rig", "rig.json", "--sources", "sources.toml", "--objects", "scene",
            "--robot-base", "robot.json", "--vlm", "gemini", "--instruction", INSTRUCTION, "--slow-to-cap", *extra]


@pytest.mark.parametrize("args,message", [
    (["run", "--robot", "real", "--dry-run", "--vlm", "gemini", "--instruction", "x"], "--robot real needs --rig"),
    (real_args("--dry-run")[:-4] + ["--vlm", "sim", "--instruction", "x", "--dry-run"], "a real rig needs a real VLM"),
    (real_args(), "a real run needs --robot-ip"),
    (real_args("--robot-ip", "10.0.0.2"), "exactly one of --hand-ip"),
    (["run", "--robot", "moon"], "--robot 'moon': choose sim or real"),
])
def test_a_real_run_names_what_it_lacks(rig_folder, args, message):
    res = runner.invoke(app, args + ["--out", "runs/x"])
    assert res.exit_code == 2 and message in res.stderr, res.output


def _declining(rig):
    """Plans as the guide's stand-in does and points on the reference view ('front_left'), but sees
    none of the points in the other views: nothing can be lifted."""
    base = scene.GuideVLM(rig)

    def respond(req):
        text = " ".join(p.get("text", "") for c in req.body["contents"] for p in c["parts"] if isinstance(p, dict))
        view = re.search(r'camera "([A-Za-z0-9_\-]+)"', text)
        if "Camera names:" in text or (view is not None and view.group(1) == "front_left" and "box_2d" not in text):
            return base(req)
        if "box_2d" in text:
            return StubReply(text=json.dumps({"description": "not visible", "point": None, "box_2d": None}))
        names = re.findall(r"^- (\S+) \(step \d+, [A-Z_]+\)", text, flags=re.M)
        return StubReply(text=json.dumps({"points": [{"name": n, "point": None} for n in names]}))

    return respond


def test_a_grounding_the_vlm_cannot_make_is_a_typed_stage_failure_and_nothing_moves(rig_folder):
    with StubServer(_declining(rig_folder)) as server:
        res = runner.invoke(app, real_args("--dry-run", "--out", "runs/declined", "--json", "--base-url", server.url))
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["stages_done"] == ["capture"] and doc["failure"]["stage"] == "grounding"
    assert doc["failure"]["reason"] == "no_grasp_point" and doc["success"] is None and doc["robot"] == "real"
    assert doc["known_objects"] == ["box_0", "table"] and doc["commands"]["servo_targets"] == 0
    assert "execution" not in doc


@pytest.mark.slow
def test_a_refused_confirmation_sends_nothing_and_the_run_resumes_dry(rig_folder, monkeypatch):
    made: list[FakeXArmAPI] = []

    def fake_api(ip, is_radian=False, **kwargs):
        made.append(FakeXArmAPI(ip, is_radian))
        return made[-1]

    monkeypatch.setattr("xarm.wrapper.XArmAPI", fake_api)
    with InspireEmulator() as hand, StubServer(scene.GuideVLM(rig_folder)) as server:
        res = runner.invoke(app, real_args("--robot-ip", "10.0.0.2", "--hand-ip", f"127.0.0.1:{hand.port}", "--out", "runs/real",
                                           "--base-url", server.url), input="n\n")
        assert res.exit_code == 0, res.output
        assert "The robot will move: run" in res.stderr
        assert "failure at execution: stopped: SafetyError: the confirmation before the first motion was refused" in res.stdout
        api = made[0]
        assert api.ip == "10.0.0.2" and "motion_enable" in api.names() and "set_reduced_tcp_boundary" in api.names()
        assert api.servo_targets == [] and "set_servo_angle" not in api.names()
        assert {address for address, _ in hand.writes} == {1522, 1498}  # speed and force limits only, no ANGLE_SET
        episode = json.loads((rig_folder_path() / "runs/real/episode.json").read_text())
        assert episode["stages_done"] == ["capture", "grounding", "trajectory", "grasps", "motion"]
        assert episode["failure"]["code"] == "execution:stopped"
        # the same run, resumed dry: the recorded stages are taken up and the plan executes on the recorders
        res = runner.invoke(app, ["run", "--resume", "runs/real", "--dry-run", "--slow-to-cap", "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["completed"] and doc["dry_run"] and doc["resumed"] == ["capture", "grounding", "trajectory", "grasps", "motion"]
    assert doc["execution"]["completed"] and doc["slowed_by"] >= 1.0 and doc["commands"]["servo_targets"] > 100
    events = [json.loads(line) for line in (rig_folder_path() / "runs/real/commands.jsonl").read_text().splitlines()]
    q = np.array([e["q_rad"] for e in events if e["call"] == "servo"])
    assert np.all(np.abs(np.diff(q, axis=0)) <= 1.0 / 100 + 1e-4)  # the joint speed cap at 100 Hz


def rig_folder_path():
    from pathlib import Path

    return Path.cwd()
