"""The scene half of every simulated-VLM random stream: scenario, episode seed and rounded object poses.

Nothing rendered enters it (no label map, image or visible fraction), so a new renderer, GL
backend or shading option redraws no answer; moving an object by more than the stated precision does.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from zerodex.geometry.se3 import matrix_to_quat_wxyz, nearest_rotation
from zerodex.sim.sim_vlm.errors import SimVLMError

#: Object positions enter the seed key rounded to this step, metres (1 mm).
POSITION_PRECISION_M = 1e-3
#: Object orientations enter it as unit quaternions (w, x, y, z) with each component rounded to
#: this step, the sign chosen so that the first non-zero rounded component is positive (q and -q,
#: the same rotation, give the same key).
QUATERNION_PRECISION = 1e-3


@dataclass(frozen=True, eq=False)
class SeedKey:
    """What a scene state contributes to the simulated VLM's random streams.

    scenario: the scenario's name ("<memory>" for hand-built truths); episode_seed: the seed the
    scene was generated with; T_world_obj: object name -> 4x4 pose (world frame), one per object
    of the scene (hand-built truths may give none, then only scenario and seed count).
    """

    scenario: str = "<memory>"
    episode_seed: int = 0
    T_world_obj: Mapping[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if isinstance(self.episode_seed, bool) or int(self.episode_seed) != self.episode_seed:
            raise SimVLMError(f"seed key: episode seed must be an integer, got {self.episode_seed!r}")
        poses = {}
        for name, T in self.T_world_obj.items():
            arr = np.array(T, dtype=np.float64)
            if arr.shape != (4, 4) or not np.all(np.isfinite(arr)):
                raise SimVLMError(f"seed key: pose of object '{name}' must be a finite 4x4 matrix, got shape {arr.shape}")
            arr.setflags(write=False)
            poses[str(name)] = arr
        object.__setattr__(self, "episode_seed", int(self.episode_seed))
        object.__setattr__(self, "T_world_obj", MappingProxyType(poses))

    def rounded_poses(self) -> dict[str, tuple[tuple[int, ...], tuple[int, ...]]]:
        """Object name -> (position in steps of `POSITION_PRECISION_M`, canonical quaternion in steps
        of `QUATERNION_PRECISION`), sorted by name: exactly what the key hashes."""
        return {name: rounded_pose(self.T_world_obj[name]) for name in sorted(self.T_world_obj)}

    def text(self) -> str:
        """The canonical text the digest is taken of (one line per object, integers only)."""
        lines = [f"scenario={self.scenario}", f"episode_seed={self.episode_seed}"]
        for name, (pos, quat) in self.rounded_poses().items():
            lines.append(f"object={name} p={','.join(map(str, pos))} q={','.join(map(str, quat))}")
        return "\n".join(lines)

    @property
    def digest(self) -> str:
        """Hex sha256 of `text()`; cached."""
        cached = self.__dict__.get("_digest")
        if cached is None:
            cached = hashlib.sha256(self.text().encode("utf-8")).hexdigest()
            object.__setattr__(self, "_digest", cached)
        return cached


def rounded_pose(T_world_obj: np.ndarray) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """(position, quaternion) of a 4x4 pose as integer multiples of the stated precisions.

    The rotation is re-orthonormalised before conversion (a pose read back from six-decimal JSON is
    not exactly orthonormal); rounding is symmetric (round half to even), so the sign rule makes
    q and -q agree exactly.
    """
    T = np.asarray(T_world_obj, dtype=np.float64)
    pos = tuple(int(v) for v in np.rint(T[:3, 3] / POSITION_PRECISION_M))
    if np.linalg.det(T[:3, :3]) < 0:
        raise SimVLMError(f"seed key: pose rotation is a reflection (det {np.linalg.det(T[:3, :3]):.3f})")
    R = nearest_rotation(T[:3, :3])
    q = np.rint(matrix_to_quat_wxyz(R) / QUATERNION_PRECISION).astype(np.int64)
    nonzero = np.flatnonzero(q)
    if nonzero.size and q[nonzero[0]] < 0:
        q = -q
    return pos, tuple(int(v) for v in q)
