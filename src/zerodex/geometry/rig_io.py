"""Reading and writing rig files: ZeroDex JSON, OpenCV FileStorage (YAML/XML), COLMAP text models.

Every error names the file, the camera and the field. `docs/rig-format.md` documents the formats.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from zerodex.atomic import write_json_atomic
from zerodex.geometry.camera import Camera
from zerodex.geometry.errors import RigError
from zerodex.geometry.rig import Rig, StereoPair
from zerodex.geometry.se3 import invert, quat_wxyz_to_matrix

RIG_FORMAT = "zerodex-rig"
RIG_VERSION = 1
OPENCV_SUFFIXES = (".yaml", ".yml", ".xml")

#: COLMAP camera models and how their parameters map to (fx, fy, cx, cy, OpenCV dist).
_COLMAP_MODELS: dict[str, int] = {
    "SIMPLE_PINHOLE": 3,
    "PINHOLE": 4,
    "SIMPLE_RADIAL": 4,
    "RADIAL": 5,
    "OPENCV": 8,
    "FULL_OPENCV": 12,
}


def load_rig(path: str | os.PathLike[str]) -> Rig:
    """Load a rig from a ZeroDex JSON file, an OpenCV YAML/XML file or folder of them, or a COLMAP text model."""
    p = Path(path)
    if not p.exists():
        raise RigError(f"{p}: no such file or folder")
    if p.is_dir():
        if (p / "cameras.txt").exists() and (p / "images.txt").exists():
            return load_colmap_text(p)
        if (p / "rig.json").exists():
            return load_rig_json(p / "rig.json")
        yamls = sorted(q for q in p.iterdir() if q.suffix.lower() in OPENCV_SUFFIXES)
        if yamls:
            return load_opencv_folder(p)
        raise RigError(f"{p}: folder holds neither rig.json, a COLMAP text model (cameras.txt, images.txt), nor OpenCV YAML files")
    suffix = p.suffix.lower()
    if suffix == ".json":
        return load_rig_json(p)
    if suffix in OPENCV_SUFFIXES:
        return load_opencv_file(p)
    raise RigError(f"{p}: unknown rig file type '{suffix}' (expected .json, .yaml, .yml, .xml or a COLMAP folder)")


# ---------------------------------------------------------------------------- ZeroDex JSON
def rig_to_dict(rig: Rig) -> dict[str, Any]:
    """The ZeroDex JSON document of a rig (plain lists, no numpy)."""
    return {
        "format": RIG_FORMAT,
        "version": RIG_VERSION,
        "cameras": [
            {
                "name": cam.name,
                "width": cam.width,
                "height": cam.height,
                "K": cam.K.tolist(),
                "dist": cam.dist.tolist(),
                "T_world_cam": cam.T_world_cam.tolist(),
            }
            for cam in rig
        ],
        "stereo_pairs": [{"left": p.left, "right": p.right} for p in rig.stereo_pairs],
    }


def rig_from_dict(doc: Any, source: str = "<dict>") -> Rig:
    """Build a rig from a ZeroDex JSON document; errors name `source`, the camera and the field."""
    if not isinstance(doc, dict):
        raise RigError(f"{source}: top level must be a JSON object, got {type(doc).__name__}")
    fmt = doc.get("format", RIG_FORMAT)
    if fmt != RIG_FORMAT:
        raise RigError(f"{source}: field 'format' must be '{RIG_FORMAT}', got {fmt!r}")
    version = doc.get("version", RIG_VERSION)
    if version != RIG_VERSION:
        raise RigError(f"{source}: unsupported rig version {version!r} (this build reads version {RIG_VERSION})")
    cams_doc = doc.get("cameras")
    if not isinstance(cams_doc, list) or not cams_doc:
        raise RigError(f"{source}: field 'cameras' must be a non-empty list")
    cameras = []
    for i, cam_doc in enumerate(cams_doc):
        if not isinstance(cam_doc, dict):
            raise RigError(f"{source}: cameras[{i}] must be an object")
        name = cam_doc.get("name")
        label = f"camera '{name}'" if isinstance(name, str) and name else f"cameras[{i}]"
        if not isinstance(name, str) or not name:
            raise RigError(f"{source}: {label}: missing field 'name'")
        for key in ("width", "height", "K", "T_world_cam"):
            if key not in cam_doc:
                raise RigError(f"{source}: {label}: missing field '{key}'")
        width = _int_field(cam_doc["width"], source, label, "width")
        height = _int_field(cam_doc["height"], source, label, "height")
        K = _matrix_field(cam_doc["K"], (3, 3), source, label, "K")
        T = _matrix_field(cam_doc["T_world_cam"], (4, 4), source, label, "T_world_cam")
        dist = np.array(_numeric_list(cam_doc.get("dist", []), source, label, "dist"), dtype=np.float64)
        cameras.append(_make_camera(source, name, K, width, height, T, dist))
    pairs_doc = doc.get("stereo_pairs", [])
    if not isinstance(pairs_doc, list):
        raise RigError(f"{source}: field 'stereo_pairs' must be a list")
    pairs = []
    for i, pd in enumerate(pairs_doc):
        if not isinstance(pd, dict) or not isinstance(pd.get("left"), str) or not isinstance(pd.get("right"), str):
            raise RigError(f"{source}: stereo_pairs[{i}] must be an object with string fields 'left' and 'right'")
        pairs.append(StereoPair(pd["left"], pd["right"]))
    return Rig(tuple(cameras), tuple(pairs), source)


def load_rig_json(path: str | os.PathLike[str]) -> Rig:
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"), parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        raise RigError(f"{p}: not valid JSON: {exc}") from None
    except ValueError as exc:
        raise RigError(f"{p}: {exc}") from None
    except OSError as exc:
        raise RigError(f"{p}: cannot read: {exc}") from None
    return rig_from_dict(doc, str(p))


def save_rig(rig: Rig, path: str | os.PathLike[str]) -> Path:
    """Write a rig as ZeroDex JSON, atomically."""
    return write_json_atomic(path, rig_to_dict(rig))


# ---------------------------------------------------------------------------- OpenCV FileStorage
def load_opencv_file(path: str | os.PathLike[str]) -> Rig:
    """One OpenCV FileStorage file: a single camera (K, D, R, t, image size) or a stereo calibration.

    Single camera: nodes `K` (or `camera_matrix`), `D` (or `distortion_coefficients`, `dist_coeffs`),
    optional `R` (3x3, or 3x1 Rodrigues) and `t` (or `T`) mapping world to camera
    (x_cam = R x_world + t, OpenCV's extrinsics), `image_width`/`image_height` (or `width`/`height`),
    optional `name` (default: the file stem). Stereo (cv2.stereoCalibrate output): `K1 D1 K2 D2 R T`
    plus the image size; camera 1 becomes the world frame, cameras are named `left` and `right`
    (or `name1`/`name2` nodes), and they form a stereo pair.
    """
    import cv2

    p = Path(path)
    try:
        fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_FORMAT_AUTO)
    except (cv2.error, SystemError) as exc:  # OpenCV's parser raises (wrapped as SystemError) on syntax errors
        lines = str(exc.__cause__ or exc).strip().splitlines() or [type(exc).__name__]
        detail = lines[-1]
        raise RigError(f"{p}: cannot parse as an OpenCV FileStorage file: {detail}") from None
    try:
        if not fs.isOpened():
            raise RigError(f"{p}: cannot open as an OpenCV FileStorage file")
        nodes = {key: fs.getNode(key) for key in fs.root().keys()}
        source = str(p)
        width = _fs_int(nodes, ("image_width", "width"), source, p.stem)
        height = _fs_int(nodes, ("image_height", "height"), source, p.stem)
        if "K1" in nodes and "K2" in nodes:
            name1 = _fs_string(nodes, "name1") or "left"
            name2 = _fs_string(nodes, "name2") or "right"
            K1 = _fs_mat(nodes, ("K1",), (3, 3), source, name1)
            K2 = _fs_mat(nodes, ("K2",), (3, 3), source, name2)
            D1 = _fs_dist(nodes, ("D1",), source, name1)
            D2 = _fs_dist(nodes, ("D2",), source, name2)
            R = _fs_rotation(nodes, ("R",), source, name2)
            t = _fs_mat(nodes, ("T", "t"), None, source, name2).reshape(-1)
            if t.size != 3:
                raise RigError(f"{source}: camera '{name2}': field 'T' must have 3 elements, got {t.size}")
            T_cam2_cam1 = np.eye(4)
            T_cam2_cam1[:3, :3], T_cam2_cam1[:3, 3] = R, t
            _check_rotation(R, source, name2, "R")
            cam1 = _make_camera(source, name1, K1, width, height, np.eye(4), D1)
            cam2 = _make_camera(source, name2, K2, width, height, invert(T_cam2_cam1), D2)
            return Rig((cam1, cam2), (StereoPair(name1, name2),), source)
        name = _fs_string(nodes, "name") or p.stem
        K = _fs_mat(nodes, ("K", "camera_matrix"), (3, 3), source, name)
        D = _fs_dist(nodes, ("D", "distortion_coefficients", "dist_coeffs"), source, name, required=False)
        T_cam_world = np.eye(4)
        if "R" in nodes or "rvec" in nodes:
            R = _fs_rotation(nodes, ("R", "rvec"), source, name)
            _check_rotation(R, source, name, "R")
            t = _fs_mat(nodes, ("t", "T", "tvec"), None, source, name).reshape(-1)
            if t.size != 3:
                raise RigError(f"{source}: camera '{name}': field 't' must have 3 elements, got {t.size}")
            T_cam_world[:3, :3], T_cam_world[:3, 3] = R, t
        return Rig((_make_camera(source, name, K, width, height, invert(T_cam_world), D),), (), source)
    finally:
        fs.release()


def load_opencv_folder(path: str | os.PathLike[str]) -> Rig:
    """A folder of single-camera OpenCV files, one camera each, in file-name order."""
    p = Path(path)
    cameras: list[Camera] = []
    pairs: list[StereoPair] = []
    for f in sorted(q for q in p.iterdir() if q.suffix.lower() in OPENCV_SUFFIXES):
        sub = load_opencv_file(f)
        cameras.extend(sub.cameras)
        pairs.extend(sub.stereo_pairs)
    return Rig(tuple(cameras), tuple(pairs), str(p))


# ---------------------------------------------------------------------------- COLMAP
def load_colmap_text(path: str | os.PathLike[str]) -> Rig:
    """A COLMAP text model (cameras.txt + images.txt); one ZeroDex camera per registered image.

    COLMAP poses map world to camera (quaternion w, x, y, z and translation). COLMAP places the
    centre of the top-left pixel at (0.5, 0.5), OpenCV at (0, 0): the principal point is shifted by
    -0.5 px on import. Camera names are the image file names without their extension.
    """
    root = Path(path)
    cam_file, img_file = root / "cameras.txt", root / "images.txt"
    intrinsics: dict[int, tuple[np.ndarray, np.ndarray, int, int]] = {}
    for lineno, line in _data_lines(cam_file):
        parts = line.split()
        where = f"{cam_file}:{lineno}"
        if len(parts) < 4:
            raise RigError(f"{where}: expected 'CAMERA_ID MODEL WIDTH HEIGHT PARAMS...', got {line!r}")
        cam_id = _parse_int(parts[0], where, "CAMERA_ID")
        model = parts[1]
        width = _parse_int(parts[2], where, "WIDTH")
        height = _parse_int(parts[3], where, "HEIGHT")
        if model not in _COLMAP_MODELS:
            raise RigError(f"{where}: camera {cam_id}: unsupported COLMAP model '{model}' (supported: {', '.join(_COLMAP_MODELS)})")
        params = [_parse_float(x, where, "PARAMS") for x in parts[4:]]
        if len(params) != _COLMAP_MODELS[model]:
            raise RigError(f"{where}: camera {cam_id}: model {model} takes {_COLMAP_MODELS[model]} parameters, got {len(params)}")
        intrinsics[cam_id] = (*_colmap_intrinsics(model, params), width, height)
    cameras = []
    lines = list(_data_lines(img_file, keep_empty=True))
    i = 0
    while i < len(lines):
        lineno, line = lines[i]
        if not line:
            i += 1
            continue
        parts = line.split()
        where = f"{img_file}:{lineno}"
        if len(parts) < 10:
            raise RigError(f"{where}: expected 'IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME', got {line!r}")
        q = np.array([_parse_float(x, where, "Q") for x in parts[1:5]])
        t = np.array([_parse_float(x, where, "T") for x in parts[5:8]])
        cam_id = _parse_int(parts[8], where, "CAMERA_ID")
        image_name = " ".join(parts[9:])
        name = Path(image_name).stem
        if cam_id not in intrinsics:
            raise RigError(f"{where}: image '{image_name}' refers to camera {cam_id}, which cameras.txt does not define")
        norm = float(np.linalg.norm(q))
        if not math.isfinite(norm) or abs(norm - 1.0) > 1e-3:
            raise RigError(f"{where}: image '{image_name}': quaternion is not unit length (|q| = {norm:.4g})")
        K, dist, width, height = intrinsics[cam_id]
        T_cam_world = np.eye(4)
        T_cam_world[:3, :3] = quat_wxyz_to_matrix(q / norm)
        T_cam_world[:3, 3] = t
        cameras.append(_make_camera(str(root), name, K, width, height, invert(T_cam_world), dist))
        i += 2  # each image takes two lines: pose, then its 2D points (possibly empty)
    if not cameras:
        raise RigError(f"{img_file}: no images registered")
    return Rig(tuple(cameras), (), str(root))


# ---------------------------------------------------------------------------- helpers
def _make_camera(source: str, name: str, K: np.ndarray, width: int, height: int, T: np.ndarray, dist: np.ndarray) -> Camera:
    try:
        return Camera(name=name, K=K, width=width, height=height, T_world_cam=T, dist=dist)
    except RigError as exc:
        raise RigError(f"{source}: {exc}") from None


def _reject_constant(token: str) -> float:
    raise ValueError(f"{token} is not allowed in a rig file")


def _int_field(value: Any, source: str, label: str, field: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or int(value) != value:
        raise RigError(f"{source}: {label}: field '{field}' must be an integer, got {value!r}")
    return int(value)


def _numeric_list(value: Any, source: str, label: str, field: str) -> list[Any]:
    if not isinstance(value, list):
        raise RigError(f"{source}: {label}: field '{field}' must be a list, got {type(value).__name__}")
    return value


def _matrix_field(value: Any, shape: tuple[int, int], source: str, label: str, field: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise RigError(f"{source}: {label}: field '{field}' must be a {shape[0]}x{shape[1]} matrix of numbers") from None
    if arr.shape != shape:
        raise RigError(f"{source}: {label}: field '{field}' must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise RigError(f"{source}: {label}: field '{field}' contains NaN or infinity")
    return arr


def _fs_string(nodes: dict[str, Any], key: str) -> str | None:
    node = nodes.get(key)
    if node is None or node.empty():
        return None
    return node.string() or None


def _fs_int(nodes: dict[str, Any], keys: tuple[str, ...], source: str, label: str) -> int:
    for key in keys:
        node = nodes.get(key)
        if node is not None and not node.empty():
            value = node.real()
            if not math.isfinite(value) or int(value) != value:
                raise RigError(f"{source}: camera '{label}': field '{key}' must be an integer, got {value}")
            return int(value)
    raise RigError(f"{source}: camera '{label}': missing field '{keys[0]}' (also accepted: {', '.join(keys[1:])})")


def _fs_mat(nodes: dict[str, Any], keys: tuple[str, ...], shape: tuple[int, int] | None, source: str, label: str) -> np.ndarray:
    for key in keys:
        node = nodes.get(key)
        if node is not None and not node.empty():
            mat = node.mat()
            if mat is None:
                raise RigError(f"{source}: camera '{label}': field '{key}' is not an OpenCV matrix")
            mat = np.asarray(mat, dtype=np.float64)
            if shape is not None and mat.shape != shape:
                raise RigError(f"{source}: camera '{label}': field '{key}' must have shape {shape}, got {mat.shape}")
            if not np.all(np.isfinite(mat)):
                raise RigError(f"{source}: camera '{label}': field '{key}' contains NaN or infinity")
            return mat
    raise RigError(f"{source}: camera '{label}': missing field '{keys[0]}' (also accepted: {', '.join(keys[1:]) or 'none'})")


def _fs_dist(nodes: dict[str, Any], keys: tuple[str, ...], source: str, label: str, required: bool = True) -> np.ndarray:
    if not required and not any(k in nodes for k in keys):
        return np.zeros(0)
    return _fs_mat(nodes, keys, None, source, label).reshape(-1)


def _fs_rotation(nodes: dict[str, Any], keys: tuple[str, ...], source: str, label: str) -> np.ndarray:
    import cv2

    mat = _fs_mat(nodes, keys, None, source, label)
    if mat.size == 3:
        R, _ = cv2.Rodrigues(mat.reshape(3, 1))
        return R
    if mat.shape != (3, 3):
        raise RigError(f"{source}: camera '{label}': field '{keys[0]}' must be 3x3 or a 3-vector (Rodrigues), got {mat.shape}")
    return mat


def _check_rotation(R: np.ndarray, source: str, label: str, field: str) -> None:
    err = float(np.max(np.abs(R.T @ R - np.eye(3))))
    if err > 1e-6:
        raise RigError(f"{source}: camera '{label}': field '{field}': rotation is not orthonormal (max |R^T R - I| = {err:.1e})")


def _colmap_intrinsics(model: str, p: list[float]) -> tuple[np.ndarray, np.ndarray]:
    if model in ("SIMPLE_PINHOLE", "SIMPLE_RADIAL", "RADIAL"):
        fx = fy = p[0]
        cx, cy = p[1], p[2]
        extra = p[3:]
        dist = np.array([extra[0], extra[1] if len(extra) > 1 else 0.0, 0.0, 0.0]) if extra else np.zeros(0)
    else:
        fx, fy, cx, cy = p[:4]
        dist = np.array(p[4:])
    K = np.array([[fx, 0.0, cx - 0.5], [0.0, fy, cy - 0.5], [0.0, 0.0, 1.0]])
    return K, dist


def _data_lines(path: Path, keep_empty: bool = False) -> list[tuple[int, str]]:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise RigError(f"{path}: cannot read: {exc}") from None
    out = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if line.startswith("#"):
            continue
        if line or keep_empty:
            out.append((lineno, line))
    return out


def _parse_int(token: str, where: str, field: str) -> int:
    try:
        return int(token)
    except ValueError:
        raise RigError(f"{where}: field {field} must be an integer, got {token!r}") from None


def _parse_float(token: str, where: str, field: str) -> float:
    try:
        value = float(token)
    except ValueError:
        raise RigError(f"{where}: field {field} must be a number, got {token!r}") from None
    if not math.isfinite(value):
        raise RigError(f"{where}: field {field} is not finite ({token})")
    return value
