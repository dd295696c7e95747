"""The surface under the object (a table top) as a half-space the hand must stay above.

A grasp whose fingers reach under the table cannot be executed, and a grasp whose fingers end a
few millimetres above it makes motion planning reject it for clearance: the grasp stage should
never hand such candidates on. `SupportPlane` holds the plane in the object frame (the grasp
scene's world) with the clearance the hand keeps from it; `GraspScene.lowest_hand_height_m` measures
the hand's collision hulls against it.

Tip contact (`tip_depth_m` set, `with_tip_contact()`): an object lying low on the table (a hammer
on its side, a flat wrapper) is picked the way people do it, the fingertips on the table top next
to it. The distal phalanges may then touch the support, sinking at most `tip_depth_m` into it (a
contact, not a penetration: `DEFAULT_TIP_DEPTH_M`, 1.5 mm); the palm, the proximal links and the
thumb's base keep `clearance_m` as before (`GraspScene.hand_clears`). Motion allows the same
fingertip contact only near the grasp (`motion.robot_model.TipContact`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zerodex.grasp.errors import GraspError

#: Default least height (m) of every hand hull vertex above the support: motion's table clearance
#: (`motion.robot_model.SUPPORT_CLEARANCE_M`, 5 mm) and 1 mm more for the fingers' closing play.
DEFAULT_SUPPORT_CLEARANCE_M = 0.006
#: How deep (m) a distal phalanx may sink into the support in the tip-contact mode: a contact with
#: MuJoCo's soft-contact play, never a finger through the table (motion allows 2 mm,
#: `motion.robot_model.TIP_CONTACT_DEPTH_M`).
DEFAULT_TIP_DEPTH_M = 0.0015


@dataclass(frozen=True, eq=False)
class SupportPlane:
    """Points p (object frame) with `normal_obj . p - offset_m` >= `clearance_m` are clear of the support.

    normal_obj (3,): the plane's upward unit normal in the object frame; offset_m: the plane's
    offset along it (m); clearance_m: the least height a hand point keeps above the plane (m);
    tip_depth_m: None (every hand point keeps the clearance), or how deep the fingertips (distal
    phalanges) may sink into the plane while the rest of the hand keeps the clearance (m).
    """

    normal_obj: np.ndarray
    offset_m: float
    clearance_m: float = DEFAULT_SUPPORT_CLEARANCE_M
    tip_depth_m: float | None = None

    def __post_init__(self) -> None:
        n = np.asarray(self.normal_obj, dtype=np.float64).reshape(-1)
        if n.shape != (3,) or not np.all(np.isfinite(n)) or np.linalg.norm(n) < 1e-9:
            raise GraspError(f"support plane: normal_obj must be a finite non-zero 3-vector, got {self.normal_obj!r}")
        if not (np.isfinite(self.offset_m) and np.isfinite(self.clearance_m) and self.clearance_m >= 0):
            raise GraspError(f"support plane: offset {self.offset_m} and clearance {self.clearance_m} must be finite, "
                             "the clearance >= 0")
        if self.tip_depth_m is not None and not (np.isfinite(self.tip_depth_m) and 0 <= self.tip_depth_m <= 0.01):
            raise GraspError(f"support plane: tip_depth_m must lie in [0, 0.01] m, got {self.tip_depth_m}")
        object.__setattr__(self, "normal_obj", n / np.linalg.norm(n))
        object.__setattr__(self, "offset_m", float(self.offset_m))
        object.__setattr__(self, "clearance_m", float(self.clearance_m))

    @classmethod
    def from_world(cls, T_world_obj: np.ndarray, top_z_m: float,
                   clearance_m: float = DEFAULT_SUPPORT_CLEARANCE_M) -> "SupportPlane":
        """The horizontal plane z = `top_z_m` of the world, in the frame of an object at `T_world_obj`."""
        T = np.asarray(T_world_obj, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise GraspError(f"support plane: T_world_obj must be a finite 4x4 matrix, got shape {T.shape}")
        normal_obj = T[:3, :3].T @ np.array([0.0, 0.0, 1.0])
        # a world point p_w = R p_o + t lies on z = top when e_z . (R p_o) = top - t_z
        return cls(normal_obj, float(top_z_m) - float(T[2, 3]), clearance_m)

    def height_m(self, points_obj: np.ndarray) -> np.ndarray:
        """(N,) signed heights (m) of (N, 3) object-frame points above the plane."""
        p = np.asarray(points_obj, dtype=np.float64).reshape(-1, 3)
        return p @ self.normal_obj - self.offset_m

    def clears(self, lowest_height_m: float) -> bool:
        """Whether a hand whose lowest point is `lowest_height_m` above the plane keeps the clearance."""
        return bool(lowest_height_m >= self.clearance_m)

    @property
    def tips_may_touch(self) -> bool:
        return self.tip_depth_m is not None

    def shortfall_m(self, lowest_rest_m: float, lowest_tip_m: float) -> float:
        """How far (m) a hand falls short of the plane's rule (0 or less: it keeps it), given its
        lowest non-distal point `lowest_rest_m` and its lowest fingertip point `lowest_tip_m` above
        the plane. Strict (no `tip_depth_m`): both keep the clearance. Tip contact: the rest keeps
        the clearance, the tips stay above -tip_depth_m."""
        if self.tip_depth_m is None:
            return self.clearance_m - min(lowest_rest_m, lowest_tip_m)
        return max(self.clearance_m - lowest_rest_m, -self.tip_depth_m - lowest_tip_m)

    def clears_hand(self, lowest_rest_m: float, lowest_tip_m: float) -> bool:
        """Whether a hand keeps to the plane's rule (`shortfall_m` <= 0)."""
        return bool(self.shortfall_m(lowest_rest_m, lowest_tip_m) <= 0.0)

    def with_tip_contact(self, tip_depth_m: float = DEFAULT_TIP_DEPTH_M) -> "SupportPlane":
        """The same plane and clearance, the fingertips allowed to touch it (`tip_depth_m` deep at most)."""
        return SupportPlane(self.normal_obj, self.offset_m, self.clearance_m, tip_depth_m)
