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


def _declining(rig):
    """A responder that plans as `_responder` does, answers on the reference view 'north', and sees
    none of the points on every other view (so no point can be lifted)."""
    base = _responder(rig)

    def respond(req):
        text = " ".join(p.get("text", "") for c in req.body["contents"] for p in c["parts"])
        view = re.search(r'camera "([a-z]+)"', text)
        if "Camera names:" in text or (view is not None and view.group(1) == "north" and "box_2d" not in text):
            return base(req)
        if "box_2d" in text:
            return StubReply(text=json.dumps({"description": "not visible", "point": None, "box_2d": None}))
        names = re.findall(r"^- (\S+) \(step \d+, [A-Z_]+\)", text, flags=re.M)
        return StubReply(text=json.dumps({"points": [{"name": n, "point": None} for n in names]}))

    return respond


def _box_capture(cap_dir):
    rig = _rig()
    save_capture(Capture(rig=rig, images={c.name: np.full((480, 640, 3), 120, np.uint8) for c in rig}, instruction="move the box"), cap_dir)
    box = trimesh.creation.box((0.08, 0.08, 0.08))
    T_box = np.eye(4)
    T_box[:3, 3] = [0.0, 0.0, 0.04]
    save_known_objects([KnownObject("box_0", "box", box, T_box)], cap_dir)
    return rig


def test_a_run_that_grounds_no_keypoint_writes_its_run_and_exits_3(tmp_path, monkeypatch):
    rig = _box_capture(tmp_path / "capture")
    monkeypatch.setenv("GEMINI_API_KEY", KEY)
    out = tmp_path / "run"
    with StubServer(_declining(rig)) as server:
        result = CliRunner().invoke(app, ["ground", "--capture", str(tmp_path / "capture"), "--vlm", "gemini", "--base-url", server.url,
                                          "--out", str(out), "--json"])
    assert result.exit_code == 3, result.output
    doc = json.loads(result.stdout)  # the run's one JSON object, no second (error) object
    assert doc["keypoints"] and all(k["point_world"] is None for k in doc["keypoints"])
    assert "no keypoint was grounded" in result.stderr
    assert (out / "grounding.json").is_file()
    from zerodex.run_folder import read_marker

    assert read_marker(out).complete  # the run completed: exit 3 says what it found, not that it broke


def test_ground_forced_into_a_folder_of_the_users_deletes_none_of_its_pictures(tmp_path, monkeypatch):
    rig = _box_capture(tmp_path / "capture")
    monkeypatch.setenv("GEMINI_API_KEY", KEY)
    out = tmp_path / "mine"
    (out / "overlays").mkdir(parents=True)
    (out / "overlays" / "holiday.png").write_bytes(b"mine")
    (out / "markers" / "x").mkdir(parents=True)
    (out / "markers" / "x" / "y.png").write_bytes(b"mine")
    args = ["ground", "--capture", str(tmp_path / "capture"), "--vlm", "gemini", "--out", str(out)]
    with StubServer(_responder(rig)) as server:
        refused = CliRunner().invoke(app, [*args, "--base-url", server.url])
        assert refused.exit_code == 2 and "--force" in refused.stderr and not server.requests
        forced = CliRunner().invoke(app, [*args, "--base-url", server.url, "--force"])
    assert forced.exit_code == 0, forced.output
    assert (out / "overlays" / "holiday.png").read_bytes() == b"mine"
    assert (out / "markers" / "x" / "y.png").read_bytes() == b"mine"
    assert (out / "overlays" / "north.png").is_file()


def test_an_interrupted_rerun_never_mixes_its_call_log_with_the_old_grounding(tmp_path, monkeypatch):
    import zerodex.grounding.report as report

    rig = _box_capture(tmp_path / "capture")
    monkeypatch.setenv("GEMINI_API_KEY", KEY)
    out = tmp_path / "run"
    args = ["ground", "--capture", str(tmp_path / "capture"), "--vlm", "gemini", "--out", str(out)]
    with StubServer(_responder(rig)) as server:
        assert CliRunner().invoke(app, [*args, "--base-url", server.url]).exit_code == 0
        assert (out / "grounding.json").is_file()

        def interrupted(*a, **k):
            raise KeyboardInterrupt

        monkeypatch.setattr(report, "write_grounding_run", interrupted)
        result = CliRunner().invoke(app, [*args, "--base-url", server.url])
    assert result.exit_code == 130, result.output
    from zerodex.run_folder import read_marker

    assert (out / "vlm_calls.jsonl").is_file() and not (out / "grounding.json").exists()
    marker = read_marker(out)
    assert marker.complete is False and "vlm_calls.jsonl" in marker.files
