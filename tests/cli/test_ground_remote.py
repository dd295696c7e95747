"""`zerodex ground --vlm gemini` end to end through the real google-genai client and a loopback server."""

import json
import re

import numpy as np
import trimesh
from typer.testing import CliRunner

from zerodex.capture import Capture, save_capture
from zerodex.cli.app import app
from zerodex.geometry import Camera, Rig, T_world_cam_look_at, intrinsics_from_vertical_fov
from zerodex.known_objects import KnownObject, save_known_objects
from zerodex.vlm.stub_server import StubReply, StubServer

POINT_WORLD = np.array([0.02, -0.01, 0.06])
KEY = "test-key-that-must-not-leak-0123456789"


def _rig():
    K = intrinsics_from_vertical_fov(640, 480, np.deg2rad(60))
    eyes = {"north": (0.0, 0.8, 0.6), "east": (0.8, 0.0, 0.6), "south": (0.0, -0.8, 0.6)}
    return Rig(tuple(Camera(n, K, 640, 480, T_world_cam_look_at(np.array(e), np.zeros(3))) for n, e in eyes.items()))


def _responder(rig):
    def yx(view):
        cam = rig[view]
        return [round(float(v), 2) for v in cam.pixels_to_yx_1000(cam.project_points(POINT_WORLD[None]))[0]]

    def respond(req):
        text = " ".join(p.get("text", "") for c in req.body["contents"] for p in c["parts"])
        if "Camera names:" in text:
            views = re.findall(r'"([a-z]+)"', text.split("Camera names:")[1].splitlines()[0])
            plan = [
                {"label": "GRASP", "moving_ref_kind": "TARGET_BODY_REF", "moving_ref_description": "the box", "geometric_meaning": "the top of the box"},
                {"label": "WAYPOINT", "moving_ref_kind": "TARGET_BODY_REF", "moving_ref_description": "box bottom", "geometric_meaning": "the same spot"},
                {"label": "RELEASE", "moving_ref_kind": "TARGET_BODY_REF", "moving_ref_description": "box", "geometric_meaning": "open"},
            ]
            answer = {"view_descriptions": [{"view": v, "description": "a box"} for v in views], "need_tool": False, "tool": None,
                      "target": {"name": "box", "visible_in": views}, "destination": None, "best_view": views[0],
                      "best_view_reason": "clear", "recipe": None, "plan": plan}
        elif "box_2d" in text:
            view = re.search(r'camera "([a-z]+)"', text).group(1)
            y, x = yx(view)
            answer = {"description": "top", "point": [y, x], "box_2d": [y - 40, x - 40, y + 40, x + 40]}
        else:
            view = re.search(r'camera "([a-z]+)"', text).group(1)
            names = re.findall(r"^- (\S+) \(step \d+, [A-Z_]+\)", text, flags=re.M)
            answer = {"points": [{"name": n, "point": yx(view)} for n in names]}
        return StubReply(text=json.dumps(answer))

    return respond


def test_ground_with_gemini_over_loopback(tmp_path, monkeypatch):
    rig = _rig()
    cap_dir = tmp_path / "capture"
    save_capture(Capture(rig=rig, images={c.name: np.full((480, 640, 3), 120, np.uint8) for c in rig}, instruction="move the box"), cap_dir)
    box = trimesh.creation.box((0.08, 0.08, 0.08))
    T_box, T_table = np.eye(4), np.eye(4)
    T_box[:3, 3] = [0.0, 0.0, 0.04]
    T_table[:3, 3] = [0.0, 0.0, -0.025]
    save_known_objects([KnownObject("box_0", "box", box, T_box), KnownObject("table", "table", trimesh.creation.box((1, 1, 0.05)), T_table, fixed=True)], cap_dir)
    monkeypatch.setenv("GEMINI_API_KEY", KEY)
    out = tmp_path / "run"
    with StubServer(_responder(rig)) as server:
        result = CliRunner().invoke(app, ["ground", "--capture", str(cap_dir), "--vlm", "gemini", "--base-url", server.url, "--out", str(out), "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    grasp = next(k for k in doc["keypoints"] if k["label"] == "GRASP")
    assert grasp["method"] == "triangulation" and grasp["support"] == 3
    assert np.linalg.norm(np.array(grasp["point_world"]) - POINT_WORLD) < 0.005
    assert doc["vlm"]["backend"] == "gemini" and doc["vlm"]["simulated"] is False
    paths = {r.path for r in server.requests}
    assert paths == {"/v1beta/models/gemini-robotics-er-2-preview:generateContent"}
    # 1 plan + 3 point queries + 3 conditioned affordance boxes.
    assert len(server.requests) == 7
    for f in out.rglob("*"):
        if f.is_file() and f.suffix in (".json", ".jsonl", ".txt"):
            assert KEY not in f.read_text(), f
