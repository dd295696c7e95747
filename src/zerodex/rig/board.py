"""The ChArUco calibration board: its parameters (a small TOML file), OpenCV's board, detection.

Board frame (OpenCV's): origin at the outer corner of the first square, x along the printed rows
(image right), y down the printed columns (image down), z = x cross y, into the board (away from a
viewer who faces the print). A board lying face up on a table has its z pointing down.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from zerodex.rig.errors import RigCalibrationError

#: Fewest ChArUco corners a detection needs to count (a pose from fewer is unreliable).
MIN_CORNERS = 6


class WorldPlacement(BaseModel):
    """Where the board lies in the world frame when it defines that frame (one placement on the table).

    The world frame is z up: the board lies face up, its origin corner at `board_origin_world_m`, its
    x axis turned by `yaw_deg` about world z from world x; its y axis points along world -y (turned
    alike), since the board's z points down into the table.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    image: str | None = Field(default=None, description="The frame (image name) of that placement; default: a frame named 'world', else the first.")
    board_origin_world_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_deg: float = 0.0

    def T_world_board(self) -> np.ndarray:
        """4x4 pose of the board frame in the world for this placement."""
        c, s = math.cos(math.radians(self.yaw_deg)), math.sin(math.radians(self.yaw_deg))
        R_z = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        T = np.eye(4)
        T[:3, :3] = R_z @ np.diag([1.0, -1.0, -1.0])
        T[:3, 3] = self.board_origin_world_m
        return T


class BoardSpec(BaseModel):
    """A ChArUco board: squares across (x) and down (y), their sizes in metres, the ArUco dictionary."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    squares_x: int = Field(ge=2, le=100)
    squares_y: int = Field(ge=2, le=100)
    square_m: float = Field(gt=0.0, le=1.0)
    marker_m: float = Field(gt=0.0, le=1.0)
    dictionary: str = "DICT_4X4_50"
    legacy_pattern: bool = Field(default=False, description="Boards made by OpenCV before 4.6 or calib.io with an even number of rows.")
    world: WorldPlacement = Field(default_factory=WorldPlacement)

    @model_validator(mode="after")
    def _check(self) -> "BoardSpec":
        import cv2

        if self.marker_m >= self.square_m:
            raise ValueError(f"marker_m ({self.marker_m:g}) must be smaller than square_m ({self.square_m:g})")
        name = self.dictionary.upper()
        if not name.startswith("DICT_") or not hasattr(cv2.aruco, name):
            known = sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_") and n.upper() == n)
            raise ValueError(f"unknown ArUco dictionary {self.dictionary!r} (known: {', '.join(known)})")
        size = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name)).bytesList.shape[0]
        needed = (self.squares_x * self.squares_y) // 2
        if needed > size:
            raise ValueError(f"a {self.squares_x}x{self.squares_y} board needs {needed} markers; {self.dictionary} has {size}")
        return self

    @property
    def size_m(self) -> tuple[float, float]:
        """(width, height) of the chequered area, metres."""
        return self.squares_x * self.square_m, self.squares_y * self.square_m


def load_board(path: str | Path) -> BoardSpec:
    """A board from a TOML file (keys of `BoardSpec`, optional `[world]` table); errors name the file."""
    p = Path(path)
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RigCalibrationError(f"{p}: no such board file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise RigCalibrationError(f"{p}: cannot read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise RigCalibrationError(f"{p}: not valid TOML: {exc}") from None
    return board_from_dict(doc, str(p))


def board_from_dict(doc: Any, source: str = "<board>") -> BoardSpec:
    try:
        return BoardSpec.model_validate(doc)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(x) for x in first.get("loc", ())) or "<root>"
        more = f" (and {len(exc.errors()) - 1} more)" if len(exc.errors()) > 1 else ""
        raise RigCalibrationError(f"{source}: field '{where}': {first.get('msg', 'invalid')}{more}") from None


def board_to_toml(spec: BoardSpec) -> str:
    """The TOML text of a board file (what `load_board` reads)."""
    w = spec.world
    lines = [
        f"squares_x = {spec.squares_x}",
        f"squares_y = {spec.squares_y}",
        f"square_m = {spec.square_m!r}",
        f"marker_m = {spec.marker_m!r}",
        f'dictionary = "{spec.dictionary}"',
        f"legacy_pattern = {str(spec.legacy_pattern).lower()}",
        "",
        "[world]",
    ]
    if w.image is not None:
        lines.append(f'image = "{w.image}"')
    lines += [f"board_origin_world_m = [{', '.join(repr(float(x)) for x in w.board_origin_world_m)}]", f"yaw_deg = {w.yaw_deg!r}"]
    return "\n".join(lines) + "\n"


@dataclass(frozen=True, eq=False)
class BoardDetection:
    """ChArUco corners found in one image: ids (K,) int, uv_px (K, 2) float64 pixel (column, row)."""

    ids: np.ndarray
    uv_px: np.ndarray
    markers: int = 0

    def __len__(self) -> int:
        return int(self.ids.size)


@dataclass(frozen=True, eq=False)
class CharucoTarget:
    """A board ready to detect: the spec, OpenCV's `CharucoBoard` and its corners in the board frame."""

    spec: BoardSpec
    board: Any = field(repr=False)
    detector: Any = field(repr=False)
    corners_board_m: np.ndarray = field(repr=False)

    @classmethod
    def from_spec(cls, spec: BoardSpec) -> "CharucoTarget":
        import cv2

        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, spec.dictionary.upper()))
        board = cv2.aruco.CharucoBoard((spec.squares_x, spec.squares_y), spec.square_m, spec.marker_m, dictionary)
        board.setLegacyPattern(spec.legacy_pattern)
        charuco_params = cv2.aruco.CharucoParameters()
        charuco_params.tryRefineMarkers = True
        detector = cv2.aruco.CharucoDetector(board, charuco_params)
        corners = np.asarray(board.getChessboardCorners(), dtype=np.float64).reshape(-1, 3)
        corners.setflags(write=False)
        return cls(spec, board, detector, corners)

    @property
    def n_corners(self) -> int:
        return int(self.corners_board_m.shape[0])

    def detect(self, image: np.ndarray, min_corners: int = MIN_CORNERS) -> BoardDetection | None:
        """ChArUco corners in an (H, W) or (H, W, 3) RGB uint8 image; None when fewer than `min_corners`
        are found or they lie on one line (no pose can come from them)."""
        import cv2

        img = np.asarray(image)
        gray = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY) if img.ndim == 3 else img
        corners, ids, markers, _ = self.detector.detectBoard(gray)
        if ids is None or len(ids) < min_corners:
            return None
        ids = ids.reshape(-1).astype(np.int64)
        if self.board.checkCharucoCornersCollinear(ids.astype(np.int32)):
            return None
        order = np.argsort(ids)
        return BoardDetection(ids[order], np.asarray(corners, dtype=np.float64).reshape(-1, 2)[order], len(markers))

    def image(self, px_per_m: float = 4000.0, margin_m: float | None = None) -> np.ndarray:
        """(H, W) uint8 picture of the board to print or texture, with a white margin (default one
        half square) around the chequered area; `px_per_m` pixels per metre of board."""
        margin = 0.5 * self.spec.square_m if margin_m is None else float(margin_m)
        w_m, h_m = self.spec.size_m
        margin_px = int(round(margin * px_per_m))
        size = (int(round(w_m * px_per_m)) + 2 * margin_px, int(round(h_m * px_per_m)) + 2 * margin_px)
        return self.board.generateImage(size, marginSize=margin_px, borderBits=1)
