"""A long scenario as an `Env` whose captures also refresh the simulated VLM's ground truth.

    env = LongHorizonSimEnv("organize_objects", seed=0, perturb=True)
    vlm = env.vlm(profile="long_horizon")          # a LongHorizonSimVLM over the first capture
    run_long_horizon(env, vlm, env.instruction, run_dir, between_steps=env.after_attempt)

Every `capture()` renders the rig once and rebuilds the `LongHorizonTruth` from the same render
(with the last execution's pose history), so the simulated VLM answers from what the cameras saw
at the last capture, as a real model would. The `Perturber` parks the scenario's reserve objects
before the first capture and, with `perturb=True`, acts after attempts (`after_attempt`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from zerodex.capture import Capture
from zerodex.sim.env import SimEnv
from zerodex.sim.errors import SimError
from zerodex.sim.perturbation import Perturber, SceneChange


class LongHorizonSimEnv(SimEnv):
    """`SimEnv` of a long scenario (one with subtasks), with its perturbation model."""

    def __init__(self, scenario: str, seed: int, perturb: bool = False, **kwargs: Any) -> None:
        super().__init__(scenario, seed, **kwargs)
        if not self.scene.scenario.spec.subtasks:
            raise SimError(f"scenario '{scenario}' has no subtasks: it is not a long-horizon scenario")
        self.perturber = Perturber(self, seed, enabled=perturb)
        self.perturber.prepare()
        self._vlm: Any = None
        self.last_grasped: str | None = None

    @property
    def instruction(self) -> str:
        return self.scene.scenario.spec.instructions[0]

    def vlm(self, profile: str | Path | Any = "long_horizon", seed: int | None = None) -> Any:
        """The simulated VLM bound to this env's captures (made once)."""
        from zerodex.sim.sim_vlm.long_horizon import LongHorizonSimVLM, observe_long_horizon

        if self._vlm is None:
            self._vlm = LongHorizonSimVLM(observe_long_horizon(self.scene, history=self._pose_history), profile=profile,
                                          seed=self.seed if seed is None else seed)
        return self._vlm

    def capture(self) -> Capture:
        from zerodex.sim.sim_vlm.long_horizon import observe_long_horizon

        views = self.scene.render(depth=True, segmentation=True)
        cap = self.scene.capture(views, depth=True)
        if self._vlm is not None:
            self._vlm.update(observe_long_horizon(self.scene, views, history=self._pose_history))
        return cap

    def execute(self, trajectory: Any) -> Any:
        self.last_grasped = next((s.holding for s in trajectory.spans if s.holding), None)
        return super().execute(trajectory)

    def after_attempt(self, attempt: int) -> SceneChange | None:
        """The person's turn after attempt `attempt` (None: nothing changed)."""
        return self.perturber.after_attempt(attempt)

    def subtask_status(self) -> list[dict[str, Any]]:
        """Simulator truth per subtask: instruction, objects, done, in play (for bench/ and the CLI)."""
        from zerodex.sim.sim_vlm.long_horizon import observe_long_horizon

        truth = observe_long_horizon(self.scene, history=self._pose_history)
        return [{"instruction": s.instruction, "objects": list(s.objects), "done": s.done, "in_play": s.in_play}
                for s in truth.subtasks]
