"""Reading and writing rig files: ZeroDex JSON, OpenCV FileStorage (YAML/XML), COLMAP text models.

Every error names the file, the camera and the field. `docs/rig-format.md` documents the formats.
"""

from __future__ import annotations

import errno
import json
import math
import os
import re
import stat
from pathlib import Path
from typing import Any

import numpy as np

from zerodex.atomic import write_json_atomic
from zerodex.geometry.camera import Camera
from zerodex.geometry.errors import GeometryError, RigError
from zerodex.geometry.rig import Rig, StereoPair
from zerodex.geometry.se3 import invert, quat_wxyz_to_matrix, rotation_matrix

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
    if stat.S_ISDIR(_stat_input(p).st_mode):
        # lexists: a broken link or a symlink loop among the files is reported by the reader, not skipped
        if os.path.lexists(p / "cameras.txt") and os.path.lexists(p / "images.txt"):
            return load_colmap_text(p)
        if os.path.lexists(p / "rig.json"):
            return load_rig_json(p / "rig.json")
        try:
            yamls = sorted(q for q in p.iterdir() if q.suffix.lower() in OPENCV_SUFFIXES)
        except OSError as exc:
            raise RigError(f"{p}: cannot list the folder: {exc.strerror or exc}") from None
        if yamls:
            return load_opencv_folder(p)
        raise RigError(f"{p}: folder holds neither rig.json, a COLMAP text model (cameras.txt, images.txt), nor OpenCV YAML files")
    suffix = p.suffix.lower()
    if suffix not in (".json", *OPENCV_SUFFIXES):
        raise RigError(f"{p}: unknown rig file type '{suffix}' (expected .json, .yaml, .yml, .xml or a COLMAP folder)")
    _require_regular_file(p)
    if suffix == ".json":
        return load_rig_json(p)
    return load_opencv_file(p)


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
        dist = _number_list(cam_doc.get("dist", []), source, label, "dist")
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
    """A rig from a ZeroDex JSON file; NaN and Infinity are refused, naming the camera and field."""
    p = Path(path)
    _require_regular_file(p)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise RigError(f"{p}: not valid JSON: {exc}") from None
    except RecursionError:
        raise RigError(f"{p}: not a rig file: JSON nested too deeply to read") from None
    except UnicodeDecodeError as exc:
        raise RigError(f"{p}: not UTF-8 text: {exc}") from None
    except ValueError as exc:  # e.g. an integer of more digits than Python converts
        raise RigError(f"{p}: not valid JSON: {exc}") from None
    except OSError as exc:
        raise RigError(f"{p}: cannot read: {exc.strerror or exc}") from None
    where = _first_non_finite(doc)
    if where is not None:
        location, value = where
        raise RigError(f"{p}: {_json_location(doc, location)} is {_json_constant(value)}; NaN and Infinity are not allowed in a rig file")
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
    _require_regular_file(p)
    try:
        fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_FORMAT_AUTO)
    except (cv2.error, SystemError) as exc:  # OpenCV's parser raises (wrapped as SystemError) on syntax errors
        lines = str(exc.__cause__ or exc).strip().splitlines() or [type(exc).__name__]
        detail = lines[-1]
        # "OpenCV(5.1.0) /io/.../persistence_yml.cpp:684: error: (-212:Parsing error) parseValue in
        # function 'cam.yaml(9): Missing , between the elements'" -> "line 9: Missing , between the elements"
        found = re.search(r"in function '.*\((\d+)\): (.*)'\s*$", detail)
        if found:
            detail = f"line {found.group(1)}: {found.group(2)}"
        raise RigError(f"{p}: cannot parse as an OpenCV FileStorage file: {detail}") from None
    try:
        if not fs.isOpened():
            raise RigError(f"{p}: cannot open as an OpenCV FileStorage file")
        root = fs.root()
        if not root.isMap() or not root.keys():  # an empty or cut-off file parses to an empty root
            raise RigError(f"{p}: holds no OpenCV FileStorage entries (empty or cut off?)")
        nodes = {key: fs.getNode(key) for key in root.keys()}
        source = str(p)
        width = _fs_int(nodes, ("image_width", "width"), source, p.stem)
        height = _fs_int(nodes, ("image_height", "height"), source, p.stem)
        if "K1" in nodes and "K2" in nodes:
            name1 = _fs_string(nodes, "name1", source) or "left"
            name2 = _fs_string(nodes, "name2", source) or "right"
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
        name = _fs_string(nodes, "name", source) or p.stem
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

    COLMAP writes two lines per image, the pose and then its 2D points (X Y POINT3D_ID triples,
    the line empty when there are none). A file written by hand without the points lines is read
    too: after a pose line, the next line is taken as its points line only when it is empty or
    holds nothing but numbers in triples; any other line starts the next image. Camera and image
    ids must be unique.
    """
    root = Path(path)
    cam_file, img_file = root / "cameras.txt", root / "images.txt"
    intrinsics: dict[int, tuple[np.ndarray, np.ndarray, int, int]] = {}
    cam_lines: dict[int, int] = {}
    for lineno, line in _data_lines(cam_file):
        parts = line.split()
        where = f"{cam_file}:{lineno}"
        if len(parts) < 4:
            raise RigError(f"{where}: expected 'CAMERA_ID MODEL WIDTH HEIGHT PARAMS...', got {line!r}")
        cam_id = _parse_int(parts[0], where, "CAMERA_ID")
        if cam_id in cam_lines:
            raise RigError(f"{where}: camera {cam_id} is defined twice (first at line {cam_lines[cam_id]})")
        cam_lines[cam_id] = lineno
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
    image_lines: dict[int, int] = {}
    lines = list(_data_lines(img_file, keep_empty=True))
    i = 0
    while i < len(lines):
        lineno, line = lines[i]
        i += 1
        if not line:  # a blank line between images
            continue
        parts = line.split()
        where = f"{img_file}:{lineno}"
        if _is_colmap_points_line(parts):
            raise RigError(
                f"{where}: a 2D points line with no image line before it (each image takes a pose line "
                "'IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME', then at most one line of X Y POINT3D_ID triples)"
            )
        if len(parts) < 10:
            raise RigError(f"{where}: expected 'IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME', got {line!r}")
        image_id = _parse_int(parts[0], where, "IMAGE_ID")
        if image_id in image_lines:
            raise RigError(f"{where}: image {image_id} is defined twice (first at line {image_lines[image_id]})")
        image_lines[image_id] = lineno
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
        cameras.append(_make_camera(f"{where}", name, K, width, height, invert(T_cam_world), dist))
        if i < len(lines) and (not lines[i][1] or _is_colmap_points_line(lines[i][1].split())):
            i += 1  # this image's 2D points line (possibly empty)
    if not cameras:
        raise RigError(f"{img_file}: no images registered")
    return Rig(tuple(cameras), (), str(root))


def _is_colmap_points_line(parts: list[str]) -> bool:
    """Whether the tokens of a non-empty images.txt line are 2D points: numbers, X Y POINT3D_ID triples."""
    if not parts or len(parts) % 3:
        return False
    try:
        for x in parts:
            float(x)
    except ValueError:
        return False
    return True


# ---------------------------------------------------------------------------- helpers
def _make_camera(source: str, name: str, K: np.ndarray, width: int, height: int, T: np.ndarray, dist: np.ndarray) -> Camera:
    try:
        return Camera(name=name, K=K, width=width, height=height, T_world_cam=T, dist=dist)
    except RigError as exc:
        raise RigError(f"{source}: {exc}") from None


def _stat_input(p: Path) -> os.stat_result:
    """`os.stat(p)`, or a RigError that tells a missing path from a broken link and a symlink loop."""
    try:
        return os.stat(p)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise RigError(f"{p}: symlink loop (the link leads back to itself through other links)") from None
        if exc.errno in (errno.ENOENT, errno.ENOTDIR):
            if os.path.islink(p):
                raise RigError(f"{p}: broken symlink to {os.readlink(p)} (no such file or folder)") from None
            raise RigError(f"{p}: no such file or folder") from None
        raise RigError(f"{p}: cannot read: {exc.strerror or exc}") from None


def _require_regular_file(p: Path) -> None:
    """Refuse anything but a regular file (after links) before opening it: opening a FIFO blocks."""
    mode = _stat_input(p).st_mode
    if stat.S_ISREG(mode):
        return
    kinds = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISSOCK, "a socket"),
             (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"))
    kind = next((name for test, name in kinds if test(mode)), "a special file")
    raise RigError(f"{p}: is {kind}, not a regular file")


def _first_non_finite(doc: Any) -> tuple[list[str | int], float] | None:
    """The location (keys and indices) and value of the first NaN or infinity in a JSON document."""
    stack: list[tuple[list[str | int], Any]] = [([], doc)]
    while stack:  # depth first, in document order; iterative, so any nesting json.loads returns is fine
        location, node = stack.pop()
        if isinstance(node, float) and not math.isfinite(node):
            return location, node
        if isinstance(node, dict):
            stack.extend((location + [k], v) for k, v in reversed(list(node.items())))
        elif isinstance(node, list):
            stack.extend((location + [i], v) for i, v in reversed(list(enumerate(node))))
    return None


def _json_location(doc: Any, location: list[str | int]) -> str:
    """`camera 'left': field 'K'[0][2]` for the location ["cameras", 0, "K", 0, 2]."""
    parts = list(location)
    label = ""
    if len(parts) >= 2 and parts[0] == "cameras" and isinstance(parts[1], int):
        cam_doc = doc["cameras"][parts[1]]
        name = cam_doc.get("name") if isinstance(cam_doc, dict) else None
        label = f"camera '{name}'" if isinstance(name, str) and name else f"cameras[{parts[1]}]"
        parts = parts[2:]
    if parts:
        head = f"field '{parts[0]}'" if isinstance(parts[0], str) else f"[{parts[0]}]"
        field = head + "".join(f"[{q}]" if isinstance(q, int) else f"['{q}']" for q in parts[1:])
        return f"{label}: {field}" if label else field
    return label or "the document"


def _json_constant(value: float) -> str:
    return "NaN" if math.isnan(value) else ("Infinity" if value > 0 else "-Infinity")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _int_field(value: Any, source: str, label: str, field: str) -> int:
    if isinstance(value, int) and not isinstance(value, bool):
        return value  # the camera checks its range
    if not isinstance(value, float) or not math.isfinite(value) or int(value) != value:
        raise RigError(f"{source}: {label}: field '{field}' must be an integer, got {value!r}")
    return int(value)


def _number_list(value: Any, source: str, label: str, field: str) -> np.ndarray:
    """A flat JSON list of finite numbers as a float64 array; errors name the offending entry."""
    if not isinstance(value, list):
        raise RigError(f"{source}: {label}: field '{field}' must be a list, got {type(value).__name__}")
    for i, item in enumerate(value):
        if not _is_number(item):
            shown = repr(item) if len(repr(item)) <= 40 else repr(item)[:37] + "..."
            raise RigError(f"{source}: {label}: field '{field}' entry {i} must be a number, got {shown}")
    try:
        arr = np.array(value, dtype=np.float64)
    except OverflowError:
        raise RigError(f"{source}: {label}: field '{field}' holds a number too large for a float") from None
    if not np.all(np.isfinite(arr)):
        raise RigError(f"{source}: {label}: field '{field}' contains NaN or infinity")
    return arr


def _matrix_field(value: Any, shape: tuple[int, int], source: str, label: str, field: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise RigError(f"{source}: {label}: field '{field}' must be a {shape[0]}x{shape[1]} matrix of numbers") from None
    if arr.shape != shape:
        raise RigError(f"{source}: {label}: field '{field}' must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise RigError(f"{source}: {label}: field '{field}' contains NaN or infinity")
    return arr


def _fs_string(nodes: dict[str, Any], key: str, source: str) -> str | None:
    node = nodes.get(key)
    if node is None or node.empty():
        return None
    if not node.isString():
        raise RigError(f"{source}: field '{key}' must be a string, got {_fs_describe(node)}")
    return node.string() or None


def _fs_int(nodes: dict[str, Any], keys: tuple[str, ...], source: str, label: str) -> int:
    for key in keys:
        node = nodes.get(key)
        if node is not None and not node.empty():
            # FileNode.real() reads a string as 1.8e308 and a sequence as 0: look at the type first
            if not (node.isInt() or node.isReal()):
                raise RigError(f"{source}: camera '{label}': field '{key}' must be an integer, got {_fs_describe(node)}")
            value = node.real()
            if not math.isfinite(value) or int(value) != value:
                raise RigError(f"{source}: camera '{label}': field '{key}' must be an integer, got {value:g}")
            return int(value)
    raise RigError(f"{source}: camera '{label}': missing field '{keys[0]}' (also accepted: {', '.join(keys[1:])})")


def _fs_mat(nodes: dict[str, Any], keys: tuple[str, ...], shape: tuple[int, int] | None, source: str, label: str) -> np.ndarray:
    for key in keys:
        node = nodes.get(key)
        if node is not None and not node.empty():
            mat = _fs_read_matrix(node, f"{source}: camera '{label}': field '{key}'")
            if shape is not None and mat.shape != shape:
                raise RigError(f"{source}: camera '{label}': field '{key}' must have shape {shape}, got {mat.shape}")
            if not np.all(np.isfinite(mat)):
                raise RigError(f"{source}: camera '{label}': field '{key}' contains NaN or infinity")
            return mat
    raise RigError(f"{source}: camera '{label}': missing field '{keys[0]}' (also accepted: {', '.join(keys[1:]) or 'none'})")


def _fs_read_matrix(node: Any, where: str) -> np.ndarray:
    """An `!!opencv-matrix` node as a float64 array, its layout checked before OpenCV reads it
    (OpenCV asserts, or allocates rows x cols whatever the data holds)."""
    import cv2

    expected = "an OpenCV matrix (!!opencv-matrix with rows, cols, dt and data)"
    if not node.isMap():
        raise RigError(f"{where} must be {expected}, got {_fs_describe(node)}")
    parts = {k: node.getNode(k) for k in ("rows", "cols", "dt", "data")}
    missing = [k for k, sub in parts.items() if sub.empty()]
    if missing:
        raise RigError(f"{where} must be {expected}, missing {', '.join(repr(k) for k in missing)}")
    size = []
    for k in ("rows", "cols"):
        sub = parts[k]
        if not sub.isInt() or sub.real() < 1:
            raise RigError(f"{where}: '{k}' must be a positive integer, got {_fs_describe(sub)}")
        size.append(int(sub.real()))
    dt = parts["dt"].string() if parts["dt"].isString() else ""
    channels = int(dt[:-1]) if len(dt) > 1 and dt[:-1].isdigit() else 1
    data = parts["data"]
    held = data.size() if data.isSeq() else 1
    if size[0] * size[1] * channels != held:
        raise RigError(f"{where}: rows x cols = {size[0]} x {size[1]} = {size[0] * size[1] * channels} values, but 'data' holds {held}")
    try:
        mat = node.mat()
    except cv2.error as exc:
        detail = (str(exc).strip().splitlines() or ["OpenCV error"])[-1].strip()
        raise RigError(f"{where} is not a readable OpenCV matrix: {detail}") from None
    if mat is None:
        raise RigError(f"{where} is not a readable OpenCV matrix")
    return np.asarray(mat, dtype=np.float64)


def _fs_describe(node: Any) -> str:
    """What a FileStorage node holds, for error messages: `an integer (5)`, `the string 'abc'`."""
    if node.isInt():
        return f"an integer ({int(node.real())})"
    if node.isReal():
        return f"a number ({node.real():g})"
    if node.isString():
        text = node.string()
        return f"the string {text[:40]!r}"
    if node.isSeq():
        return f"a sequence of {node.size()} items"
    if node.isMap():
        return f"a map of {', '.join(node.keys()) or 'nothing'}"
    return "nothing"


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
    try:
        rotation_matrix(R, f"field '{field}': rotation")
    except GeometryError as exc:
        raise RigError(f"{source}: camera '{label}': {exc}") from None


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
    _require_regular_file(path)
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
