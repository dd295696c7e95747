"""What a person at a real rig would have, made here for the tests of docs/real-rig.md: rendered
board images for calibration, rendered hand-board images with joint angles for registration,
video files of an object with an ArUco marker on its top as the cameras' sources, the object
catalogue, and a loopback Gemini stand-in that answers from the object's known 3D points.

The stand-in VLM is a responder for `zerodex.vlm.stub_server.StubServer`: it plans "move the box"
(GRASP the box top, WAYPOINT on the table beside it, RELEASE), and answers every point query
with the projection of that point into the asked camera of the true rig, every affordance box
with a box around the grasp point. It does not look at the images.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import trimesh

from zerodex.geometry.rig import Rig
from zerodex.geometry.se3 import T_from_R_t
from zerodex.known_objects import KnownObject, save_known_objects
from zerodex.rig.board import board_to_toml
from zerodex.vlm.stub_server import StubReply, StubRequest

from tests.rig.board_scene import TABLE_TOP_Z_M, TEST_BOARD, default_placements, render_board_images, sim_rig, write_image_folder

CAMERAS = ("front_left", "front_right", "left")
WIDTH, HEIGHT = 800, 600
BOX_M = 0.08
MARKER_M = 0.06
MARKER_ID = 7
#: The box on the table and where the plan puts it (world frame, metres).
BOX_CENTRE_WORLD = np.array([0.05, -0.02, TABLE_TOP_Z_M + BOX_M / 2])
GRASP_WORLD = BOX_CENTRE_WORLD + np.array([0.0, 0.0, BOX_M / 2])
PLACE_WORLD = np.array([0.05, 0.14, TABLE_TOP_Z_M])


def true_rig() -> Rig:
    return sim_rig(CAMERAS, WIDTH, HEIGHT)


def write_calibration_images(folder: Path, rig: Rig, placements: int = 7) -> str:
    """folder/<camera>/<frame>.png of the test board; returns the board file's text (its [world]
    placement is the 'world' frame's)."""
    poses = default_placements(placements)
    write_image_folder(folder, render_board_images(rig, poses), rig, poses, TEST_BOARD)
    return (folder / "board.toml").read_text()


def write_registration_images(root: Path, rig: Rig, poses: int = 8, seed: int = 102) -> None:
    """root/arm/<camera>/<pose>.png, root/joints.json and root/hand_board.toml: the hand board
    bolted to the flange, the robot base at arm_scene.TRUE_T_WORLD_BASE."""
    from zerodex.capture import save_png

    from tests.rig.arm_scene import HAND_BOARD, TRUE_T_WORLD_BASE, arm_poses, render_arm_images, true_T_flange_board

    T_fb = true_T_flange_board()
    qs = arm_poses(poses, seed, TRUE_T_WORLD_BASE, T_fb, rig)
    for pose, cams in render_arm_images(rig, qs, TRUE_T_WORLD_BASE, T_fb).items():
        for cam, img in cams.items():
            save_png(root / "arm" / cam / f"{pose}.png", img)
    (root / "joints.json").write_text(json.dumps({f"a{i:02d}": q.tolist() for i, q in enumerate(qs)}))
    (root / "hand_board.toml").write_text(board_to_toml(HAND_BOARD))


def T_world_box() -> np.ndarray:
    return T_from_R_t(np.eye(3), BOX_CENTRE_WORLD)


def T_box_marker() -> np.ndarray:
    """The marker on the box's top face, facing up (OpenCV marker frame: z out of the face)."""
    return T_from_R_t(np.eye(3), np.array([0.0, 0.0, BOX_M / 2 + 0.0005]))


def write_objects(folder: Path) -> Path:
    """folder/objects/objects.json: the box (movable, with its marker; the pose there is a prior)
    and the table (fixed, its pose as measured)."""
    table_T = T_from_R_t(np.eye(3), np.array([0.0, 0.0, TABLE_TOP_Z_M - 0.02]))
    prior = np.eye(4)
    save_known_objects([KnownObject("box_0", "box", trimesh.creation.box((BOX_M,) * 3), prior),
                        KnownObject("table", "table", trimesh.creation.box((1.2, 0.9, 0.04)), table_T, fixed=True)], folder)
    path = folder / "objects" / "objects.json"
    doc = json.loads(path.read_text())
    for entry in doc["objects"]:
        if entry["name"] == "box_0":
            entry["marker"] = {"dictionary": "DICT_4X4_50", "id": MARKER_ID, "size_m": MARKER_M,
                               "T_obj_marker": T_box_marker().tolist()}
    path.write_text(json.dumps(doc, indent=1))
    return folder


def scene_image(cam, T_world_marker: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8: a grey table with the box's top marker drawn by its homography (the box's
    sides in a darker grey), as the camera `cam` sees them (pinhole, no distortion)."""
    import cv2

    img = np.full((cam.height, cam.width, 3), 150, np.uint8)
    half = BOX_M / 2
    side = np.array([[x, y, z] for z in (-half, half) for x, y in ((-half, -half), (half, -half), (half, half), (-half, half))])
    uv_box = cam.project_points(side + BOX_CENTRE_WORLD)
    hull = cv2.convexHull(uv_box.astype(np.float32)).astype(np.int32)
    cv2.fillConvexPoly(img, hull, (90, 80, 70), lineType=cv2.LINE_AA)
    px, border = 240, 40
    marker = cv2.aruco.generateImageMarker(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50), MARKER_ID, px)
    marker = cv2.copyMakeBorder(marker, border, border, border, border, cv2.BORDER_CONSTANT, value=255)
    n = marker.shape[0]
    h = MARKER_M / 2 * n / px
    plane = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]])
    uv = cam.project_points(plane @ T_world_marker[:3, :3].T + T_world_marker[:3, 3])
    src = np.float32([[0, 0], [n, 0], [n, n], [0, n]]) - 0.5
    H = cv2.getPerspectiveTransform(src, uv.astype(np.float32))
    warped = cv2.warpPerspective(marker, H, (cam.width, cam.height), flags=cv2.INTER_LINEAR, borderValue=0)
    mask = cv2.warpPerspective(np.full_like(marker, 255), H, (cam.width, cam.height), flags=cv2.INTER_NEAREST, borderValue=0) > 0
    img[mask] = warped[mask][:, None]
    return img


def write_videos(folder: Path, rig: Rig, frames: int = 3) -> dict[str, Path]:
    """folder/<camera>.avi per camera (MJPG, a few identical frames): the cameras' stand-ins."""
    import cv2

    folder.mkdir(parents=True, exist_ok=True)
    T_world_marker = T_world_box() @ T_box_marker()
    out = {}
    for cam in rig:
        path = folder / f"{cam.name}.avi"
        writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (cam.width, cam.height))
        assert writer.isOpened()
        bgr = scene_image(cam, T_world_marker)[:, :, ::-1]
        for _ in range(frames):
            writer.write(np.ascontiguousarray(bgr))
        writer.release()
        out[cam.name] = path
    return out


def sources_toml(videos: dict[str, Path]) -> str:
    return "".join(f'[cameras.{name}]\nkind = "opencv"\ndevice = "{path}"\n\n' for name, path in videos.items())


class GuideVLM:
    """The stand-in VLM's answers (see the module docstring), projected with `rig` (the true one)."""

    def __init__(self, rig: Rig) -> None:
        self.rig = rig

    def _yx(self, view: str, point_world: np.ndarray) -> list[float]:
        cam = self.rig[view]
        return [round(float(v), 1) for v in cam.pixels_to_yx_1000(cam.project_points(point_world[None]))[0]]

    def __call__(self, req: StubRequest) -> StubReply:
        text = " ".join(p.get("text", "") for c in req.body["contents"] for p in c["parts"] if isinstance(p, dict))
        if "Camera names:" in text:
            views = re.findall(r'"([A-Za-z0-9_\-]+)"', text.split("Camera names:")[1].splitlines()[0])
            plan = [
                {"label": "GRASP", "moving_ref_kind": "TARGET_BODY_REF", "moving_ref_description": "the box",
                 "geometric_meaning": "the middle of the box's top face"},
                {"label": "WAYPOINT", "moving_ref_kind": "TARGET_BODY_REF", "moving_ref_description": "the box's bottom",
                 "geometric_meaning": "the free table to the left of the box"},
                {"label": "RELEASE", "moving_ref_kind": "TARGET_BODY_REF", "moving_ref_description": "the box",
                 "geometric_meaning": "open the hand"},
            ]
            answer = {"view_descriptions": [{"view": v, "description": "a box on a table"} for v in views], "need_tool": False,
                      "tool": None, "target": {"name": "box", "visible_in": views}, "destination": None, "best_view": views[0],
                      "best_view_reason": "the box is in the middle", "recipe": None, "plan": plan}
            return StubReply(text=json.dumps(answer))
        view = re.search(r'camera "([A-Za-z0-9_\-]+)"', text).group(1)
        if "box_2d" in text:
            y, x = self._yx(view, GRASP_WORLD)
            return StubReply(text=json.dumps({"description": "the box's top", "point": [y, x],
                                              "box_2d": [y - 30, x - 30, y + 30, x + 30]}))
        targets = re.findall(r"^- (\S+) \(step \d+, ([A-Z_]+)\)", text, flags=re.M)
        points = [{"name": n, "point": self._yx(view, PLACE_WORLD if label == "WAYPOINT" else GRASP_WORLD)} for n, label in targets]
        return StubReply(text=json.dumps({"points": points}))
