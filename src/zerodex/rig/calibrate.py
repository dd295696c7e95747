"""Multi-camera ChArUco calibration: intrinsics per camera, extrinsics chained over co-visible board
placements, a joint bundle adjustment, and the world frame set by one board placement on the table.

Input: images of the board at several placements, each placement seen by the cameras at the same
moment (the board does not move between the cameras' shots). `calibrate_rig` takes the images in
memory; `load_calibration_images` reads them from a folder (layouts in its docstring).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from zerodex.geometry.camera import Camera
from zerodex.geometry.errors import RigError
from zerodex.geometry.rig import Rig, StereoPair
from zerodex.geometry.se3 import invert
from zerodex.rig.board import BoardDetection, BoardSpec, CharucoTarget
from zerodex.rig.bundle import BundleResult, CameraModel, Observation, bundle_adjust
from zerodex.rig.errors import RigCalibrationError

#: Image file suffixes read from a calibration folder.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
#: Distortion models: OpenCV coefficients estimated (the rest fixed at zero).
DistortionModel = Literal["none", "radial", "radtan", "full"]
_DIST_COUNT = {"none": 0, "radial": 4, "radtan": 4, "full": 5}
#: Fewest detected board views a camera needs for its own intrinsics.
MIN_VIEWS_FOR_INTRINSICS = 3
#: After a first adjustment, corners whose residual exceeds this many times the median residual
#: (and OUTLIER_MIN_PX) are left out of the final one: a mislocated corner at a grazing view.
OUTLIER_FACTOR = 6.0
OUTLIER_MIN_PX = 1.0
#: Views whose rotation differs more than this from the best view's are left out of a pose average.
POSE_AVERAGE_OUTLIER_DEG = 10.0


@dataclass(frozen=True, eq=False)
class ImageReport:
    """One image: camera, frame (board placement), corners detected, reprojection RMS after the
    bundle adjustment (px; NaN when the image had no usable detection), and the corners left out of
    the final adjustment as outliers (their residuals are in `max_px`, not in `rms_px`)."""

    camera: str
    frame: str
    corners: int
    rms_px: float
    max_px: float
    rejected: int = 0


@dataclass(frozen=True, eq=False)
class CameraReport:
    """One camera: images with a detection (of those given), corners, the single-camera RMS of
    `cv2.calibrateCamera` and the RMS after the joint bundle adjustment (px)."""

    camera: str
    images: int
    images_detected: int
    corners: int
    intrinsics_rms_px: float
    rms_px: float


@dataclass(frozen=True, eq=False)
class CalibrationResult:
    """The calibrated rig (world frame on the table), the board placements `T_world_board` (frame
    name -> 4x4), the reports, the detections ((camera, frame) -> BoardDetection) and residuals."""

    rig: Rig
    T_world_board: dict[str, np.ndarray]
    cameras: tuple[CameraReport, ...]
    images: tuple[ImageReport, ...]
    detections: dict[tuple[str, str], BoardDetection]
    reprojected_px: dict[tuple[str, str], np.ndarray]
    world_frame: str
    reference_camera: str
    rms_px: float
    bundle: BundleResult

    def summary(self) -> dict:
        """A JSON-able summary (what report.json holds)."""
        return {
            "rms_px": self.rms_px,
            "world_frame": self.world_frame,
            "reference_camera": self.reference_camera,
            "cameras": [vars(c) for c in self.cameras],
            "images": [vars(i) for i in self.images],
            "T_world_board": {k: v.tolist() for k, v in self.T_world_board.items()},
            "bundle": {"success": self.bundle.success, "evaluations": self.bundle.iterations, "message": self.bundle.message},
        }


def load_calibration_images(folder: str | os.PathLike[str]) -> dict[str, dict[str, Path]]:
    """camera -> frame -> image path, from either layout:

    - `FOLDER/<camera>/<frame>.png` (or .jpg ...): one folder per camera, the same frame names in
      every camera folder for the shots taken together (multical's layout);
    - `FOLDER/<frame>/images/<camera>.png`: one capture folder per board placement, as
      `zerodex capture` writes them.
    """
    root = Path(folder)
    if not root.is_dir():
        raise RigCalibrationError(f"{root}: not a folder of calibration images")
    subdirs = sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))
    out: dict[str, dict[str, Path]] = {}
    if subdirs and all((p / "images").is_dir() for p in subdirs):
        for frame_dir in subdirs:
            for img in sorted((frame_dir / "images").iterdir()):
                if img.suffix.lower() in IMAGE_SUFFIXES:
                    out.setdefault(img.stem, {})[frame_dir.name] = img
    else:
        for cam_dir in subdirs:
            frames = {p.stem: p for p in sorted(cam_dir.iterdir()) if p.suffix.lower() in IMAGE_SUFFIXES}
            if frames:
                out[cam_dir.name] = frames
    if not out:
        raise RigCalibrationError(
            f"{root}: no images found (expected FOLDER/<camera>/<frame>.png or FOLDER/<frame>/images/<camera>.png)"
        )
    return out


def read_image(path: Path) -> np.ndarray:
    """(H, W, 3) uint8 RGB from an image file; a typed error names the file when it cannot be read."""
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise RigCalibrationError(f"{path}: cannot read as an image")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def detect_images(
    images: dict[str, dict[str, np.ndarray]], target: CharucoTarget
) -> tuple[dict[tuple[str, str], BoardDetection], dict[str, tuple[int, int]], dict[str, tuple[str, ...]]]:
    """Detections ((camera, frame) -> BoardDetection, only where the board was found), the image
    size (width, height) per camera, and the frames given per camera (detected or not)."""
    detections: dict[tuple[str, str], BoardDetection] = {}
    sizes: dict[str, tuple[int, int]] = {}
    counts: dict[str, tuple[str, ...]] = {}
    for cam, frames in images.items():
        counts[cam] = tuple(sorted(frames))
        for frame, img in frames.items():
            h, w = img.shape[:2]
            if sizes.setdefault(cam, (w, h)) != (w, h):
                raise RigCalibrationError(f"camera '{cam}': frame '{frame}' is {w}x{h}, other images of the camera {sizes[cam][0]}x{sizes[cam][1]}")
            det = target.detect(img)
            if det is not None:
                detections[(cam, frame)] = det
    return detections, sizes, counts


def calibrate_rig(
    images: dict[str, dict[str, np.ndarray]],
    board: BoardSpec,
    world_frame: str | None = None,
    distortion: DistortionModel = "radtan",
    refine_intrinsics: bool = True,
    stereo_pairs: tuple[StereoPair, ...] = (),
    initial_intrinsics: dict[str, Camera] | None = None,
) -> CalibrationResult:
    """Calibrate a rig from board images: camera -> frame -> (H, W, 3) RGB uint8.

    world_frame: the frame whose board placement defines the world (the board lies on the table as
    `board.world` says); default `board.world.image`, else a frame named 'world', else the first
    frame (sorted) that two cameras or more see. `initial_intrinsics` (camera name -> Camera) skips
    the per-camera intrinsics for the cameras it names (they are still refined unless
    `refine_intrinsics` is False).
    """
    target = CharucoTarget.from_spec(board)
    detections, sizes, counts = detect_images(images, target)
    return calibrate_from_detections(
        detections, sizes, counts, target, world_frame, distortion, refine_intrinsics, stereo_pairs, initial_intrinsics
    )


def calibrate_from_detections(
    detections: dict[tuple[str, str], BoardDetection],
    sizes: dict[str, tuple[int, int]],
    counts: dict[str, tuple[str, ...]],
    target: CharucoTarget,
    world_frame: str | None = None,
    distortion: DistortionModel = "radtan",
    refine_intrinsics: bool = True,
    stereo_pairs: tuple[StereoPair, ...] = (),
    initial_intrinsics: dict[str, Camera] | None = None,
) -> CalibrationResult:
    """`calibrate_rig` after detection (see there)."""
    if distortion not in _DIST_COUNT:
        raise RigCalibrationError(f"unknown distortion model {distortion!r} (known: {', '.join(_DIST_COUNT)})")
    cam_names = list(sizes)
    frame_names = sorted({f for (_, f) in detections})
    if not frame_names:
        raise RigCalibrationError("the board was not found in any image (check the board file: size, dictionary, legacy_pattern)")
    for cam in cam_names:
        if not any(c == cam for (c, _) in detections):
            raise RigCalibrationError(f"camera '{cam}': the board was found in none of its {len(counts.get(cam, ()))} image(s)")

    # 1. intrinsics per camera, and the board pose in every view
    models: dict[str, CameraModel] = {}
    intr_rms: dict[str, float] = {}
    T_cam_board: dict[tuple[str, str], np.ndarray] = {}
    for cam in cam_names:
        views = [(f, detections[(cam, f)]) for f in frame_names if (cam, f) in detections]
        given = (initial_intrinsics or {}).get(cam)
        if given is not None:
            dist = np.zeros(_DIST_COUNT[distortion])
            dist[: min(dist.size, given.dist.size)] = given.dist[: dist.size]
            models[cam] = CameraModel(given.K.copy(), dist)
            intr_rms[cam] = float("nan")
        else:
            if len(views) < MIN_VIEWS_FOR_INTRINSICS:
                raise RigCalibrationError(
                    f"camera '{cam}': the board was found in {len(views)} image(s); its intrinsics need at least "
                    f"{MIN_VIEWS_FOR_INTRINSICS} views at different tilts (or give its intrinsics)"
                )
            models[cam], intr_rms[cam] = _intrinsics(cam, views, sizes[cam], target, distortion)
        for f, det in views:
            T_cam_board[(cam, f)] = _board_pose(det, models[cam], target)

    # 2. the pose graph: cameras and placements chained over co-visible views
    reference = max(cam_names, key=lambda c: (sum(1 for (cc, _) in detections if cc == c), -cam_names.index(c)))
    T_ref_cam, T_ref_board = _chain_poses(cam_names, frame_names, T_cam_board, detections, reference)

    # 3. bundle adjustment
    cam_index = {c: i for i, c in enumerate(cam_names)}
    frame_index = {f: i for i, f in enumerate(frame_names)}
    obs_keys = [(c, f) for c in cam_names for f in frame_names if (c, f) in detections]
    observations = [
        Observation(cam_index[c], frame_index[f], target.corners_board_m[detections[(c, f)].ids], detections[(c, f)].uv_px)
        for c, f in obs_keys
    ]
    result = bundle_adjust(
        np.stack([invert(T_ref_cam[c]) for c in cam_names]),
        np.stack([T_ref_board[f] for f in frame_names]),
        [models[c] for c in cam_names],
        observations,
        reference=cam_index[reference],
        refine_intrinsics=refine_intrinsics,
    )

    # 3b. one round of outlier rejection, then the final adjustment from the first one's values
    norms = np.linalg.norm(result.residuals_px, axis=1)
    keep = norms <= max(OUTLIER_MIN_PX, OUTLIER_FACTOR * float(np.median(norms)))
    if not keep.all():
        kept_obs = []
        for i, o in enumerate(observations):
            m = keep[result.observation_of_point == i]
            kept_obs.append(Observation(o.camera, o.frame, o.points_board_m[m], o.uv_px[m]))
        first = result
        result = bundle_adjust(first.T_cam_ref, first.T_ref_board, list(first.cameras), [o for o in kept_obs if len(o.uv_px)],
                               reference=cam_index[reference], refine_intrinsics=refine_intrinsics)
    # residuals of every detected corner (kept or not) under the final values
    all_res = _residuals_all(result, observations)

    # 4. the world frame from one placement
    world = world_frame or target.spec.world.image
    if world is None:
        world = "world" if "world" in frame_names else frame_names[0]
    if world not in frame_index:
        raise RigCalibrationError(f"world frame '{world}': no image of that board placement has a detection (frames: {', '.join(frame_names)})")
    T_world_ref = target.spec.world.T_world_board() @ invert(result.T_ref_board[frame_index[world]])
    cameras = []
    for c in cam_names:
        m = result.cameras[cam_index[c]]
        w, h = sizes[c]
        T_world_cam = T_world_ref @ invert(result.T_cam_ref[cam_index[c]])
        try:
            cameras.append(Camera(c, m.K, w, h, _orthonormal(T_world_cam), m.dist))
        except RigError as exc:
            raise RigCalibrationError(f"calibration of camera '{c}' gave an invalid camera: {exc}") from None
    rig = Rig(tuple(cameras), tuple(p for p in stereo_pairs if p.left in cam_index and p.right in cam_index), "<calibration>")

    # 5. reports
    image_reports = []
    reprojected: dict[tuple[str, str], np.ndarray] = {}
    for i, (c, f) in enumerate(obs_keys):
        r = all_res[i]
        k = keep[_corner_slice(observations, i)] if not keep.all() else np.ones(len(r), bool)
        reprojected[(c, f)] = detections[(c, f)].uv_px + r
        rms = float(np.sqrt(np.mean(np.sum(r[k] ** 2, axis=1)))) if k.any() else float("nan")
        image_reports.append(ImageReport(c, f, int(k.sum()), rms, float(np.max(np.linalg.norm(r, axis=1))), int((~k).sum())))
    for c in cam_names:
        for f in counts.get(c, ()):
            if (c, f) not in detections:
                image_reports.append(ImageReport(c, f, 0, float("nan"), float("nan")))
    cam_reports = []
    point_cam = np.array([o.camera for o in _kept(observations, keep)])[result.observation_of_point]
    for c in cam_names:
        mask = point_cam == cam_index[c]
        cam_reports.append(CameraReport(c, len(counts.get(c, ())), sum(1 for (cc, _) in obs_keys if cc == c), int(mask.sum()), intr_rms[c], result.rms_px(mask)))
    T_world_board = {f: T_world_ref @ result.T_ref_board[frame_index[f]] for f in frame_names}
    return CalibrationResult(rig, T_world_board, tuple(cam_reports), tuple(image_reports), detections, reprojected,
                             world, reference, result.rms_px(), result)


# ---------------------------------------------------------------------------- private
def _corner_slice(observations: list[Observation], i: int) -> np.ndarray:
    """Slice of observation `i`'s corners in the flattened corner order of all observations."""
    start = sum(len(o.uv_px) for o in observations[:i])
    return np.arange(start, start + len(observations[i].uv_px))


def _kept(observations: list[Observation], keep: np.ndarray) -> list[Observation]:
    """The observations the final adjustment used, in its order (those with a corner left)."""
    out = []
    for i, o in enumerate(observations):
        if keep[_corner_slice(observations, i)].any():
            out.append(o)
    return out


def _residuals_all(result: BundleResult, observations: list[Observation]) -> list[np.ndarray]:
    """(K, 2) residual of every corner of every observation under the adjusted cameras and boards."""
    from zerodex.rig.bundle import project_cam

    out = []
    for o in observations:
        T = result.T_cam_ref[o.camera] @ result.T_ref_board[o.frame]
        p = o.points_board_m @ T[:3, :3].T + T[:3, 3]
        m = result.cameras[o.camera]
        intr = np.tile(np.concatenate([[m.K[0, 0], m.K[1, 1], m.K[0, 2], m.K[1, 2]], m.dist]), (len(p), 1))
        out.append(project_cam(p, intr) - o.uv_px)
    return out


def _intrinsics(cam: str, views, size: tuple[int, int], target: CharucoTarget, distortion: str) -> tuple[CameraModel, float]:
    import cv2

    obj = [target.corners_board_m[d.ids].astype(np.float32) for _, d in views]
    img = [d.uv_px.astype(np.float32) for _, d in views]
    flags = cv2.CALIB_FIX_K3 if distortion in ("radtan", "radial") else 0
    if distortion == "radial":
        flags |= cv2.CALIB_ZERO_TANGENT_DIST
    if distortion == "none":
        flags |= cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST
    try:
        rms, K, dist, _, _ = cv2.calibrateCamera(obj, img, size, None, None, flags=flags)
    except cv2.error as exc:
        raise RigCalibrationError(f"camera '{cam}': cv2.calibrateCamera failed: {str(exc).strip().splitlines()[-1]}") from None
    n = _DIST_COUNT[distortion]
    return CameraModel(np.asarray(K, dtype=np.float64), np.asarray(dist, dtype=np.float64).reshape(-1)[:n].copy()), float(rms)


def _board_pose(det: BoardDetection, model: CameraModel, target: CharucoTarget) -> np.ndarray:
    """4x4 T_cam_board of one view: planar PnP (IPPE), then Levenberg-Marquardt."""
    import cv2

    obj = target.corners_board_m[det.ids]
    dist = model.dist if model.dist.size else None
    ok, rvec, tvec = cv2.solvePnP(obj, det.uv_px, model.K, dist, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        ok, rvec, tvec = cv2.solvePnP(obj, det.uv_px, model.K, dist, flags=cv2.SOLVEPNP_ITERATIVE)
    rvec, tvec = cv2.solvePnPRefineLM(obj, det.uv_px, model.K, dist, rvec, tvec)
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(rvec)[0]
    T[:3, 3] = tvec.reshape(3)
    return T


def _chain_poses(cams, frames, T_cam_board, detections, reference):
    """T_ref_cam per camera and T_ref_board per frame, placing alternately the frames seen by placed
    cameras and the cameras that see placed frames (each a weighted average over its views)."""
    T_ref_cam = {reference: np.eye(4)}
    T_ref_board: dict[str, np.ndarray] = {}
    changed = True
    while changed:
        changed = False
        for f in frames:
            if f in T_ref_board:
                continue
            cands = [(T_ref_cam[c] @ T_cam_board[(c, f)], len(detections[(c, f)])) for c in T_ref_cam if (c, f) in T_cam_board]
            if cands:
                T_ref_board[f] = _average_poses(cands)
                changed = True
        for c in cams:
            if c in T_ref_cam:
                continue
            cands = [(T_ref_board[f] @ invert(T_cam_board[(c, f)]), len(detections[(c, f)])) for f in T_ref_board if (c, f) in T_cam_board]
            if cands:
                T_ref_cam[c] = _average_poses(cands)
                changed = True
    lonely = [c for c in cams if c not in T_ref_cam]
    if lonely:
        raise RigCalibrationError(
            f"camera(s) {', '.join(repr(c) for c in lonely)} share no board placement with camera '{reference}' "
            "(directly or through other cameras): take images where they see the board together with the others"
        )
    return T_ref_cam, T_ref_board


def _average_poses(cands: list[tuple[np.ndarray, int]]) -> np.ndarray:
    """Weighted chordal mean of rotations and mean of translations, views far from the best one left out."""
    best = max(cands, key=lambda c: c[1])[0]
    kept = []
    for T, w in cands:
        cos = (np.trace(best[:3, :3].T @ T[:3, :3]) - 1.0) / 2.0
        if np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))) <= POSE_AVERAGE_OUTLIER_DEG:
            kept.append((T, w))
    M = sum(w * T[:3, :3] for T, w in kept)
    U, _, Vt = np.linalg.svd(M)
    R = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    out = np.eye(4)
    out[:3, :3] = R
    out[:3, 3] = sum(w * T[:3, 3] for T, w in kept) / sum(w for _, w in kept)
    return out


def _orthonormal(T: np.ndarray) -> np.ndarray:
    U, _, Vt = np.linalg.svd(T[:3, :3])
    out = T.copy()
    out[:3, :3] = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    out[3] = [0.0, 0.0, 0.0, 1.0]
    return out
