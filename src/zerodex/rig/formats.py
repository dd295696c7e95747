"""Calibration files of other tools, into and out of a `geometry.Rig`: Kalibr's `camchain.yaml`
and multical's `calibration.json`.

Kalibr (pinhole camera model, radtan distortion): per camera `cam0`, `cam1`, ...: `intrinsics`
[fu, fv, pu, pv], `distortion_coeffs` [k1, k2, r1, r2] (OpenCV's k1 k2 p1 p2), `resolution`
[w, h], `rostopic`, and for every camera after the first `T_cn_cnm1`, the 4x4 that takes points
from the previous camera's frame to this one's. Kalibr has no world frame: `cam0` sits at
`T_world_cam0` (default: the identity). Camera names travel in the rostopic (`/<name>/image_raw`).

multical: `cameras` (name -> `model`, `image_size` [w, h], `K`, `dist` [[k1 k2 p1 p2 k3]]) and
`camera_poses` (the master camera by its name, every other as `<name>_to_<master>`), each `R`, `T`
with x_cam = R x_master + T. multical's master is its world frame: it sits at `T_world_master`.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

import numpy as np

from zerodex.atomic import write_json_atomic, write_text_atomic
from zerodex.geometry.camera import Camera
from zerodex.geometry.errors import RigError
from zerodex.geometry.rig import Rig
from zerodex.geometry.se3 import invert
from zerodex.rig.errors import RigCalibrationError


# ---------------------------------------------------------------------------- Kalibr
def rig_to_kalibr(rig: Rig) -> str:
    """The camchain.yaml text of a rig (cameras in rig order; distortion as radtan, 4 coefficients)."""
    lines: list[str] = []
    prev: Camera | None = None
    for i, cam in enumerate(rig):
        if cam.dist.size > 4 and np.any(cam.dist[4:] != 0.0):
            raise RigCalibrationError(f"camera '{cam.name}': Kalibr's radtan model holds 4 coefficients, the camera has {cam.dist.tolist()}")
        if abs(cam.K[0, 1]) > 1e-12:
            raise RigCalibrationError(f"camera '{cam.name}': Kalibr's pinhole model has no skew (K[0,1] = {cam.K[0, 1]:g})")
        d = np.zeros(4)
        d[: min(4, cam.dist.size)] = cam.dist[:4]
        lines.append(f"cam{i}:")
        if prev is not None:
            T = cam.T_cam_world @ prev.T_world_cam
            lines.append("  T_cn_cnm1:")
            lines += [f"  - [{', '.join(_num(x) for x in row)}]" for row in T]
        overlaps = [j for j in range(len(rig)) if j != i]
        lines.append(f"  cam_overlaps: [{', '.join(map(str, overlaps))}]")
        lines.append("  camera_model: pinhole")
        lines.append(f"  distortion_coeffs: [{', '.join(_num(x) for x in d)}]")
        lines.append("  distortion_model: radtan")
        lines.append(f"  intrinsics: [{', '.join(_num(x) for x in (cam.K[0, 0], cam.K[1, 1], cam.K[0, 2], cam.K[1, 2]))}]")
        lines.append(f"  resolution: [{cam.width}, {cam.height}]")
        lines.append(f"  rostopic: /{cam.name}/image_raw")
        prev = cam
    return "\n".join(lines) + "\n"


def rig_from_kalibr(text: str, source: str = "<camchain.yaml>", T_world_cam0: np.ndarray | None = None) -> Rig:
    """A rig from camchain.yaml text; errors name `source`, the camera and the field."""
    doc = _parse_yaml_subset(text, source)
    keys = sorted((k for k in doc if re.fullmatch(r"cam\d+", k)), key=lambda k: int(k[3:]))
    if not keys:
        raise RigCalibrationError(f"{source}: no camera entries (cam0, cam1, ...)")
    if [int(k[3:]) for k in keys] != list(range(len(keys))):
        raise RigCalibrationError(f"{source}: cameras must be cam0, cam1, ... without gaps, got {', '.join(keys)}")
    T_world = np.eye(4) if T_world_cam0 is None else np.asarray(T_world_cam0, dtype=np.float64)
    cameras = []
    for key in keys:
        entry = doc[key]
        where = f"{source}: {key}"
        if not isinstance(entry, dict):
            raise RigCalibrationError(f"{where}: must be a mapping")
        model = entry.get("camera_model", "pinhole")
        if model != "pinhole":
            raise RigCalibrationError(f"{where}: camera_model '{model}' is not supported (only pinhole)")
        dmodel = entry.get("distortion_model", "radtan")
        if dmodel not in ("radtan", "none"):
            raise RigCalibrationError(f"{where}: distortion_model '{dmodel}' is not supported (radtan or none)")
        fu, fv, pu, pv = _numbers(entry, "intrinsics", 4, where)
        w, h = _numbers(entry, "resolution", 2, where)
        dist = np.array(_numbers(entry, "distortion_coeffs", 4, where)) if dmodel == "radtan" else np.zeros(0)
        topic = str(entry.get("rostopic", ""))
        m = re.fullmatch(r"/([^/]+)/image_raw", topic)
        name = m.group(1) if m else key
        if key != "cam0":
            if "T_cn_cnm1" not in entry:
                raise RigCalibrationError(f"{where}: missing field 'T_cn_cnm1'")
            T_cn_cnm1 = np.array(entry["T_cn_cnm1"], dtype=np.float64) if _is_matrix(entry["T_cn_cnm1"]) else None
            if T_cn_cnm1 is None or T_cn_cnm1.shape != (4, 4):
                raise RigCalibrationError(f"{where}: field 'T_cn_cnm1' must be a 4x4 matrix")
            T_world = T_world @ invert(T_cn_cnm1)
        K = np.array([[fu, 0.0, pu], [0.0, fv, pv], [0.0, 0.0, 1.0]])
        cameras.append(_camera(where, name, K, w, h, T_world, dist))
    return _rig(cameras, source)


def load_kalibr(path: str | os.PathLike[str], T_world_cam0: np.ndarray | None = None) -> Rig:
    p = Path(path)
    return rig_from_kalibr(_read_text(p), str(p), T_world_cam0)


def save_kalibr(rig: Rig, path: str | os.PathLike[str]) -> Path:
    return write_text_atomic(path, rig_to_kalibr(rig))


# ---------------------------------------------------------------------------- multical
def rig_to_multical(rig: Rig, master: str | None = None) -> dict[str, Any]:
    """multical's calibration.json document; `master` (default: the first camera) is its world."""
    master = master or rig.cameras[0].name
    T_master_world = rig[master].T_cam_world
    cameras, poses = {}, {}
    for cam in rig:
        d = np.zeros(5)
        d[: min(5, cam.dist.size)] = cam.dist[:5]
        if cam.dist.size > 5 and np.any(cam.dist[5:] != 0.0):
            raise RigCalibrationError(f"camera '{cam.name}': multical's standard model holds 5 coefficients, the camera has {cam.dist.size}")
        cameras[cam.name] = {"model": "standard", "image_size": [cam.width, cam.height], "K": cam.K.tolist(), "dist": [d.tolist()]}
        T_cam_master = cam.T_cam_world @ invert(T_master_world)
        key = cam.name if cam.name == master else f"{cam.name}_to_{master}"
        poses[key] = {"R": T_cam_master[:3, :3].tolist(), "T": T_cam_master[:3, 3].tolist()}
    return {"cameras": cameras, "camera_poses": poses}


def rig_from_multical(doc: Any, source: str = "<calibration.json>", T_world_master: np.ndarray | None = None) -> Rig:
    if not isinstance(doc, dict) or not isinstance(doc.get("cameras"), dict) or not isinstance(doc.get("camera_poses"), dict):
        raise RigCalibrationError(f"{source}: expected an object with 'cameras' and 'camera_poses' objects")
    poses: dict[str, Any] = doc["camera_poses"]
    names = list(doc["cameras"])
    masters = [k for k in poses if k in names]
    if len(masters) != 1:
        raise RigCalibrationError(f"{source}: 'camera_poses' must name exactly one master camera by its own name, found {masters}")
    master = masters[0]
    T_world_master = np.eye(4) if T_world_master is None else np.asarray(T_world_master, dtype=np.float64)
    cameras = []
    for name in names:
        entry = doc["cameras"][name]
        where = f"{source}: camera '{name}'"
        if not isinstance(entry, dict):
            raise RigCalibrationError(f"{where}: must be an object")
        model = entry.get("model", "standard")
        if model != "standard":
            raise RigCalibrationError(f"{where}: model '{model}' is not supported (only standard)")
        size = entry.get("image_size")
        if not (isinstance(size, list) and len(size) == 2):
            raise RigCalibrationError(f"{where}: field 'image_size' must be [width, height]")
        K = _matrix(entry.get("K"), (3, 3), where, "K")
        dist = np.asarray(entry.get("dist", [[]]), dtype=np.float64).reshape(-1)
        key = name if name == master else f"{name}_to_{master}"
        if key not in poses:
            raise RigCalibrationError(f"{source}: 'camera_poses' has no entry '{key}'")
        R = _matrix(poses[key].get("R") if isinstance(poses[key], dict) else None, (3, 3), f"{source}: camera_poses '{key}'", "R")
        t = np.asarray(poses[key].get("T"), dtype=np.float64).reshape(-1)
        if t.size != 3:
            raise RigCalibrationError(f"{source}: camera_poses '{key}': field 'T' must hold 3 numbers")
        T_cam_master = np.eye(4)
        T_cam_master[:3, :3], T_cam_master[:3, 3] = R, t
        cameras.append(_camera(where, name, K, size[0], size[1], T_world_master @ invert(T_cam_master), dist))
    return _rig(cameras, source)


def load_multical(path: str | os.PathLike[str], T_world_master: np.ndarray | None = None) -> Rig:
    p = Path(path)
    try:
        doc = json.loads(_read_text(p))
    except json.JSONDecodeError as exc:
        raise RigCalibrationError(f"{p}: not valid JSON: {exc}") from None
    return rig_from_multical(doc, str(p), T_world_master)


def save_multical(rig: Rig, path: str | os.PathLike[str], master: str | None = None) -> Path:
    return write_json_atomic(path, rig_to_multical(rig, master))


# ---------------------------------------------------------------------------- private
def _rig(cameras: list[Camera], source: str) -> Rig:
    try:
        return Rig(tuple(cameras), (), source)
    except RigError as exc:
        raise RigCalibrationError(str(exc)) from None


def _camera(where: str, name: str, K, w, h, T, dist) -> Camera:
    try:
        return Camera(name, K, int(w), int(h), T, dist)
    except (RigError, TypeError, ValueError) as exc:
        raise RigCalibrationError(f"{where}: {exc}") from None


def _num(x: float) -> str:
    return repr(float(x))


def _numbers(entry: dict, key: str, n: int, where: str) -> list[float]:
    value = entry.get(key)
    if not isinstance(value, list) or len(value) != n or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        raise RigCalibrationError(f"{where}: field '{key}' must be a list of {n} numbers, got {value!r}")
    return [float(v) for v in value]


def _is_matrix(value: Any) -> bool:
    return isinstance(value, list) and all(isinstance(r, list) and all(isinstance(v, (int, float)) for v in r) for r in value)


def _matrix(value: Any, shape: tuple[int, int], where: str, field: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.shape != shape or not np.all(np.isfinite(arr)):
        raise RigCalibrationError(f"{where}: field '{field}' must be a {shape[0]}x{shape[1]} matrix of finite numbers")
    return arr


def _read_text(p: Path) -> str:
    try:
        return p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise RigCalibrationError(f"{p}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise RigCalibrationError(f"{p}: cannot read: {exc}") from None


def _parse_yaml_subset(text: str, source: str) -> dict[str, Any]:
    """The YAML Kalibr writes: two levels of mappings by indentation, scalars, flow lists `[a, b]`
    and block lists of flow lists (`- [a, b]`, at the key's indentation or deeper). No PyYAML here."""
    root: dict[str, Any] = {}
    section: dict[str, Any] | None = None
    list_key: str | None = None
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].rstrip()
        if not line.strip():
            continue
        indent = len(line) - len(line.lstrip(" "))
        body = line.strip()
        where = f"{source}:{lineno}"
        if body.startswith("- "):
            if section is None or list_key is None:
                raise RigCalibrationError(f"{where}: a list item outside a list")
            section.setdefault(list_key, []).append(_scalar(body[2:].strip(), where))
            continue
        if ":" not in body:
            raise RigCalibrationError(f"{where}: expected 'key: value', got {body!r}")
        key, _, value = body.partition(":")
        key, value = key.strip(), value.strip()
        if indent == 0:
            if value:
                root[key] = _scalar(value, where)
                section = None
            else:
                section = root.setdefault(key, {})
            list_key = None
        else:
            if section is None:
                raise RigCalibrationError(f"{where}: indented entry outside a camera section")
            if value:
                section[key] = _scalar(value, where)
                list_key = None
            else:
                section[key] = []
                list_key = key
    return root


def _scalar(token: str, where: str) -> Any:
    if token.startswith("["):
        if not token.endswith("]"):
            raise RigCalibrationError(f"{where}: unterminated list {token!r}")
        inner = token[1:-1].strip()
        return [_scalar(t.strip(), where) for t in inner.split(",")] if inner else []
    if token in ("true", "false"):
        return token == "true"
    try:
        return int(token)
    except ValueError:
        pass
    try:
        return float(token)
    except ValueError:
        return token.strip("'\"")
