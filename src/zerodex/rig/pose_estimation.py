"""Poses of the known objects on a real rig: a `PoseEstimator` interface and two estimators.

`ArucoPoseEstimator`: one ArUco marker per object. Each object's entry in objects.json may carry

    "marker": {"dictionary": "DICT_4X4_50", "id": 7, "size_m": 0.04, "T_obj_marker": [[...4x4...]]}

(the marker's side and its pose in the object frame; the marker frame is OpenCV's: origin at
the centre, x right, y up, z out of the printed face). The marker is found in every view, its
pose started from the best view's square PnP and refined over all views by least squares on
the corners' reprojection, and the object's pose follows as T_world_obj = T_world_marker @
inv(T_obj_marker). Other keys of objects.json are read by `zerodex.known_objects` as before.

`HttpPoseEstimator`: an external FoundationPose-style service. For each object it posts one
JSON request (the object's mesh as base64 PLY, one camera's intrinsics, RGB as base64 PNG and
depth as base64 .npy float32 metres) and reads back {"T_cam_obj": 4x4, "score": s} or
{"found": false}.

Fixed objects (the table) keep the pose their entry gives; a movable object no view finds is
listed in `PoseEstimate.missing`.
"""

from __future__ import annotations

import base64
import io
import json
import os
import urllib.error
import urllib.request
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np
import trimesh

from zerodex.capture import Capture
from zerodex.geometry.se3 import T_from_R_t
from zerodex.known_objects import OBJECTS_DIR, OBJECTS_FILE, KnownObject, load_known_objects
from zerodex.rig.driver_errors import PoseEstimationError


@dataclass(frozen=True, eq=False)
class MarkerSpec:
    """An ArUco marker on an object: its dictionary, id, printed side (m) and pose in the object frame."""

    dictionary: str
    marker_id: int
    size_m: float
    T_obj_marker: np.ndarray

    def __post_init__(self) -> None:
        import cv2

        if not hasattr(cv2.aruco, self.dictionary):
            raise PoseEstimationError(f"marker: unknown ArUco dictionary {self.dictionary!r} (e.g. DICT_4X4_50)")
        if not (np.isfinite(self.size_m) and self.size_m > 0):
            raise PoseEstimationError(f"marker: size_m must be positive, got {self.size_m}")
        T = np.asarray(self.T_obj_marker, dtype=np.float64)
        if T.shape != (4, 4) or not np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-6):
            raise PoseEstimationError("marker: T_obj_marker must be a 4x4 rigid transform")
        object.__setattr__(self, "T_obj_marker", T)


@dataclass(frozen=True, eq=False)
class CatalogObject:
    """A known object before its pose is estimated: the `KnownObject` of objects.json (its pose
    there is a prior, kept for fixed objects) and its marker, if it has one."""

    known: KnownObject
    marker: MarkerSpec | None = None

    @property
    def name(self) -> str:
        return self.known.name


@dataclass(frozen=True, eq=False)
class PoseEstimate:
    """The objects with estimated poses, the names of those not found, and per-object details
    (views used, reprojection RMS in pixels, a service's score)."""

    objects: tuple[KnownObject, ...]
    missing: tuple[str, ...] = ()
    detail: dict[str, dict[str, object]] = field(default_factory=dict)


class PoseEstimator(Protocol):
    def estimate(self, capture: Capture, catalog: Sequence[CatalogObject]) -> PoseEstimate: ...


def load_catalog(capture_dir: str | os.PathLike[str]) -> tuple[CatalogObject, ...]:
    """The objects of `<dir>/objects/objects.json` with their optional "marker" entries."""
    known = load_known_objects(capture_dir)
    path = Path(capture_dir) / OBJECTS_DIR / OBJECTS_FILE
    if not known:
        return ()
    entries = {e.get("name"): e for e in json.loads(path.read_text(encoding="utf-8"))["objects"] if isinstance(e, dict)}
    out = []
    for obj in known:
        m = entries.get(obj.name, {}).get("marker")
        marker = None
        if m is not None:
            try:
                marker = MarkerSpec(str(m.get("dictionary", "DICT_4X4_50")), int(m["id"]), float(m["size_m"]),
                                    np.asarray(m.get("T_obj_marker", np.eye(4).tolist()), dtype=np.float64))
            except (KeyError, TypeError, ValueError, AttributeError) as exc:
                raise PoseEstimationError(f"{path}: object '{obj.name}': bad 'marker' entry ({type(exc).__name__}: {exc}); "
                                          "expected dictionary, id, size_m, T_obj_marker") from None
            except PoseEstimationError as exc:
                raise PoseEstimationError(f"{path}: object '{obj.name}': {exc}") from None
        out.append(CatalogObject(obj, marker))
    return tuple(out)


# ---------------------------------------------------------------------------- ArUco
class ArucoPoseEstimator:
    """Object poses from one ArUco marker each, seen in one or more calibrated views.

    max_rms_px: a refined pose whose corner reprojection RMS is above this is refused (missing)."""

    def __init__(self, max_rms_px: float = 3.0) -> None:
        self.max_rms_px = float(max_rms_px)

    def detect(self, capture: Capture, dictionary: str) -> dict[str, dict[int, np.ndarray]]:
        """camera -> marker id -> (4, 2) corner pixels, for one dictionary."""
        import cv2

        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary)), params)
        out: dict[str, dict[int, np.ndarray]] = {}
        for name in capture.camera_names:
            gray = cv2.cvtColor(capture.images[name], cv2.COLOR_RGB2GRAY)
            corners, ids, _ = detector.detectMarkers(gray)
            found = {}
            if ids is not None:
                for c, i in zip(corners, ids.reshape(-1)):
                    found[int(i)] = c.reshape(4, 2).astype(np.float64)
            out[name] = found
        return out

    def estimate(self, capture: Capture, catalog: Sequence[CatalogObject]) -> PoseEstimate:
        detections: dict[str, dict[str, dict[int, np.ndarray]]] = {}
        objects, missing, detail = [], [], {}
        for entry in catalog:
            if entry.known.fixed:
                objects.append(entry.known)
                continue
            if entry.marker is None:
                missing.append(entry.name)
                detail[entry.name] = {"why": "no marker in its objects.json entry"}
                continue
            m = entry.marker
            if m.dictionary not in detections:
                detections[m.dictionary] = self.detect(capture, m.dictionary)
            views = {cam: found[m.marker_id] for cam, found in detections[m.dictionary].items() if m.marker_id in found}
            if not views:
                missing.append(entry.name)
                detail[entry.name] = {"why": f"marker {m.marker_id} seen in no view"}
                continue
            T_world_marker, rms = self._fit(capture, views, m.size_m)
            if rms > self.max_rms_px:
                missing.append(entry.name)
                detail[entry.name] = {"why": f"reprojection RMS {rms:.2f} px above {self.max_rms_px:g}", "views": sorted(views)}
                continue
            T_world_obj = T_world_marker @ np.linalg.inv(m.T_obj_marker)
            k = entry.known
            objects.append(KnownObject(k.name, k.category, k.mesh_obj, T_world_obj, k.fixed))
            detail[entry.name] = {"views": sorted(views), "rms_px": rms}
        return PoseEstimate(tuple(objects), tuple(missing), detail)

    def _fit(self, capture: Capture, views: dict[str, np.ndarray], size_m: float) -> tuple[np.ndarray, float]:
        import cv2
        from scipy.optimize import least_squares

        h = size_m / 2
        corners_marker = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], dtype=np.float64)
        # start from the view where the marker looks largest
        best = max(views, key=lambda c: cv2.contourArea(views[c].astype(np.float32)))
        cam = capture.rig[best]
        ok, rvec, tvec = cv2.solvePnP(corners_marker, views[best], cam.K, cam.dist if cam.dist.size else None,
                                      flags=cv2.SOLVEPNP_IPPE_SQUARE)
        if not ok:
            raise PoseEstimationError(f"camera '{best}': square PnP failed on the marker")
        R_cam_marker, _ = cv2.Rodrigues(rvec)
        T_world_marker = cam.T_world_cam @ T_from_R_t(R_cam_marker, tvec.reshape(3))
        r0, _ = cv2.Rodrigues(T_world_marker[:3, :3])
        x0 = np.concatenate([r0.reshape(3), T_world_marker[:3, 3]])

        def residual(x: np.ndarray) -> np.ndarray:
            R, _ = cv2.Rodrigues(x[:3])
            pts_world = corners_marker @ R.T + x[3:]
            res = []
            for name, uv in views.items():
                c = capture.rig[name]
                T_cam_world = np.linalg.inv(c.T_world_cam)
                rv, _ = cv2.Rodrigues(T_cam_world[:3, :3])
                proj, _ = cv2.projectPoints(pts_world, rv, T_cam_world[:3, 3], c.K, c.dist if c.dist.size else None)
                res.append((proj.reshape(4, 2) - uv).ravel())
            return np.concatenate(res)

        sol = least_squares(residual, x0, method="lm")
        R, _ = cv2.Rodrigues(sol.x[:3])
        rms = float(np.sqrt(np.mean(sol.fun.reshape(-1, 2) ** 2 @ np.ones(2))))
        return T_from_R_t(R, sol.x[3:]), rms


# ---------------------------------------------------------------------------- HTTP service
class HttpPoseEstimator:
    """Poses from an external estimator service at `url` (see the module docstring for the
    request and the answer). `camera`: the view to send (default: the first with depth, else the
    first)."""

    def __init__(self, url: str, camera: str | None = None, timeout_s: float = 60.0) -> None:
        self.url, self.camera, self.timeout_s = url, camera, float(timeout_s)

    def estimate(self, capture: Capture, catalog: Sequence[CatalogObject]) -> PoseEstimate:
        name = self.camera or next((n for n in capture.camera_names if n in capture.depth), capture.camera_names[0])
        if name not in capture.rig:
            raise PoseEstimationError(f"pose service: camera {name!r} is not in the capture (has {', '.join(capture.camera_names)})")
        cam = capture.rig[name]
        rgb_b64 = _b64(_png(capture.images[name]))
        depth_b64 = _b64(_npy(capture.depth[name])) if name in capture.depth else None
        objects, missing, detail = [], [], {}
        for entry in catalog:
            k = entry.known
            if k.fixed:
                objects.append(k)
                continue
            ply = k.mesh_obj.export(file_type="ply")
            request = {"object": k.name, "mesh_ply_b64": _b64(ply if isinstance(ply, bytes) else ply.encode()), "camera": name,
                       "K": cam.K.tolist(), "dist": cam.dist.tolist(), "width": cam.width, "height": cam.height,
                       "rgb_png_b64": rgb_b64, "depth_npy_b64": depth_b64}
            answer = self._post(request)
            if answer.get("found") is False:
                missing.append(k.name)
                detail[k.name] = {"why": "the service did not find it", "camera": name}
                continue
            try:
                T_cam_obj = np.asarray(answer["T_cam_obj"], dtype=np.float64)
                T_world_obj = cam.T_world_cam @ T_cam_obj
                objects.append(KnownObject(k.name, k.category, k.mesh_obj, T_world_obj, k.fixed))
            except (KeyError, TypeError, ValueError) as exc:
                raise PoseEstimationError(f"pose service {self.url}: object '{k.name}': the answer has no usable "
                                          f"T_cam_obj 4x4 ({type(exc).__name__}: {exc})") from None
            except Exception as exc:  # KnownObjectsError for a matrix that is not a rigid transform
                raise PoseEstimationError(f"pose service {self.url}: object '{k.name}': {exc}") from None
            detail[k.name] = {"camera": name, "score": answer.get("score")}
        return PoseEstimate(tuple(objects), tuple(missing), detail)

    def _post(self, request: dict) -> dict:
        data = json.dumps(request).encode()
        req = urllib.request.Request(self.url, data=data, headers={"Content-Type": "application/json"}, method="POST")
        try:
            with urllib.request.urlopen(req, timeout=self.timeout_s) as resp:
                body = resp.read()
        except urllib.error.HTTPError as exc:
            raise PoseEstimationError(f"pose service {self.url}: HTTP {exc.code}: {exc.read()[:200]!r}") from None
        except (urllib.error.URLError, OSError) as exc:
            raise PoseEstimationError(f"pose service {self.url}: cannot reach it: {exc}") from None
        try:
            answer = json.loads(body)
        except json.JSONDecodeError:
            raise PoseEstimationError(f"pose service {self.url}: the answer is not JSON: {body[:200]!r}") from None
        if not isinstance(answer, dict):
            raise PoseEstimationError(f"pose service {self.url}: the answer must be a JSON object")
        return answer


def decode_request_mesh(request: dict) -> trimesh.Trimesh:
    """The mesh of a request (for services written in Python, and for tests)."""
    return trimesh.load(io.BytesIO(base64.b64decode(request["mesh_ply_b64"])), file_type="ply", force="mesh", process=False)


def _b64(data: bytes) -> str:
    return base64.b64encode(data).decode("ascii")


def _png(rgb: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(rgb, mode="RGB").save(buf, format="PNG", compress_level=1)
    return buf.getvalue()


def _npy(depth_m: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, np.asarray(depth_m, dtype=np.float32), allow_pickle=False)
    return buf.getvalue()
