"""An atomic action: a skill category, the tool's SE(3) trajectory relative to its frame at the
start, sampled at a fixed rate, and the start and end anchors the alignment maps onto a scene.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

import numpy as np

from zerodex.actions.errors import ActionError
from zerodex.geometry.errors import GeometryError
from zerodex.geometry.se3 import rigid_transform

#: The skill categories of the built-in actions (a user's action may name any other).
BUILTIN_CATEGORIES = ("pour", "sweep", "hammer", "wok_toss")
#: How far poses[0] may be from the identity.
IDENTITY_TOLERANCE = 1e-6
NAME_PATTERN = re.compile(r"^[a-z0-9][a-z0-9_.-]*$")
SingleAnchor = Literal["start", "end"]


@dataclass(frozen=True, eq=False)
class AtomicAction:
    """One entry of the Bag of Atomic Actions.

    name: store key (lower case letters, digits, '_', '.', '-'); category: the skill (pour,
        sweep, hammer, wok_toss, or a user's); description: the motion in words.
    rate_hz: sample rate of `poses` (> 0).
    poses: (N >= 2, 4, 4) T_start_tool: the tool's pose at each sample in its own frame at the
        start, so poses[0] is the identity.
    Xs, Xe: (3,) start and end anchors (metres) in that same start frame; the alignment takes
        them onto the scene's apply and terminal points.
    tool_category: the object category the demonstration used (kettle, broom, ...).
    source: where the poses came from ("scripted:sim:pour_kettle seed 0", a file name).
    up_tool: (3,) unit vector: world up in the tool's start frame during the demonstration
        (how the tool stood when the skill began).
    single_anchor: which anchor the apply point binds to when the scene gives only one point
        ("start" or "end"); None: the action needs both.
    stretch: with two scene points, the part of the skill beyond the apply point is stretched
        along the anchors' horizontal direction so that Xe lands on the terminal point (a sweep's
        stroke ends at the pan however far it is); False: placed rigidly, the length mismatch
        reported (`alignment.align_action`).
    ends_held: the skill's effect is its last pose (a pour ends tilted over the opening), so a
        task's trajectory ends there with the tool still held; False: the tool is put back down
        where it lay and released (`tool_use.tool_use_trajectory`'s put_down).
    """

    name: str
    category: str
    description: str
    rate_hz: float
    poses: np.ndarray
    Xs: np.ndarray
    Xe: np.ndarray
    tool_category: str
    source: str
    up_tool: np.ndarray = (0.0, 0.0, 1.0)
    single_anchor: SingleAnchor | None = None
    stretch: bool = False
    ends_held: bool = False

    def __post_init__(self) -> None:
        if not NAME_PATTERN.match(self.name or ""):
            raise ActionError(f"action name must match {NAME_PATTERN.pattern}, got {self.name!r}")
        if not NAME_PATTERN.match(self.category or ""):
            raise ActionError(f"action '{self.name}': field 'category' must match {NAME_PATTERN.pattern}, got {self.category!r}")
        if not (isinstance(self.rate_hz, (int, float)) and np.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ActionError(f"action '{self.name}': field 'rate_hz' must be positive, got {self.rate_hz!r}")
        object.__setattr__(self, "rate_hz", float(self.rate_hz))
        object.__setattr__(self, "poses", validated_poses(self.poses, f"action '{self.name}': field 'poses'"))
        for field_name in ("Xs", "Xe", "up_tool"):
            v = np.array(getattr(self, field_name), dtype=np.float64).reshape(-1)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise ActionError(f"action '{self.name}': field '{field_name}' must be a finite 3-vector, got {np.asarray(getattr(self, field_name)).tolist()}")
            v.setflags(write=False)
            object.__setattr__(self, field_name, v)
        norm = float(np.linalg.norm(self.up_tool))
        if abs(norm - 1.0) > 1e-6:
            raise ActionError(f"action '{self.name}': field 'up_tool' must be a unit vector, has length {norm:.6g}")
        if self.single_anchor not in (None, "start", "end"):
            raise ActionError(f"action '{self.name}': field 'single_anchor' must be 'start', 'end' or absent, got {self.single_anchor!r}")
        if not self.tool_category:
            raise ActionError(f"action '{self.name}': field 'tool_category' must be non-empty")
        for flag in ("stretch", "ends_held"):
            value = getattr(self, flag)
            if not isinstance(value, (bool, np.bool_)):
                raise ActionError(f"action '{self.name}': field '{flag}' must be true or false, got {value!r}")
            object.__setattr__(self, flag, bool(value))

    @property
    def dt_s(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def n_samples(self) -> int:
        return int(self.poses.shape[0])

    @property
    def duration_s(self) -> float:
        return (self.n_samples - 1) / self.rate_hz

    @property
    def anchor_length_m(self) -> float:
        return float(np.linalg.norm(self.Xe - self.Xs))

    def summary(self) -> dict:
        """The action's metadata as JSON-ready values (the poses summarised by count and span)."""
        travel = np.linalg.norm(np.diff(self.poses[:, :3, 3], axis=0), axis=1).sum()
        return {
            "name": self.name,
            "category": self.category,
            "description": self.description,
            "tool_category": self.tool_category,
            "source": self.source,
            "rate_hz": self.rate_hz,
            "n_samples": self.n_samples,
            "duration_s": round(self.duration_s, 6),
            "path_length_m": round(float(travel), 6),
            "Xs": [round(float(v), 6) for v in self.Xs],
            "Xe": [round(float(v), 6) for v in self.Xe],
            "anchor_length_m": round(self.anchor_length_m, 6),
            "up_tool": [round(float(v), 6) for v in self.up_tool],
            "single_anchor": self.single_anchor,
            "stretch": self.stretch,
            "ends_held": self.ends_held,
        }


def validated_poses(poses: np.ndarray, where: str) -> np.ndarray:
    """(N, 4, 4) read-only float64 copy of `poses`, checked: N >= 2, each rigid, poses[0] identity.

    ActionError naming `where` and the first offending sample otherwise.
    """
    try:
        arr = np.array(poses, dtype=np.float64)
    except (TypeError, ValueError):
        raise ActionError(f"{where}: not an array of numbers") from None
    if arr.ndim != 3 or arr.shape[1:] != (4, 4) or arr.shape[0] < 2:
        raise ActionError(f"{where}: must have shape (N >= 2, 4, 4), got {arr.shape}")
    for i, T in enumerate(arr):
        try:
            rigid_transform(T, f"{where}[{i}]")
        except GeometryError as exc:
            raise ActionError(f"{exc} (not a rigid pose)") from None
    err = float(np.max(np.abs(arr[0] - np.eye(4))))
    if err > IDENTITY_TOLERANCE:
        raise ActionError(f"{where}[0] must be the identity (poses are relative to the tool at the start), max deviation {err:.1e}")
    arr[0] = np.eye(4)
    arr.setflags(write=False)
    return arr


def relative_to_start(T_world_tool: np.ndarray) -> np.ndarray:
    """(N, 4, 4) world poses of a tool -> poses relative to the first one (T_start_tool)."""
    arr = np.asarray(T_world_tool, dtype=np.float64)
    if arr.ndim != 3 or arr.shape[1:] != (4, 4) or arr.shape[0] < 1:
        raise ActionError(f"poses must have shape (N, 4, 4), got {arr.shape}")
    T0 = arr[0]
    R0, t0 = T0[:3, :3], T0[:3, 3]
    inv = np.eye(4)
    inv[:3, :3] = R0.T
    inv[:3, 3] = -R0.T @ t0
    out = inv[None] @ arr
    out[0] = np.eye(4)
    return out
