"""Six-axis validation of many candidates at once: a pool of worker processes, each with its own scene.

MuJoCo's stepping is single-threaded and each candidate's validation is independent (every one
starts from `GraspScene.set_grasp`'s reset), so candidates spread over processes give the same
outcomes as one after another, in the same order. Workers are forked after the hand model is loaded,
so none compiles it again; each builds the object's scene once and keeps it while the same object's
candidates arrive.
"""

from __future__ import annotations

import hashlib
import multiprocessing
import os
import time
from collections import OrderedDict
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from zerodex.grasp.errors import GraspError
from zerodex.grasp.grasp import Grasp
from zerodex.grasp.hand_model import HandModel
from zerodex.grasp.scene import GraspObject, GraspScene, HandDrive, PhysicsSettings
from zerodex.grasp.validation import ValidationProtocol, ValidationResult, validate_grasp
from zerodex.processes import exit_with_parent

#: Worker processes of the benchmark's pool (one per core of the 2-core machine).
DEFAULT_WORKERS = 2
#: Scenes a worker keeps (one per object; the benchmark validates one object at a time).
_SCENES_KEPT = 2


@dataclass(frozen=True)
class ValidationBatch:
    """The validations of one batch, in the order of the candidates, and its wall time (s)."""

    results: tuple[ValidationResult, ...]
    wall_s: float
    workers: int

    @property
    def validated_per_s(self) -> float:
        return len(self.results) / self.wall_s if self.wall_s > 0 else 0.0


class ValidationPool:
    """A pool of `workers` processes validating candidates (`workers` = 1: in this process, no pool).

    Use as a context manager, or call `close()`; `validate` may be called many times (scenes of
    the same object are reused)."""

    def __init__(self, workers: int = DEFAULT_WORKERS, physics: PhysicsSettings = PhysicsSettings(),
                 drive: HandDrive = HandDrive()) -> None:
        if workers < 1:
            raise GraspError(f"validation pool: workers must be at least 1, got {workers}")
        self.workers = workers
        self.physics = physics
        self.drive = drive
        self._local: OrderedDict[str, GraspScene] = OrderedDict()
        _warm_up()  # the hand model and its links' hulls, computed once here; forked workers inherit them
        self._pool = None
        if workers > 1:
            method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
            self._pool = multiprocessing.get_context(method).Pool(workers, initializer=_init_worker,
                                                                  initargs=(physics, drive, os.getpid()))

    def validate(self, obj: GraspObject, candidates: Sequence[Grasp],
                 protocol: ValidationProtocol = ValidationProtocol()) -> ValidationBatch:
        """Validate every candidate on `obj` under `protocol`; results in the candidates' order."""
        t0 = time.perf_counter()
        jobs = [(_object_key(obj, self.physics, self.drive), obj, g.T_obj_palm, g.q_grasp_rad, g.q_squeeze_rad, protocol)
                for g in candidates]
        if self._pool is None or len(jobs) < 2:
            results = [_validate_in(self._local, self.physics, self.drive, *job) for job in jobs]
        else:
            results = list(self._pool.imap(_validate_job, jobs, chunksize=1))
        return ValidationBatch(tuple(results), time.perf_counter() - t0, self.workers if self._pool else 1)

    def validate_grasps(self, obj: GraspObject, grasps: Sequence[Grasp], count: int,
                        protocol: ValidationProtocol = ValidationProtocol()) -> tuple[tuple[Grasp, ...], ValidationBatch]:
        """The first `count` of `grasps` (best first) validated, the rest unchanged; and the batch."""
        head = list(grasps[:count])
        batch = self.validate(obj, head, protocol)
        out = [g.with_validation(v) for g, v in zip(head, batch.results)] + list(grasps[count:])
        return tuple(out), batch

    def close(self) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool.join()
            self._pool = None

    def __enter__(self) -> "ValidationPool":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _warm_up() -> None:
    """Build a scene of a small box once: compiles the hand model and caches its links' coarse hulls
    (both per process, lru_cache), so that forked workers need neither."""
    import trimesh

    GraspScene(GraspObject.from_mesh("warm-up box", trimesh.creation.box(extents=(0.05, 0.05, 0.05))), HandModel.load())


def default_workers() -> int:
    """`DEFAULT_WORKERS`, or the CPU count when lower."""
    return max(1, min(DEFAULT_WORKERS, os.cpu_count() or 1))


# --------------------------------------------------------------------------- worker side
_WORKER: dict = {}


def _init_worker(physics: PhysicsSettings, drive: HandDrive, parent_pid: int) -> None:
    _WORKER["physics"], _WORKER["drive"], _WORKER["scenes"] = physics, drive, OrderedDict()
    exit_with_parent(parent_pid)  # a killed caller leaves no worker behind


def _validate_job(job: tuple) -> ValidationResult:
    return _validate_in(_WORKER["scenes"], _WORKER["physics"], _WORKER["drive"], *job)


def _validate_in(scenes: OrderedDict, physics: PhysicsSettings, drive: HandDrive, key: str, obj: GraspObject,
                 T_obj_palm: np.ndarray, q_grasp: np.ndarray, q_squeeze: np.ndarray,
                 protocol: ValidationProtocol) -> ValidationResult:
    scene = scenes.get(key)
    if scene is None:
        scene = GraspScene(obj, physics=physics, drive=drive)
        scenes[key] = scene
        while len(scenes) > _SCENES_KEPT:
            scenes.popitem(last=False)
    scenes.move_to_end(key)
    return validate_grasp(scene, T_obj_palm, q_grasp, q_squeeze, protocol)


def _object_key(obj: GraspObject, physics: PhysicsSettings, drive: HandDrive) -> str:
    """A digest of what the scene is built from: the pieces' hulls, the density and the settings."""
    h = hashlib.sha1()
    h.update(obj.name.encode())
    h.update(repr((obj.density_kg_m3, physics, drive)).encode())
    for hull in obj.hulls_obj:
        h.update(np.ascontiguousarray(hull.vertices, dtype=np.float64).tobytes())
    return h.hexdigest()
