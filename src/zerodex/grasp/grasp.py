"""The `Grasp` value: a palm pose on an object, its pregrasp, grasp and squeeze commands, contacts, outcome.

Commands are (6,) driving-joint angles in RH56 order (`zerodex.robot.HAND_DOF_NAMES`); the (12,)
joint vectors (`*_12`) follow `zerodex.grasp.hand_model.HAND_JOINT_NAMES` through the linkage.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from zerodex.geometry.errors import GeometryError
from zerodex.geometry.se3 import rigid_transform
from zerodex.grasp.errors import GraspError
from zerodex.grasp.hand_model import joint_angles_12
from zerodex.grasp.validation import ValidationResult


@dataclass(frozen=True)
class GraspContact:
    """A hand-object contact at the grasp: which finger (or "palm"), the point and the object's outward
    normal there (object frame), and the signed distance (m, negative = penetration)."""

    finger: str
    p_obj: tuple[float, float, float]
    n_obj: tuple[float, float, float]
    distance_m: float


@dataclass(frozen=True, eq=False)
class Grasp:
    """A grasp of `object_name`: `T_obj_palm` (4x4, the palm frame of docs/grasp.md in the object frame)
    and the pregrasp, grasp (fingers just touching) and squeeze commands, (6,) rad each.

    method: how it was made ("template", ...); score: higher is better (method-specific);
    energies: named cost terms of the generator (empty for the template sampler);
    validation: the six-axis outcome, or None when not validated.
    approach_palm: (3,) unit direction (palm frame) the palm travels along on its straight approach
    from the pregrasp to the grasp, and back out on the retreat; +z (out of the palm) unless
    `generate.approach_clear` tilted it so that the open hand clears the object on the way in.
    """

    object_name: str
    T_obj_palm: np.ndarray
    q_pregrasp_rad: np.ndarray
    q_grasp_rad: np.ndarray
    q_squeeze_rad: np.ndarray
    contacts: tuple[GraspContact, ...]
    method: str
    score: float
    energies: dict[str, float] = field(default_factory=dict)
    validation: ValidationResult | None = None
    label: str = ""
    approach_palm: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))

    def __post_init__(self) -> None:
        try:
            T = rigid_transform(self.T_obj_palm, f"grasp {self.label!r}: T_obj_palm")
        except GeometryError as exc:
            raise GraspError(str(exc)) from None
        object.__setattr__(self, "T_obj_palm", T)
        object.__setattr__(self, "approach_palm", approach_direction(self.approach_palm, f"grasp {self.label!r}"))
        for name in ("q_pregrasp_rad", "q_grasp_rad", "q_squeeze_rad"):
            q = np.asarray(getattr(self, name), dtype=np.float64)
            if q.shape != (6,) or not np.all(np.isfinite(q)):
                raise GraspError(f"grasp {self.label!r}: {name} must be 6 finite angles, got {q.tolist()}")
            q.setflags(write=False)
            object.__setattr__(self, name, q)

    def __setstate__(self, state: dict) -> None:
        """Unpickle; a grasp pickled before `approach_palm` existed (a run directory of an earlier
        version, `zerodex run --resume`) is approached along the palm's z, as it was then."""
        state = dict(state)
        if "approach_palm" not in state:
            state["approach_palm"] = approach_direction((0.0, 0.0, 1.0), "grasp")
        self.__dict__.update(state)

    @property
    def validated(self) -> bool:
        return self.validation is not None and self.validation.passed

    @property
    def q_pregrasp_12(self) -> np.ndarray:
        return joint_angles_12(self.q_pregrasp_rad)

    @property
    def q_grasp_12(self) -> np.ndarray:
        return joint_angles_12(self.q_grasp_rad)

    @property
    def q_squeeze_12(self) -> np.ndarray:
        return joint_angles_12(self.q_squeeze_rad)

    def to_json(self) -> dict:
        """A JSON-ready dict (the `grasps.json` entry of docs/grasp.md): commands as 6 DoF and 12 joints,
        `T_obj_palm` as a 4x4 row list, contacts, energies, the validation per axis."""
        v = self.validation
        return {
            "object": self.object_name,
            "label": self.label,
            "method": self.method,
            "score": self.score,
            "T_obj_palm": self.T_obj_palm.tolist(),
            "q_pregrasp_rad": self.q_pregrasp_rad.tolist(),
            "q_grasp_rad": self.q_grasp_rad.tolist(),
            "q_squeeze_rad": self.q_squeeze_rad.tolist(),
            "q_pregrasp_12": self.q_pregrasp_12.tolist(),
            "q_grasp_12": self.q_grasp_12.tolist(),
            "q_squeeze_12": self.q_squeeze_12.tolist(),
            "approach_palm": self.approach_palm.tolist(),
            "contacts": [{"finger": c.finger, "p_obj": list(c.p_obj), "n_obj": list(c.n_obj), "distance_m": c.distance_m}
                         for c in self.contacts],
            "energies": dict(self.energies),
            "validation": None if v is None else {
                "passed": v.passed,
                "reason": v.reason,
                "failed_axis": v.failed_axis,
                "axes": [{"axis": a.axis, "passed": a.passed, "translation_m": a.translation_m, "rotation_deg": a.rotation_deg}
                         for a in v.axes],
                "penetration_m": v.penetration_m,
                "touching": list(v.touching),
                "distances_m": dict(v.distances_m),
                "force_n": v.force_n,
                "torque_nm": v.torque_nm,
                "sim_steps": v.sim_steps,
                "wall_s": v.wall_s,
            },
        }

    def with_validation(self, validation: ValidationResult) -> "Grasp":
        return replace(self, energies=dict(self.energies), validation=validation)

    def with_approach(self, approach_palm: np.ndarray) -> "Grasp":
        """The same grasp reached along `approach_palm` (palm frame, normalised)."""
        return replace(self, energies=dict(self.energies), approach_palm=np.asarray(approach_palm, dtype=np.float64))


MIN_APPROACH_Z = 0.2
"""An approach direction's least component along the palm's z (out of the palm): the palm must move
onto the object, not slide past it (0.2: at most about 78 degrees off the palm's normal)."""


def approach_direction(v, what: str) -> np.ndarray:
    """`v` as a read-only unit 3-vector with a z component of at least `MIN_APPROACH_Z`, or GraspError
    naming `what`."""
    d = np.asarray(v, dtype=np.float64).reshape(-1)
    if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) < 1e-9:
        raise GraspError(f"{what}: approach_palm must be a finite non-zero 3-vector, got {np.asarray(v).tolist()}")
    d = d / np.linalg.norm(d)
    if d[2] < MIN_APPROACH_Z:
        raise GraspError(f"{what}: approach_palm {d.round(3).tolist()} must point out of the palm "
                         f"(z >= {MIN_APPROACH_Z})")
    d.setflags(write=False)
    return d
