"""The long-horizon benchmark: scenarios with subtasks x seeds, the closed loop on the simulator.

Per episode: a `LongHorizonSimEnv` (perturbations on or off), its simulated VLM (profile
`long_horizon` by default), `run_long_horizon` with the single-step pipeline, then simulator truth:
which subtasks are achieved at the end (in play only: a subtask whose object a person took away
is moot), and for each decision whether the verifier's outcome matched the truth. Rows have the
issue's shape (docs/long-horizon.md):

    step_success            per plan position i: [k, n] subtasks achieved at the end among those
                            attempted at position i (the attempts it took are in `attempts_per_step`)
    end_to_end_success_frac every in-play subtask achieved and the loop ended with done
    decisions_confusion     true outcome ("succeeded" / "failed") -> the loop's final decision -> count
    verifier_errors         verifications whose outcome disagreed with the truth
    recovered_after_verifier_error_frac   of the episodes with a verifier error, those that ended done
                            with every subtask achieved
    errors                  the episodes that crashed (outcome "error"): seed and message
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

#: The long scenarios, in report order.
LONG_SCENARIOS = ("organize_objects", "cooking", "clear_and_sweep")


@dataclass
class EpisodeResult:
    scenario: str
    seed: int
    perturb: bool
    outcome: str
    success: bool
    retries: int
    replans: int
    attempts: int
    per_position: list[tuple[int, bool]] = field(default_factory=list)
    confusion: list[tuple[str, str]] = field(default_factory=list)
    verifier_errors: int = 0
    changes: list[dict[str, Any]] = field(default_factory=list)
    wall_s: float = 0.0
    error: str | None = None

    def to_json(self) -> dict[str, Any]:
        return dict(self.__dict__)


def run_episode(scenario: str, seed: int, perturb: bool, run_dir: Path, profile: str = "long_horizon",
                views: int = 5, on_event: Callable[[str, dict], None] | None = None) -> EpisodeResult:
    """One episode (see the module docstring); the run directory holds the loop's records."""
    from zerodex.execution.closed_loop import run_long_horizon
    from zerodex.sim.long_horizon_env import LongHorizonSimEnv

    t0 = time.perf_counter()
    env = LongHorizonSimEnv(scenario, seed, perturb=perturb, views=views, record_video=run_dir / "video")
    truths: list[bool] = []

    try:
        def after(k: int) -> None:
            env.after_attempt(k)

        def sink(kind: str, data: dict) -> None:
            if kind == "decision":
                # simulator truth of the judged subtask, read at the same state the verifier saw
                status = {s["instruction"].strip().lower(): s for s in env.subtask_status()}
                s = status.get(data["subtask"]["instruction"].strip().lower())
                truths.append(bool(s and s["done"]))
            if on_event is not None:
                on_event(kind, data)

        report = run_long_horizon(env, env.vlm(profile), env.instruction, run_dir, between_steps=after, on_event=sink)
        status = env.subtask_status()
        in_play = [s for s in status if s["in_play"]]
        success = report.done and all(s["done"] for s in in_play)
        per_position = []
        done_now = {s["instruction"].strip().lower(): s["done"] for s in status}
        seen = []
        for d in report.decisions:
            key = d.subtask.instruction.strip().lower()
            if key not in seen:
                seen.append(key)
        for i, key in enumerate(seen):
            per_position.append((i, bool(done_now.get(key, False))))
        confusion = []
        errors = 0
        for d, truth in zip(report.decisions, truths):
            true = "succeeded" if truth else "failed"
            confusion.append((true, d.decision))
            if (d.verifier_outcome == "succeeded") != truth:
                errors += 1
        return EpisodeResult(scenario, seed, perturb, report.outcome, success, report.retries_used, report.replans,
                             report.attempts, per_position, confusion, errors,
                             [c.to_json() for c in env.perturber.changes], time.perf_counter() - t0)
    finally:
        env.close()


def run_episode_safely(scenario: str, seed: int, perturb: bool, run_dir: Path, profile: str = "long_horizon") -> EpisodeResult:
    """`run_episode`, with a crash counted against its own episode (outcome "error", the message
    kept) instead of ending the benchmark."""
    t0 = time.perf_counter()
    try:
        return run_episode(scenario, seed, perturb, run_dir, profile)
    except Exception as exc:  # noqa: BLE001 (one episode's crash is that episode's result)
        return EpisodeResult(scenario, seed, perturb, "error", False, 0, 0, 0, wall_s=time.perf_counter() - t0,
                             error=f"{type(exc).__name__}: {exc}")


def aggregate(results: list[EpisodeResult]) -> list[dict[str, Any]]:
    """Rows of the issue's JSON, one per (scenario, perturb)."""
    rows = []
    keys = sorted({(r.scenario, r.perturb) for r in results}, key=lambda k: (LONG_SCENARIOS.index(k[0]) if k[0] in LONG_SCENARIOS else 99, k[1]))
    for scenario, perturb in keys:
        rs = [r for r in results if r.scenario == scenario and r.perturb == perturb]
        n_pos = max((len(r.per_position) for r in rs), default=0)
        steps = [[sum(1 for r in rs if len(r.per_position) > i and r.per_position[i][1]),
                  sum(1 for r in rs if len(r.per_position) > i)] for i in range(n_pos)]
        confusion: dict[str, dict[str, int]] = {}
        for r in rs:
            for true, decided in r.confusion:
                confusion.setdefault(true, {}).setdefault(decided, 0)
                confusion[true][decided] += 1
        with_errors = [r for r in rs if r.verifier_errors]
        rows.append({
            "scenario": scenario, "perturb": perturb, "episodes": len(rs), "step_success": steps,
            "end_to_end_success_frac": sum(r.success for r in rs) / len(rs),
            "retries_mean": sum(r.retries for r in rs) / len(rs), "replans_mean": sum(r.replans for r in rs) / len(rs),
            "decisions_confusion": confusion, "verifier_errors": sum(r.verifier_errors for r in rs),
            "recovered_after_verifier_error_frac": (sum(r.success for r in with_errors) / len(with_errors)) if with_errors else None,
            "outcomes": {o: sum(r.outcome == o for r in rs) for o in sorted({r.outcome for r in rs})},
            "wall_s_per_episode": sum(r.wall_s for r in rs) / len(rs),
            "errors": [{"seed": r.seed, "error": r.error} for r in rs if r.error],
        })
    return rows


def run_long_horizon_bench(scenarios: tuple[str, ...], seeds: tuple[int, ...], perturb: bool, out: Path,
                           profile: str = "long_horizon", progress: Callable[[int, int], None] | None = None,
                           workers: int = 1) -> dict[str, Any]:
    """Every scenario x seed (each episode is minutes of physics and planning): in this process with
    `workers` 1, else in that many spawned processes, one episode each at a time; the episodes come
    back in scenario and seed order either way."""
    if workers < 1:
        raise ValueError(f"long-horizon bench: workers must be at least 1, got {workers}")
    jobs = [(scenario, seed) for scenario in scenarios for seed in seeds]
    total = len(jobs)

    def run_dir(scenario: str, seed: int) -> Path:
        return out / f"{scenario}_{seed}{'_perturb' if perturb else ''}"

    done: dict[tuple[str, int], EpisodeResult] = {}
    if workers == 1:
        for scenario, seed in jobs:
            done[(scenario, seed)] = run_episode_safely(scenario, seed, perturb, run_dir(scenario, seed), profile)
            if progress is not None:
                progress(len(done), total)
    else:
        from concurrent.futures import as_completed

        from zerodex.processes import worker_pool

        with worker_pool(workers) as pool:
            futures = {pool.submit(run_episode_safely, scenario, seed, perturb, run_dir(scenario, seed), profile): (scenario, seed)
                       for scenario, seed in jobs}
            for future in as_completed(futures):
                done[futures[future]] = future.result()
                if progress is not None:
                    progress(len(done), total)
    results = [done[job] for job in jobs]
    return {"vlm": f"simulated VLM sim:{profile}", "results": aggregate(results), "episodes": [r.to_json() for r in results]}
