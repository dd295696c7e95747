"""Pose estimators: ArUco markers on rendered views with known truth, the HTTP adapter on a loopback stub."""

from __future__ import annotations

import base64
import io
import json
import threading
from http.server import BaseHTTPRequestHandler, HTTPServer

import cv2
import numpy as np
import pytest
import trimesh

from zerodex.capture import Capture
from zerodex.geometry.camera import Camera
from zerodex.geometry.rig import Rig
from zerodex.geometry.se3 import T_from_R_t
from zerodex.known_objects import KnownObject, save_known_objects
from zerodex.rig.driver_errors import PoseEstimationError
from zerodex.rig.pose_estimation import (
    ArucoPoseEstimator,
    CatalogObject,
    HttpPoseEstimator,
    MarkerSpec,
    decode_request_mesh,
    load_catalog,
)

W, H = 640, 480
K = np.array([[600.0, 0, 320], [0, 600.0, 240], [0, 0, 1]])
MARKER_M = 0.08  # an 8 cm marker: its corners pin the rotation to a few tenths of a degree at 0.7 m


def look_at(eye, target) -> np.ndarray:
    z = np.asarray(target, float) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0, 0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return T_from_R_t(np.stack([x, y, z], axis=1), np.asarray(eye, float))


def render_marker(cam: Camera, T_world_marker: np.ndarray, marker_id: int, size_m: float) -> np.ndarray:
    """The marker (with a white quiet zone) drawn by a homography into a grey image of `cam`."""
    px = 240
    border = 40
    img = cv2.aruco.generateImageMarker(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50), marker_id, px)
    img = cv2.copyMakeBorder(img, border, border, border, border, cv2.BORDER_CONSTANT, value=255)
    n = img.shape[0]
    half = size_m / 2 * n / px
    plane = np.array([[-half, half, 0], [half, half, 0], [half, -half, 0], [-half, -half, 0]])
    world = plane @ T_world_marker[:3, :3].T + T_world_marker[:3, 3]
    cam_pts = (world - cam.T_world_cam[:3, 3]) @ cam.T_world_cam[:3, :3]
    uv = (cam_pts @ K.T)[:, :2] / cam_pts[:, 2:3]
    src = np.float32([[0, 0], [n, 0], [n, n], [0, n]]) - 0.5  # the image's outer edges (pixel centres are integers)
    Hm = cv2.getPerspectiveTransform(src, uv.astype(np.float32))
    out = cv2.warpPerspective(img, Hm, (W, H), flags=cv2.INTER_LINEAR, borderValue=128)
    return np.repeat(out[:, :, None], 3, axis=2)


def scene(noise_px: float = 0.0):
    cams = (Camera("left", K, W, H, look_at(np.array([0.5, 0.45, 0.55]), [0.5, 0.0, 0.0])),
            Camera("right", K, W, H, look_at(np.array([0.9, -0.3, 0.5]), [0.5, 0.0, 0.0])))
    T_world_obj = T_from_R_t(cv2.Rodrigues(np.array([0.0, 0.0, 0.4]))[0], np.array([0.5, 0.02, 0.0]))
    T_obj_marker = T_from_R_t(np.eye(3), np.array([0.0, 0.0, 0.06]))  # on the lid, 6 cm up
    T_world_marker = T_world_obj @ T_obj_marker
    images = {c.name: render_marker(c, T_world_marker, 7, MARKER_M) for c in cams}
    rig = Rig(cams)
    mesh = trimesh.creation.cylinder(radius=0.04, height=0.12)
    known = KnownObject("can", "can", mesh, np.eye(4))
    table = KnownObject("table", "table", trimesh.creation.box((1, 1, 0.02)), np.eye(4), fixed=True)
    catalog = (CatalogObject(known, MarkerSpec("DICT_4X4_50", 7, MARKER_M, T_obj_marker)), CatalogObject(table))
    return Capture(rig, images), catalog, T_world_obj


def pose_error(T_a, T_b) -> tuple[float, float]:
    dR = T_a[:3, :3].T @ T_b[:3, :3]
    return float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3])), float(np.degrees(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1))))


def test_aruco_marker_in_two_views_recovers_the_object_pose():
    capture, catalog, truth = scene()
    est = ArucoPoseEstimator().estimate(capture, catalog)
    assert est.missing == () and est.detail["can"]["views"] == ["left", "right"]
    can = {o.name: o for o in est.objects}["can"]
    dp, dr = pose_error(can.T_world_obj, truth)
    assert dp < 0.002 and dr < 0.5, (dp, dr)
    assert est.detail["can"]["rms_px"] < 1.0
    assert {o.name: o for o in est.objects}["table"].fixed  # fixed objects keep their pose


def test_one_view_is_enough_and_an_unseen_marker_is_missing():
    capture, catalog, truth = scene()
    one = capture.subset(["right"])
    est = ArucoPoseEstimator().estimate(one, catalog)
    dp, dr = pose_error({o.name: o for o in est.objects}["can"].T_world_obj, truth)
    assert dp < 0.010 and dr < 1.5, (dp, dr)  # one view: depth along the ray is the weak direction
    other = (CatalogObject(catalog[0].known, MarkerSpec("DICT_4X4_50", 9, 0.05, np.eye(4))),)
    est = ArucoPoseEstimator().estimate(capture, other)
    assert est.missing == ("can",) and "seen in no view" in est.detail["can"]["why"]


def test_the_catalog_reads_marker_entries_from_objects_json(tmp_path):
    capture, catalog, _ = scene()
    save_known_objects([c.known for c in catalog], tmp_path)
    path = tmp_path / "objects" / "objects.json"
    doc = json.loads(path.read_text())
    doc["objects"][0]["marker"] = {"dictionary": "DICT_4X4_50", "id": 7, "size_m": MARKER_M,
                                   "T_obj_marker": catalog[0].marker.T_obj_marker.tolist()}
    path.write_text(json.dumps(doc))
    loaded = load_catalog(tmp_path)
    assert loaded[0].marker.marker_id == 7 and loaded[1].marker is None
    doc["objects"][0]["marker"] = {"id": 7}
    path.write_text(json.dumps(doc))
    with pytest.raises(PoseEstimationError, match="object 'can': bad 'marker' entry"):
        load_catalog(tmp_path)


class _Stub(BaseHTTPRequestHandler):
    answer: dict = {}
    seen: list = []
    status = 200

    def do_POST(self):  # noqa: N802 (http.server's name)
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        type(self).seen.append(body)
        payload = json.dumps(type(self).answer).encode()
        self.send_response(type(self).status)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(payload)))
        self.end_headers()
        self.wfile.write(payload)

    def log_message(self, *args):
        pass


@pytest.fixture
def stub():
    _Stub.seen, _Stub.status = [], 200
    server = HTTPServer(("127.0.0.1", 0), _Stub)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield _Stub, f"http://127.0.0.1:{server.server_port}/estimate"
    server.shutdown()
    server.server_close()


def test_http_estimator_sends_images_depth_and_mesh_and_maps_the_pose_to_the_world(stub):
    handler, url = stub
    capture, catalog, _ = scene()
    depth = np.full((H, W), 0.7, np.float32)
    capture = Capture(capture.rig, capture.images, {"right": depth})
    T_cam_obj = T_from_R_t(cv2.Rodrigues(np.array([0.1, 0.2, 0.3]))[0], np.array([0.01, -0.02, 0.6]))
    handler.answer = {"T_cam_obj": T_cam_obj.tolist(), "score": 0.93}
    est = HttpPoseEstimator(url).estimate(capture, catalog)
    req = handler.seen[0]
    assert len(handler.seen) == 1 and req["object"] == "can" and req["camera"] == "right"  # the view with depth
    assert len(decode_request_mesh(req).faces) == len(catalog[0].known.mesh_obj.faces)
    assert np.load(io.BytesIO(base64.b64decode(req["depth_npy_b64"]))).shape == (H, W)
    from PIL import Image
    assert Image.open(io.BytesIO(base64.b64decode(req["rgb_png_b64"]))).size == (W, H)
    can = {o.name: o for o in est.objects}["can"]
    np.testing.assert_allclose(can.T_world_obj, capture.rig["right"].T_world_cam @ T_cam_obj, atol=1e-9)
    assert est.detail["can"]["score"] == 0.93


def test_http_estimator_not_found_errors_and_bad_answers(stub):
    handler, url = stub
    capture, catalog, _ = scene()
    handler.answer = {"found": False}
    assert HttpPoseEstimator(url).estimate(capture, catalog).missing == ("can",)
    handler.answer = {"T_cam_obj": [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}
    with pytest.raises(PoseEstimationError, match="object 'can'"):
        HttpPoseEstimator(url).estimate(capture, catalog)
    handler.status, handler.answer = 500, {"error": "GPU out of memory"}
    with pytest.raises(PoseEstimationError, match="HTTP 500"):
        HttpPoseEstimator(url).estimate(capture, catalog)
    with pytest.raises(PoseEstimationError, match="cannot reach"):
        HttpPoseEstimator("http://127.0.0.1:9/estimate", timeout_s=2).estimate(capture, catalog)
