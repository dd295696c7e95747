"""Scene changes between the steps of a long task: a seeded person who moves, adds or takes away objects.

A long scenario opts in with a `[perturbation]` table (`PerturbationSpec`: kinds, events per
episode, reserve objects). `Perturber(env, seed)`:

    prepare()            before the first capture, puts every reserve object on the floor far from
                         the table (out of every camera's view): it is not part of the scene yet
    after_attempt(k)     after attempt k, maybe acts (at most `events` times per episode): the kind
                         is drawn once per episode, the attempt after which it happens uniformly
                         from the first plan length - 1 attempts (later if the kind cannot apply yet)
        move_placed      an object whose subtask is achieved is put back on the table at a free spot
        add_object       a reserve object is put on the table at a free spot (a new subtask)
        remove_object    an object whose subtask is not done, and not the one just attempted, is
                         taken off the table (to the floor, out of view)

This is a person acting, not the robot: the object's free joint is set to the new pose (upright,
as the scene first placed it, at a new x, y on the table or on the floor) with zero velocity and
the physics then settles the scene; nothing is welded. Every change is returned as a `SceneChange`
(simulator truth: only `bench/` and the CLI read it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from zerodex.sim.errors import SimError

#: Where taken-away and reserve objects wait: on the floor, this far from the table centre (m),
#: one spot per object along y.
PARK_X_M = 3.0
PARK_Y0_M = 3.0
PARK_STEP_M = 0.5
#: Free spots on the table for a returned or added object: the workspace (world x, y ranges, m),
#: and the least distance from any other object's centre.
SPOT_X_M = (-0.12, 0.20)
SPOT_Y_M = (-0.14, 0.14)
SPOT_CLEARANCE_M = 0.11
SPOT_TRIES = 300


@dataclass(frozen=True)
class SceneChange:
    """One change a person made: after attempt `after_attempt`, `kind` on `object`, from/to (x, y, z)."""

    after_attempt: int
    kind: str
    object: str
    from_world: tuple[float, float, float]
    to_world: tuple[float, float, float]
    detail: str

    def to_json(self) -> dict[str, Any]:
        return {"after_attempt": self.after_attempt, "kind": self.kind, "object": self.object,
                "from_world": list(self.from_world), "to_world": list(self.to_world), "detail": self.detail}


class Perturber:
    """The seeded person of one episode on a `SimEnv` (see the module docstring). `enabled=False`
    keeps `prepare()` (reserves are never in the scene at the start) but makes no change."""

    def __init__(self, env: Any, seed: int, enabled: bool = True, plan_length: int | None = None) -> None:
        self.env = env
        self.scene = env.scene
        self.spec = self.scene.scenario.spec
        self.pert = self.spec.perturbation
        self.enabled = bool(enabled and self.pert is not None and self.pert.events > 0)
        self.rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x5CE4E]))
        kinds = list(self.pert.kinds) if self.pert is not None else []
        self.kind = kinds[int(self.rng.integers(len(kinds)))] if kinds else None
        n = plan_length or max(1, len([t for t in self.spec.subtasks if not self._is_reserve(t)]))
        self.at_attempt = int(self.rng.integers(1, max(2, n)))
        self.changes: list[SceneChange] = []
        self._start_T = {name: self.scene.world.T_world_obj(name) for name in self.scene.world.objects}
        self._parked: list[str] = []

    # ------------------------------------------------------------------------------------- public
    def prepare(self) -> None:
        """Put the reserve objects off stage before the episode starts."""
        if self.pert is None:
            return
        for name in self.pert.reserve:
            for obj in self.scene.instances.get(name, [name]):
                self._park(obj)
        self.scene.world.settle()

    def after_attempt(self, attempt: int) -> SceneChange | None:
        """Maybe change the scene after attempt `attempt` (see the module docstring)."""
        if not self.enabled or len(self.changes) >= self.pert.events or attempt < self.at_attempt:
            return None
        change = self._apply(attempt)
        if change is not None:
            self.changes.append(change)
            self.scene.world.settle()
        return change

    # ------------------------------------------------------------------------------------- private
    def _is_reserve(self, subtask: Any) -> bool:
        reserve = set(self.pert.reserve) if self.pert is not None else set()
        return any(v in reserve for v in subtask.roles.values())

    def _subtask_state(self) -> list[tuple[str, bool, bool]]:
        """(moved object, done, on the table) per subtask of the scenario."""
        from zerodex.sim.ground_truth import evaluate_success
        from zerodex.sim.scenarios.spec import subtask_spec
        from zerodex.sim.world import TABLE_TOP_Z_M

        out = []
        for i, t in enumerate(self.spec.subtasks):
            name = t.roles.get("tool") or t.roles.get("target")
            for obj in self.scene.instances.get(name, [name]):
                on_table = bool(self.scene.world.T_world_obj(obj)[2, 3] > TABLE_TOP_Z_M - 0.1)
                done = on_table and bool(evaluate_success(subtask_spec(self.spec, i), self.scene.world, None,
                                                          self.scene.instances)["success"])
                out.append((obj, done, on_table))
        return out

    def _apply(self, attempt: int) -> SceneChange | None:
        state = self._subtask_state()
        last = self._last_attempted()
        free = [o for o in self.scene.world.objects if not self._fixed(o)]
        if self.kind == "move_placed":
            choices = [o for o, done, on in state if done and o in free]
        elif self.kind == "add_object":
            choices = [o for o in self._parked]
        else:
            choices = [o for o, done, on in state if on and not done and o in free and o != last]
        if not choices:
            return None
        obj = choices[int(self.rng.integers(len(choices)))]
        before = tuple(float(v) for v in self.scene.world.T_world_obj(obj)[:3, 3])
        if self.kind == "remove_object":
            self._park(obj)
            what = f"a person took {obj} off the table"
        else:
            self._put_on_table(obj)
            if obj in self._parked:
                self._parked.remove(obj)
            what = f"a person {'put ' + obj + ' back on the table' if self.kind == 'move_placed' else 'brought ' + obj + ' to the table'}"
        after = tuple(float(v) for v in self.scene.world.T_world_obj(obj)[:3, 3])
        return SceneChange(attempt, self.kind, obj, before, after, what)

    def _last_attempted(self) -> str | None:
        return getattr(self.env, "last_grasped", None)

    def _fixed(self, name: str) -> bool:
        import mujoco

        m = self.scene.model
        bid = self.scene.world.object_body_ids[name]
        jnt = m.body_jntadr[bid]
        return bool(jnt < 0 or m.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_FREE)

    def _park(self, name: str) -> None:
        if name in self._parked:
            return
        T = self._start_T[name].copy()
        from zerodex.sim.world import TABLE_TOP_Z_M

        T[:3, 3] = [PARK_X_M, PARK_Y0_M - PARK_STEP_M * len(self._parked), T[2, 3] - TABLE_TOP_Z_M + 0.01]
        self.scene.world.set_object_pose(name, T)
        self._parked.append(name)

    def _put_on_table(self, name: str) -> None:
        world = self.scene.world
        others = [world.T_world_obj(o)[:3, 3] for o in world.objects if o != name]
        for _ in range(SPOT_TRIES):
            x = float(self.rng.uniform(*SPOT_X_M))
            y = float(self.rng.uniform(*SPOT_Y_M))
            if all(math.hypot(x - p[0], y - p[1]) >= SPOT_CLEARANCE_M for p in others):
                T = self._start_T[name].copy()
                T[0, 3], T[1, 3] = x, y
                T[2, 3] += 0.005
                world.set_object_pose(name, T)
                return
        raise SimError(f"perturbation: no free spot on the table for {name!r} after {SPOT_TRIES} tries")
