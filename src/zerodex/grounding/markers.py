"""Numbered markers for ray voting: candidate 3D points drawn into a view so a VLM can pick them.

Each drawn candidate gets a ringed dot at its exact projected pixel and a boxed number placed next
to it so that no label covers another label or any dot; candidates that are off-image, behind the
camera or too crowded to label are left out, and the result says which were drawn and where. The
number shown is the candidate index unless `numbers` renumbers the markers (the Grounder's
re-ask of a view that declined shows other numbers, so a wrong fixation is not repeated).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from zerodex.geometry.camera import REFERENCE_DIAGONAL_PX, Camera
from zerodex.geometry.rays import RayCandidates
from zerodex.grounding.errors import MarkerError

#: Label directions tried around a dot, in order: right, upper right, up, upper left, left,
#: lower left, down, lower right (unit steps in image coordinates, v down).
_DIRECTIONS = ((1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1))


@dataclass(frozen=True)
class MarkerStyle:
    """Sizes of the marker drawing, stated for a 640x480 image and scaled with the image diagonal.

    dot_radius_px: radius of the filled dot; a white then a black ring surround it.
    font_scale / font_thickness: OpenCV Hershey simplex font of the numbers.
    label_pad_px: padding between a number and its box edge.
    min_spacing_px: dots closer than this to an already kept dot are thinned out.
    label_gap_px: clearance kept between a label box and any other label box or dot.
    ambiguity_margin_px: a label must be this much nearer its own dot than any other dot.
    max_markers: at most this many markers are drawn (lowest candidate indices first).
    """

    dot_radius_px: float = 3.0
    font_scale: float = 0.5
    font_thickness: int = 1
    label_pad_px: int = 2
    min_spacing_px: float = 16.0
    label_gap_px: float = 1.0
    ambiguity_margin_px: float = 3.0
    max_markers: int = 40
    dot_rgb: tuple[int, int, int] = (255, 32, 32)

    def __post_init__(self) -> None:
        for name in ("dot_radius_px", "font_scale", "min_spacing_px"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise MarkerError(f"MarkerStyle.{name} must be positive, got {value!r}")
        if self.max_markers < 1:
            raise MarkerError(f"MarkerStyle.max_markers must be at least 1, got {self.max_markers}")
        if self.font_thickness < 1 or self.label_pad_px < 0 or self.label_gap_px < 0:
            raise MarkerError(
                "MarkerStyle: font_thickness must be >= 1 and label_pad_px, label_gap_px >= 0, got "
                f"{self.font_thickness}, {self.label_pad_px}, {self.label_gap_px}"
            )


@dataclass(frozen=True)
class DrawnMarker:
    """One drawn candidate: its index, exact pixel, label box and the number shown.

    uv_px: (column, row) of the dot centre, the candidate's projection.
    label_box_px: (u0, v0, u1, v1) integer half-open bounds of the number's box.
    number: the number drawn in the box (None: the index itself).
    """

    index: int
    uv_px: tuple[float, float]
    label_box_px: tuple[int, int, int, int]
    number: int | None = None

    @property
    def shown(self) -> int:
        """The number the image shows for this candidate."""
        return self.index if self.number is None else self.number

    @property
    def label(self) -> str:
        return str(self.shown)


@dataclass(frozen=True, eq=False)
class MarkedView:
    """An image with numbered candidate markers, and which candidates were drawn or left out.

    image: (H, W, 3) uint8 RGB, a new array (the input is not modified).
    markers: drawn candidates, in increasing index order.
    omitted_outside: indices off-image or behind the camera.
    omitted_crowded: indices thinned out because they were within `min_spacing_px` of a kept dot,
        beyond `max_markers`, or had no free place for their label.
    """

    image: np.ndarray
    markers: tuple[DrawnMarker, ...]
    omitted_outside: tuple[int, ...]
    omitted_crowded: tuple[int, ...]

    @property
    def drawn_indices(self) -> tuple[int, ...]:
        return tuple(m.index for m in self.markers)

    def index_of_shown(self, number: int) -> int | None:
        """The candidate index drawn with `number`, or None when no marker shows that number."""
        return next((m.index for m in self.markers if m.shown == number), None)

    def marker(self, index: int) -> DrawnMarker:
        for m in self.markers:
            if m.index == index:
                return m
        raise MarkerError(f"candidate {index} was not drawn (drawn: {list(self.drawn_indices)})")


def scaled_style(style: MarkerStyle, width: int, height: int) -> MarkerStyle:
    """`style` with its sizes scaled from 640x480 to a width x height image (never below 640x480's)."""
    s = max(1.0, float(np.hypot(width, height)) / REFERENCE_DIAGONAL_PX)
    return MarkerStyle(
        dot_radius_px=style.dot_radius_px * s,
        font_scale=style.font_scale * s,
        font_thickness=max(1, int(round(style.font_thickness * s))),
        label_pad_px=int(round(style.label_pad_px * s)),
        min_spacing_px=style.min_spacing_px * s,
        label_gap_px=style.label_gap_px * s,
        ambiguity_margin_px=style.ambiguity_margin_px * s,
        max_markers=style.max_markers,
        dot_rgb=style.dot_rgb,
    )


def draw_candidates_in_view(
    image: np.ndarray,
    camera: Camera,
    candidates_world: np.ndarray,
    indices: np.ndarray | None = None,
    style: MarkerStyle | None = None,
) -> MarkedView:
    """Project (N, 3) world candidates into `camera` and draw them as numbered markers on `image`.

    `indices` (N,) are the numbers shown (default 0..N-1). Candidates behind the camera or off the
    image are left out. Sizes are scaled with the image diagonal (see `scaled_style`).
    """
    img = _check_image(image)
    if img.shape[:2] != (camera.height, camera.width):
        raise MarkerError(
            f"camera '{camera.name}': image is {img.shape[1]}x{img.shape[0]} but the camera is "
            f"{camera.width}x{camera.height}"
        )
    pts = np.asarray(candidates_world, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise MarkerError(f"camera '{camera.name}': candidates_world must have shape (N, 3), got {pts.shape}")
    proj = camera.project(pts)
    return draw_markers(img, proj.uv_px, indices=indices, valid=proj.in_image, style=style)


def draw_ray_candidates(
    image: np.ndarray, candidates: RayCandidates, view: str, style: MarkerStyle | None = None, numbers: np.ndarray | None = None
) -> MarkedView:
    """Draw `candidates` (from geometry.rays.ray_candidates) into view `view`, numbered by candidate
    index, or by `numbers` (K,) (see `draw_markers`).

    Uses the candidates' own projections and in-image flags for that view; `image` must be that view's.
    """
    k = candidates.view_index(view)
    return draw_markers(image, candidates.uv_px_per_view[k], valid=candidates.in_image[k], style=style, numbers=numbers)


def renumbering(n: int, seed: int) -> np.ndarray:
    """(n,) distinct numbers to show instead of the indices 0..n-1: a seeded shuffle of n..2n-1, so
    that no number of the first numbering reappears and the numbers say nothing of the depth order."""
    if n < 0:
        raise MarkerError(f"renumbering: n must be non-negative, got {n}")
    return n + np.random.default_rng(seed).permutation(n)


def draw_markers(
    image: np.ndarray,
    uv_px: np.ndarray,
    indices: np.ndarray | None = None,
    valid: np.ndarray | None = None,
    style: MarkerStyle | None = None,
    scale_with_image: bool = True,
    numbers: np.ndarray | None = None,
) -> MarkedView:
    """Draw candidates at (N, 2) pixels as numbered markers; see the module docstring.

    valid: (N,) bool, False for candidates to leave out (behind the camera); NaN pixels and pixels
        outside the image are left out as well.
    numbers: (N,) distinct integers drawn instead of the indices. Thinning and the order of label
        placement still follow the indices, so the same dots are kept; label boxes are sized for
        the number written, so a longer number may find no free slot where a shorter one did.
    Thinning rule (deterministic): candidates are visited in increasing index; one is kept when its
    dot is at least `min_spacing_px` from every kept dot and fewer than `max_markers` are kept.
    Labels are then placed in increasing index at the first free slot of 8 directions around the
    dot (right first, then anticlockwise); a slot is free when the box lies inside the image, keeps
    `label_gap_px` from every placed label and every kept dot's ring, and is at least
    `ambiguity_margin_px` nearer its own dot than any other dot. A candidate whose label finds no
    free slot is dropped (listed in `omitted_crowded`).
    """
    img = _check_image(image)
    height, width = img.shape[:2]
    uv = np.asarray(uv_px, dtype=np.float64)
    if uv.ndim != 2 or uv.shape[1] != 2:
        raise MarkerError(f"uv_px must have shape (N, 2), got {uv.shape}")
    n = uv.shape[0]
    idx = np.arange(n) if indices is None else np.asarray(indices)
    if idx.shape != (n,) or (n and not np.issubdtype(idx.dtype, np.integer)):
        raise MarkerError(f"indices must be (N,) = ({n},) integers, got shape {idx.shape} dtype {idx.dtype}")
    if len(set(idx.tolist())) != n:
        raise MarkerError(f"indices must be unique, got {idx.tolist()}")
    shown = idx if numbers is None else np.asarray(numbers)
    if shown.shape != (n,) or (n and not np.issubdtype(shown.dtype, np.integer)) or len(set(shown.tolist())) != n:
        raise MarkerError(f"numbers must be (N,) = ({n},) distinct integers, got {np.asarray(numbers).tolist()}")
    ok = np.ones(n, dtype=bool) if valid is None else np.asarray(valid, dtype=bool).reshape(-1)
    if ok.shape != (n,):
        raise MarkerError(f"valid must have shape ({n},), got {ok.shape}")
    st = style or MarkerStyle()
    if scale_with_image:
        st = scaled_style(st, width, height)

    finite = np.all(np.isfinite(uv), axis=1)
    with np.errstate(invalid="ignore"):
        inside = finite & (uv[:, 0] >= 0) & (uv[:, 0] <= width - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= height - 1)
    inside &= ok
    order = np.argsort(idx, kind="stable")
    outside = tuple(int(idx[i]) for i in order if not inside[i])

    kept: list[int] = []
    crowded: list[int] = []
    for i in order:
        if not inside[i]:
            continue
        if len(kept) >= st.max_markers:
            crowded.append(int(idx[i]))
            continue
        if kept and np.min(np.linalg.norm(uv[kept] - uv[i], axis=1)) < st.min_spacing_px:
            crowded.append(int(idx[i]))
            continue
        kept.append(int(i))

    font = cv2.FONT_HERSHEY_SIMPLEX
    ring_r = st.dot_radius_px + 2.0 * max(1.0, st.font_thickness)  # dot plus white and black rings
    dots = uv[kept] if kept else np.zeros((0, 2))
    boxes: list[tuple[int, int, int, int]] = []
    placed: list[tuple[int, tuple[int, int, int, int]]] = []
    for i in kept:
        label = str(int(shown[i]))
        (tw, th), base = cv2.getTextSize(label, font, st.font_scale, st.font_thickness)
        bw = tw + 2 * st.label_pad_px + 2
        bh = th + base + 2 * st.label_pad_px + 2
        box = _find_label_slot(
            uv[i], bw, bh, ring_r, st.label_gap_px, boxes, dots, width, height, st.ambiguity_margin_px
        )
        if box is None:
            crowded.append(int(idx[i]))
            continue
        boxes.append(box)
        placed.append((int(i), box))

    out = img.copy()
    color = tuple(int(c) for c in st.dot_rgb)
    line_w = max(1, st.font_thickness)
    for i, _ in placed:
        centre = _fixed(uv[i])
        cv2.circle(out, centre, int(round(ring_r * 16)), (0, 0, 0), -1, cv2.LINE_AA, 4)
        cv2.circle(out, centre, int(round((st.dot_radius_px + line_w) * 16)), (255, 255, 255), -1, cv2.LINE_AA, 4)
        cv2.circle(out, centre, int(round(st.dot_radius_px * 16)), color, -1, cv2.LINE_AA, 4)
    for i, box in placed:
        u0, v0, u1, v1 = box
        cv2.rectangle(out, (u0, v0), (u1 - 1, v1 - 1), (255, 255, 255), -1)
        cv2.rectangle(out, (u0, v0), (u1 - 1, v1 - 1), (0, 0, 0), 1)
        label = str(int(shown[i]))
        (tw, th), base = cv2.getTextSize(label, font, st.font_scale, st.font_thickness)
        org = (u0 + 1 + st.label_pad_px, v0 + 1 + st.label_pad_px + th)
        cv2.putText(out, label, org, font, st.font_scale, (0, 0, 0), st.font_thickness, cv2.LINE_AA)

    markers = tuple(
        DrawnMarker(index=int(idx[i]), uv_px=(float(uv[i, 0]), float(uv[i, 1])), label_box_px=box,
                    number=None if numbers is None else int(shown[i]))
        for i, box in sorted(placed, key=lambda p: int(idx[p[0]]))
    )
    return MarkedView(image=out, markers=markers, omitted_outside=outside, omitted_crowded=tuple(sorted(crowded)))


# --------------------------------------------------------------------------- private helpers
def _check_image(image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise MarkerError(f"image must be (H, W, 3) uint8 RGB, got shape {img.shape} dtype {img.dtype}")
    return img


def _fixed(uv: np.ndarray) -> tuple[int, int]:
    """A pixel as OpenCV fixed-point coordinates with 4 fractional bits (shift=4)."""
    return int(round(float(uv[0]) * 16)), int(round(float(uv[1]) * 16))


def _find_label_slot(
    uv: np.ndarray,
    bw: int,
    bh: int,
    ring_r: float,
    gap: float,
    boxes: list[tuple[int, int, int, int]],
    dots: np.ndarray,
    width: int,
    height: int,
    ambiguity_margin: float,
) -> tuple[int, int, int, int] | None:
    ring = ring_r + gap + 1.0
    for dx, dy in _DIRECTIONS:
        # The box edge (or corner) facing the dot sits `ring` away from the dot centre.
        cu = uv[0] + dx * (ring + bw / 2.0) if dx else uv[0]
        cv_ = uv[1] + dy * (ring + bh / 2.0) if dy else uv[1]
        u0 = int(np.floor(cu - bw / 2.0))
        v0 = int(np.floor(cv_ - bh / 2.0))
        box = (u0, v0, u0 + bw, v0 + bh)
        if box[0] < 0 or box[1] < 0 or box[2] > width or box[3] > height:
            continue
        if any(_boxes_overlap(box, other, gap) for other in boxes):
            continue
        dist = _box_dot_distances(box, dots)
        if np.any(dist < ring_r + gap):
            continue
        # Unambiguous: the own dot is clearly the nearest dot to the label.
        own = _box_dot_distances(box, uv[None, :])[0]
        others = dist[np.linalg.norm(dots - uv, axis=1) > 1e-9]
        if others.size and np.min(others) < own + ambiguity_margin:
            continue
        return box
    return None


def _boxes_overlap(a: tuple[int, int, int, int], b: tuple[int, int, int, int], gap: float) -> bool:
    return not (a[2] + gap <= b[0] or b[2] + gap <= a[0] or a[3] + gap <= b[1] or b[3] + gap <= a[1])


def _box_dot_distances(box: tuple[int, int, int, int], dots: np.ndarray) -> np.ndarray:
    """(K,) distance from each dot centre to the box (0 inside)."""
    if dots.shape[0] == 0:
        return np.zeros(0)
    # Pixel (u, v) covers [u - 0.5, u + 0.5]; the box covers [u0 - 0.5, u1 - 0.5] in continuous terms.
    lo = np.array([box[0] - 0.5, box[1] - 0.5])
    hi = np.array([box[2] - 0.5, box[3] - 0.5])
    nearest = np.clip(dots, lo, hi)
    return np.linalg.norm(dots - nearest, axis=1)
