"""A rig: named calibrated cameras, and optional stereo pairs among them."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

from zerodex.geometry.camera import Camera
from zerodex.geometry.errors import RigError


@dataclass(frozen=True)
class StereoPair:
    """Two cameras of the rig used as a rectifiable stereo pair (left, right by name)."""

    left: str
    right: str


@dataclass(frozen=True, eq=False)
class Rig:
    """Named cameras in a fixed order; names are unique, stereo pairs name cameras of the rig."""

    cameras: tuple[Camera, ...]
    stereo_pairs: tuple[StereoPair, ...] = ()
    source: str = "<memory>"

    def __post_init__(self) -> None:
        cams = tuple(self.cameras)
        pairs = tuple(self.stereo_pairs)
        if not cams:
            raise RigError(f"{self.source}: a rig needs at least one camera")
        seen: set[str] = set()
        for cam in cams:
            if not isinstance(cam, Camera):
                raise RigError(f"{self.source}: rig entries must be Camera objects, got {type(cam).__name__}")
            if cam.name in seen:
                raise RigError(f"{self.source}: duplicate camera name '{cam.name}'")
            seen.add(cam.name)
        for pair in pairs:
            for side, name in (("left", pair.left), ("right", pair.right)):
                if name not in seen:
                    raise RigError(f"{self.source}: stereo pair {side} camera '{name}' is not in the rig")
            if pair.left == pair.right:
                raise RigError(f"{self.source}: stereo pair uses camera '{pair.left}' twice")
        object.__setattr__(self, "cameras", cams)
        object.__setattr__(self, "stereo_pairs", pairs)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(cam.name for cam in self.cameras)

    def __len__(self) -> int:
        return len(self.cameras)

    def __iter__(self) -> Iterator[Camera]:
        return iter(self.cameras)

    def __contains__(self, name: object) -> bool:
        return name in self.names

    def __getitem__(self, name: str) -> Camera:
        for cam in self.cameras:
            if cam.name == name:
                return cam
        raise RigError(f"{self.source}: no camera named '{name}' (cameras: {', '.join(self.names)})")

    def subset(self, names: list[str] | tuple[str, ...]) -> "Rig":
        """A rig of the named cameras, in the given order; stereo pairs kept where both remain."""
        cams = tuple(self[n] for n in names)
        keep = set(names)
        pairs = tuple(p for p in self.stereo_pairs if p.left in keep and p.right in keep)
        return Rig(cams, pairs, self.source)
