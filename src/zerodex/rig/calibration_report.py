"""The calibration's report in its run folder: report.json (per camera and per image: corners,
reprojection RMS), report.md (the same as tables), and pictures of every detection with its
corners reprojected by the calibrated rig (detections/<camera>/<frame>.png, detections.png).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from zerodex.atomic import write_json_atomic, write_text_atomic
from zerodex.capture import save_png
from zerodex.contact_sheet import contact_sheet
from zerodex.rig.calibrate import CalibrationResult

#: Colours (RGB) of detected corners (circles) and reprojected corners (crosses).
DETECTED_RGB = (40, 220, 60)
REPROJECTED_RGB = (255, 40, 40)


def detection_picture(image: np.ndarray, detected_uv_px: np.ndarray, reprojected_uv_px: np.ndarray | None, label: str = "") -> np.ndarray:
    """(H, W, 3) uint8 copy of `image` with detected corners as green circles and reprojected
    corners as red crosses (the residual exaggerated 10 times as a red line from the detection)."""
    import cv2

    out = np.ascontiguousarray(image.copy() if image.ndim == 3 else np.repeat(image[:, :, None], 3, axis=2))
    radius = max(3, round(out.shape[1] / 250))
    for i, (u, v) in enumerate(detected_uv_px):
        c = (int(round(u)), int(round(v)))
        cv2.circle(out, c, radius, DETECTED_RGB, 1, cv2.LINE_AA)
        if reprojected_uv_px is not None:
            p = reprojected_uv_px[i]
            q = (int(round(p[0])), int(round(p[1])))
            cv2.drawMarker(out, q, REPROJECTED_RGB, cv2.MARKER_CROSS, 2 * radius, 1)
            tip = (int(round(u + 10 * (p[0] - u))), int(round(v + 10 * (p[1] - v))))
            cv2.line(out, c, tip, REPROJECTED_RGB, 1, cv2.LINE_AA)
    if label:
        cv2.putText(out, label, (8, out.shape[0] - 10), cv2.FONT_HERSHEY_SIMPLEX, max(0.5, out.shape[1] / 1600), (255, 255, 0), 1, cv2.LINE_AA)
    return out


def write_calibration_report(result: CalibrationResult, images: dict[str, dict[str, np.ndarray]], folder: str | Path,
                             sheet_width_px: int = 2400) -> list[Path]:
    """Write report.json, report.md, detections/<camera>/<frame>.png and detections.png under `folder`."""
    root = Path(folder)
    written = [write_json_atomic(root / "report.json", _json_safe(result.summary())), write_text_atomic(root / "report.md", report_markdown(result))]
    tiles: dict[str, np.ndarray] = {}
    for (cam, frame), det in sorted(result.detections.items()):
        rep = next(r for r in result.images if r.camera == cam and r.frame == frame)
        pic = detection_picture(images[cam][frame], det.uv_px, result.reprojected_px.get((cam, frame)),
                                f"{cam}/{frame}: {rep.corners} corners, RMS {rep.rms_px:.2f} px")
        written.append(save_png(root / "detections" / cam / f"{frame}.png", pic))
        tiles[f"{cam}/{frame}"] = pic
    if tiles:
        cols = max(1, len(result.rig))
        sheet = contact_sheet(tiles, columns=cols, max_width_px=sheet_width_px,
                              title=f"detections (green) and reprojections (red, residual x10): RMS {result.rms_px:.3f} px")
        written.append(save_png(root / "detections.png", sheet))
    return written


def report_markdown(result: CalibrationResult) -> str:
    lines = [
        "# Calibration report",
        "",
        f"Overall reprojection RMS after bundle adjustment: **{result.rms_px:.3f} px**; world frame: board placement "
        f"`{result.world_frame}`; reference camera: `{result.reference_camera}`.",
        "",
        "| camera | images | with board | corners | intrinsics RMS (px) | RMS after BA (px) | fx | fy | cx | cy | centre (world, m) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in result.cameras:
        cam = result.rig[c.camera]
        centre = ", ".join(f"{x:+.4f}" for x in cam.center_world)
        lines.append(f"| {c.camera} | {c.images} | {c.images_detected} | {c.corners} | {c.intrinsics_rms_px:.3f} | {c.rms_px:.3f} | "
                     f"{cam.K[0, 0]:.1f} | {cam.K[1, 1]:.1f} | {cam.K[0, 2]:.1f} | {cam.K[1, 2]:.1f} | {centre} |")
    lines += ["", "| camera | frame | corners | RMS (px) | max (px) |", "|---|---|---|---|---|"]
    for r in sorted(result.images, key=lambda r: (r.camera, r.frame)):
        rms = "no board" if r.corners == 0 else f"{r.rms_px:.3f}"
        mx = "" if r.corners == 0 else f"{r.max_px:.3f}"
        lines.append(f"| {r.camera} | {r.frame} | {r.corners} | {rms} | {mx} |")
    return "\n".join(lines) + "\n"


def _json_safe(obj):
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, (np.floating, np.integer)):
        return _json_safe(obj.item())
    return obj
