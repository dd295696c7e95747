"""Per-view overlays of a grounding result: the VLM's 2D answers and the reprojected 3D keypoints.

On each view: a cross where the VLM answered, a filled ring where the lifted world point
projects, a line between them (the reprojection error), the affordance box, and a legend.
"""

from __future__ import annotations

import cv2
import numpy as np

from zerodex.geometry.camera import Camera

#: RGB colour per point label.
LABEL_COLOURS: dict[str, tuple[int, int, int]] = {
    "GRASP": (230, 40, 40),
    "FUNCTIONAL_TIP": (255, 150, 0),
    "APPLY_ACTION": (220, 0, 220),
    "WAYPOINT": (30, 110, 255),
    "TARGET_BODY_REF": (0, 190, 190),
}
BOX_COLOUR = (40, 220, 60)


def keypoint_colour(label: str) -> tuple[int, int, int]:
    return LABEL_COLOURS.get(label, (250, 250, 250))


def draw_view_overlay(
    image: np.ndarray,
    camera: Camera,
    keypoints: list[tuple[str, str, tuple[float, float] | None, np.ndarray | None, str]],
    box_yx_1000: tuple[float, float, float, float] | None = None,
    title: str = "",
) -> np.ndarray:
    """Draw `keypoints` [(name, label, answer [y, x] 0..1000 or None, point_world (3,) or None, method)].

    Returns a new (H, W, 3) uint8 RGB image.
    """
    out = np.ascontiguousarray(image).copy()
    s = max(1.0, camera.diagonal_px / 800.0)
    thick = max(1, int(round(2 * s)))
    if box_yx_1000 is not None:
        y1, x1, y2, x2 = box_yx_1000
        (u1, v1), (u2, v2) = camera.yx_1000_to_pixels(np.array([[y1, x1], [y2, x2]]))
        cv2.rectangle(out, (int(round(u1)), int(round(v1))), (int(round(u2)), int(round(v2))), BOX_COLOUR, thick, cv2.LINE_AA)
    legend = []
    for name, label, answer, point_world, method in keypoints:
        colour = keypoint_colour(label)
        uv_answer = None
        if answer is not None:
            uv_answer = camera.yx_1000_to_pixels(np.array(answer, dtype=float).reshape(1, 2))[0]
            _cross(out, uv_answer, colour, int(8 * s), thick)
        if point_world is not None:
            proj = camera.project(np.asarray(point_world, dtype=float).reshape(1, 3))
            if proj.in_image[0]:
                uv = proj.uv_px[0]
                if uv_answer is not None:
                    cv2.line(out, _px(uv_answer), _px(uv), colour, 1, cv2.LINE_AA)
                cv2.circle(out, _px(uv), int(6 * s), (0, 0, 0), thick + 2, cv2.LINE_AA)
                cv2.circle(out, _px(uv), int(6 * s), colour, thick, cv2.LINE_AA)
        state = "no answer" if answer is None else "answer"
        legend.append((f"{label.lower()} [{method}] ({state})", colour))
    _legend(out, legend, title, s)
    return out


def _px(uv: np.ndarray) -> tuple[int, int]:
    return int(round(float(uv[0]))), int(round(float(uv[1])))


def _cross(img: np.ndarray, uv: np.ndarray, colour: tuple[int, int, int], r: int, thick: int) -> None:
    u, v = _px(uv)
    for du, dv in ((r, r), (r, -r)):
        cv2.line(img, (u - du, v - dv), (u + du, v + dv), (0, 0, 0), thick + 2, cv2.LINE_AA)
        cv2.line(img, (u - du, v - dv), (u + du, v + dv), colour, thick, cv2.LINE_AA)


def _legend(img: np.ndarray, rows: list[tuple[str, tuple[int, int, int]]], title: str, s: float) -> None:
    scale = 0.45 * s
    line_h = int(18 * s)
    lines = ([(title, (255, 255, 255))] if title else []) + rows
    lines.append(("x = VLM answer, o = lifted 3D point", (220, 220, 220)))
    width = max(cv2.getTextSize(t, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)[0][0] for t, _ in lines) + int(12 * s)
    height = line_h * len(lines) + int(8 * s)
    region = img[:height, :width]
    region[:] = (region * 0.35).astype(np.uint8)
    for i, (text, colour) in enumerate(lines):
        cv2.putText(img, text, (int(6 * s), int((i + 1) * line_h)), cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv2.LINE_AA)
