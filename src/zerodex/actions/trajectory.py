"""The object trajectory the motion stage tracks: poses of the manipulated object at a fixed rate,
with the samples whose timing is the skill's own, and whether the hand lets go at the end.
"""

from __future__ import annotations

import io
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from zerodex.actions.errors import ActionError, ActionFileError
from zerodex.atomic import write_bytes_atomic, write_json_atomic
from zerodex.geometry.errors import GeometryError
from zerodex.geometry.se3 import rigid_transform

#: The kind of a pick-and-place trajectory; tool use carries the atomic action's category.
TRANSFER = "transfer"


@dataclass(frozen=True, eq=False)
class ObjectTrajectory:
    """Poses of the manipulated object, one every `dt_s` seconds.

    T_world_obj: (T, 4, 4) float64 rigid transforms, T >= 2.
    dt_s: sample period (s) > 0.
    binding_range: (start, stop), a half-open range of sample indices whose timing belongs to the
        skill (a pour's tilt, a toss's flick): the motion stage keeps their spacing of `dt_s`; the
        samples outside it are free (their geometry is a path, their timing the planner's). None
        for a transfer, whose timing is free throughout.
    kind: "transfer" (pick and place) or the atomic action's category (pour, sweep, ...).
    release_at_end: the hand opens after the last pose.
    phases: (name, start, stop) half-open index ranges in order, covering 0..T (lift, carry,
        lower for a transfer; lift, carry, skill, put_down for tool use).
    action: name of the atomic action used, None for a transfer.
    length_mismatch_m: scene anchor length minus stored anchor length (None: not aligned on two
        anchors); end_error_m: how far the aligned end anchor lands from the terminal point.
    notes: diagnostics in words (a degenerate alignment, a single-anchor fallback).
    tool_contacts: known objects the held tool is meant to touch while it is held (the peg a
        hammer strikes, the table and the pan a broom sweeps over): motion lets the carried tool
        touch them, and still keeps the robot itself clear of them.
    """

    T_world_obj: np.ndarray
    dt_s: float
    binding_range: tuple[int, int] | None
    kind: str
    release_at_end: bool
    phases: tuple[tuple[str, int, int], ...] = ()
    action: str | None = None
    length_mismatch_m: float | None = None
    end_error_m: float | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)
    tool_contacts: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        poses = np.array(self.T_world_obj, dtype=np.float64)
        if poses.ndim != 3 or poses.shape[1:] != (4, 4) or poses.shape[0] < 2:
            raise ActionError(f"object trajectory: T_world_obj must have shape (T >= 2, 4, 4), got {poses.shape}")
        for i, T in enumerate(poses):
            try:
                rigid_transform(T, f"object trajectory: T_world_obj[{i}]")
            except GeometryError as exc:
                raise ActionError(str(exc)) from None
        poses.setflags(write=False)
        object.__setattr__(self, "T_world_obj", poses)
        if not (np.isfinite(self.dt_s) and self.dt_s > 0):
            raise ActionError(f"object trajectory: dt_s must be positive, got {self.dt_s}")
        n = poses.shape[0]
        if self.binding_range is not None:
            a, b = (int(v) for v in self.binding_range)
            if not 0 <= a < b <= n:
                raise ActionError(f"object trajectory: binding_range {self.binding_range} is not inside 0..{n}")
            object.__setattr__(self, "binding_range", (a, b))
        if not self.kind:
            raise ActionError("object trajectory: kind must be non-empty")
        phases = tuple((str(name), int(a), int(b)) for name, a, b in self.phases)
        at = 0
        for name, a, b in phases:
            if a != at or b <= a:
                raise ActionError(f"object trajectory: phase '{name}' ({a}, {b}) does not continue at {at}")
            at = b
        if phases and at != n:
            raise ActionError(f"object trajectory: phases end at {at}, the trajectory has {n} samples")
        object.__setattr__(self, "phases", phases)
        object.__setattr__(self, "notes", tuple(self.notes))
        object.__setattr__(self, "tool_contacts", tuple(str(n) for n in self.tool_contacts))

    @property
    def n_samples(self) -> int:
        return int(self.T_world_obj.shape[0])

    @property
    def duration_s(self) -> float:
        return (self.n_samples - 1) * self.dt_s

    def phase(self, name: str) -> tuple[int, int] | None:
        """(start, stop) of the phase `name`, None when there is none."""
        return next(((a, b) for n, a, b in self.phases if n == name), None)

    def to_dict(self) -> dict[str, Any]:
        """Everything but the poses, as JSON-ready values."""
        return {
            "kind": self.kind,
            "action": self.action,
            "dt_s": self.dt_s,
            "n_samples": self.n_samples,
            "duration_s": round(self.duration_s, 6),
            "binding_range": list(self.binding_range) if self.binding_range else None,
            "release_at_end": self.release_at_end,
            "phases": [list(p) for p in self.phases],
            "length_mismatch_m": self.length_mismatch_m,
            "end_error_m": self.end_error_m,
            "notes": list(self.notes),
            "tool_contacts": list(self.tool_contacts),
        }

    def save(self, folder: str | os.PathLike[str], stem: str = "object_trajectory") -> Path:
        """Write `<stem>.json` and `<stem>.npz` (the poses) under `folder`, atomically; returns the JSON path."""
        folder = Path(folder)
        buf = io.BytesIO()
        np.savez(buf, T_world_obj=self.T_world_obj)
        write_bytes_atomic(folder / f"{stem}.npz", buf.getvalue())
        return write_json_atomic(folder / f"{stem}.json", self.to_dict())

    @classmethod
    def load(cls, folder: str | os.PathLike[str], stem: str = "object_trajectory") -> ObjectTrajectory:
        """Read back what `save` wrote; ActionFileError naming the file and field otherwise."""
        folder = Path(folder)
        meta_path, npz_path = folder / f"{stem}.json", folder / f"{stem}.npz"
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ActionFileError(f"{meta_path}: cannot read: {exc}") from None
        try:
            with np.load(npz_path) as data:
                poses = np.array(data["T_world_obj"])
        except (OSError, ValueError, KeyError) as exc:
            raise ActionFileError(f"{npz_path}: field 'T_world_obj': cannot read: {exc}") from None
        try:
            br = meta.get("binding_range")
            return cls(
                T_world_obj=poses,
                dt_s=float(meta["dt_s"]),
                binding_range=None if br is None else (int(br[0]), int(br[1])),
                kind=str(meta["kind"]),
                release_at_end=bool(meta["release_at_end"]),
                phases=tuple((str(p[0]), int(p[1]), int(p[2])) for p in meta.get("phases", [])),
                action=meta.get("action"),
                length_mismatch_m=meta.get("length_mismatch_m"),
                end_error_m=meta.get("end_error_m"),
                notes=tuple(meta.get("notes", [])),
                tool_contacts=tuple(meta.get("tool_contacts", [])),
            )
        except KeyError as exc:
            raise ActionFileError(f"{meta_path}: missing field {exc}") from None
        except ActionError as exc:
            raise ActionFileError(f"{meta_path}: {exc}") from None


@dataclass(frozen=True)
class NoTrajectory:
    """No object trajectory could be built from the grounding: a value the closed loop can act on.

    reason: a stable code ("missing_point:APPLY_ACTION", "missing_point:WAYPOINT",
    "no_manipulated_object", "no_action:<category>", "unknown_mode:<mode>"); detail: in words.
    """

    reason: str
    detail: str = ""
