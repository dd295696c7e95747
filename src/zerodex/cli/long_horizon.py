"""The long-horizon part of `zerodex run`: a scenario with subtasks run through the closed loop, its
decisions shown live. `run_long_horizon_cmd(...)` is what `zerodex run` calls when the scenario has steps."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

#: Colours of the loop's decisions in the live display.
DECISION_STYLE = {"continue": "green", "retry": "yellow", "defer": "cyan", "replan": "magenta", "done": "bold green"}


def run_long_horizon_cmd(scenario: str, seed: int, out: Path, perturb: bool = False, vlm: str = "sim",
                         profile: str = "long_horizon", views: int = 5, json_out: bool = False,
                         recover: bool = True, hold_scale: float | None = None) -> dict[str, Any]:
    """Run one long episode in the simulator with the simulated VLM; print each decision as it is
    made (stderr when `json_out`), then a summary; returns the report's JSON (with the truth per
    subtask). recover: back out home after an execution that stops part-way; hold_scale: how firmly a
    power grasp is held (None: the pipeline's default); both the pipeline's settings."""
    from rich.console import Console

    from zerodex.cli.common import console, err_console, print_json
    from zerodex.errors import ZeroDexError
    from zerodex.execution.closed_loop import LoopSettings, run_long_horizon
    from zerodex.execution.pipeline import POWER_HOLD_SCALE, PipelineSettings
    from zerodex.sim.long_horizon_env import LongHorizonSimEnv

    if vlm != "sim":
        raise ZeroDexError(f"--vlm {vlm}: the long-horizon run in simulation uses the simulated VLM (sim) for now")
    show: Console = err_console if json_out else console
    env = LongHorizonSimEnv(scenario, seed, perturb=perturb, views=views, record_video=out / "video")

    def event(kind: str, data: dict[str, Any]) -> None:
        if kind == "plan":
            show.print(f"[bold]plan[/]: {data['scene']}", highlight=False)
            for i, t in enumerate(data["tasks"], 1):
                show.print(f"  {i}. {t}", highlight=False, markup=False)
        elif kind == "attempt":
            show.print(f"[cyan]attempt {data['attempt']}[/] {data['instruction']} (retries used {data['retries_used']})", highlight=False)
        elif kind == "decision":
            style = DECISION_STYLE.get(data["decision"], "white")
            over = " [red](verifier overruled)[/]" if data["overruled"] else ""
            fail = f" step stopped at {data['step_failure']};" if data["step_failure"] else ""
            show.print(f"  ->{fail} verifier {data['verifier']['outcome']}, evidence "
                       f"{', '.join(data['evidence']['reasons']) or 'none'}{over}: [{style}]{data['decision']}[/] "
                       f"({data['reason']})", highlight=False)
        elif kind == "end":
            show.print(f"[bold]end[/]: {data['outcome']} ({data['detail']}); {data['attempts']} attempts, "
                       f"{data['retries_used']} retries, {data['replans']} replans, {data['wall_s']:.0f} s", highlight=False)

    def after(k: int) -> None:
        change = env.after_attempt(k)
        if change is not None:
            show.print(f"  [magenta]scene change[/]: {change.detail} (simulator)", highlight=False)
            with (out / "scene_changes.jsonl").open("a") as f:
                f.write(json.dumps(change.to_json()) + "\n")

    try:
        report = run_long_horizon(env, env.vlm(profile), env.instruction, out, between_steps=after, on_event=event,
                                  settings=LoopSettings(pipeline=PipelineSettings(
                                      recover_after_failure=recover,
                                      power_hold_scale=POWER_HOLD_SCALE if hold_scale is None else hold_scale)))
        status = env.subtask_status()
    finally:
        env.close()
    doc = {**report.to_json(), "truth": status, "vlm": f"simulated VLM sim:{profile}", "run_dir": str(out)}
    if json_out:
        print_json(doc)
    else:
        achieved = sum(s["done"] for s in status if s["in_play"])
        console.print(f"simulator: {achieved}/{sum(s['in_play'] for s in status)} subtasks achieved", highlight=False)
        console.print(str(out), highlight=False, markup=False)
    return doc
