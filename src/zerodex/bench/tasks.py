"""The task benchmark: single-step scenarios x seeds x grounding methods, each episode run end to end
in physics and judged by the simulator (Tables 1 and 2 of the paper in shape).

Episodes are independent; `executor="local"` runs them in a process pool on this machine,
`executor="ray"` sends them to a Ray cluster (`RAY_ADDRESS`, else a local one; the optional extra
`zerodex[ray]`). The scenario files, success conditions and physics the benchmark runs on are
fingerprinted (`frozen_hash`): a change to them changes the hash printed with the table.
"""

from __future__ import annotations

import hashlib
import os
import time
from concurrent.futures import as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from zerodex.atomic import write_json_atomic
from zerodex.bench.episode import EPISODE_FILE, SINGLE_STEP_SCENARIOS, run_sim_episode
from zerodex.processes import worker_pool

#: The arms of the table: (method, views). "ours" is the Grounder's default (multi-view, mesh-aware).
ARMS = (("ours", 3), ("ours", 5), ("rgbd_stereo", 5))
STAGE_KEYS = ("grounding", "no_trajectory", "no_grasp", "motion_infeasible", "execution", "condition_not_met")


@dataclass(frozen=True)
class TaskBenchSettings:
    """What to run: scenarios, seeds, arms ((method, views) pairs), the workers and executor, where
    the episodes' run folders go (None: a temporary folder), and whether to record videos."""

    scenarios: tuple[str, ...] = SINGLE_STEP_SCENARIOS
    seeds: tuple[int, ...] = tuple(range(20))
    arms: tuple[tuple[str, int], ...] = ARMS
    workers: int = 2
    executor: str = "local"
    runs_dir: str | None = None
    video: bool = False
    grasp_method: str = "auto"
    region_points: str = "vertices"


@dataclass
class TaskBenchReport:
    results: list[dict[str, Any]]
    episodes: list[dict[str, Any]]
    frozen_hash: str
    wall_s: float
    stage_wall_s: dict[str, float] = field(default_factory=dict)


def frozen_hash() -> str:
    """sha256 (first 16 hex digits) of what the benchmark freezes: the scenario files and the
    modules that define the world's physics, the object library and the success conditions."""
    import zerodex.sim as sim_pkg

    root = Path(sim_pkg.__file__).parent
    files = sorted((root / "scenarios" / "data").glob("*.toml"))
    files += [root / "world.py", root / "ground_truth.py", root / "env.py"]
    files += sorted((root / "objects").rglob("*.py"))
    digest = hashlib.sha256()
    for path in files:
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def episode_jobs(settings: TaskBenchSettings) -> list[dict[str, Any]]:
    """One settings dict per episode, in table order."""
    jobs = []
    for scenario in settings.scenarios:
        for method, views in settings.arms:
            for seed in settings.seeds:
                jobs.append({"scenario": scenario, "seed": int(seed), "grounding": method, "views": int(views),
                             "vlm": "sim", "profile": "default", "grasp_method": settings.grasp_method,
                             "region_points": settings.region_points,
                             "video": settings.video})
    return jobs


def run_task_bench(settings: TaskBenchSettings, progress: Callable[[int, int, dict], None] | None = None) -> TaskBenchReport:
    """Run every episode, aggregate the rows (scenario x arm) and their failure breakdown."""
    import tempfile

    t0 = time.perf_counter()
    jobs = episode_jobs(settings)
    tmp = None
    if settings.runs_dir is None:
        tmp = tempfile.TemporaryDirectory(prefix="zerodex-bench-tasks-")
        runs_dir = Path(tmp.name)
    else:
        runs_dir = Path(settings.runs_dir)
    for job in jobs:
        job["run_dir"] = str(runs_dir / f"{job['scenario']}-{job['grounding']}-{job['views']}v-{job['seed']}")
    try:
        if settings.executor == "local":
            episodes = _run_local(jobs, settings.workers, progress)
        elif settings.executor == "ray":
            episodes = _run_ray(jobs, settings.workers, progress)
        else:
            raise ValueError(f"executor must be local or ray, got {settings.executor!r}")
    finally:
        if tmp is not None:
            tmp.cleanup()
    order = {(j["scenario"], j["grounding"], j["views"], j["seed"]): i for i, j in enumerate(jobs)}
    episodes.sort(key=lambda e: order[(e["scenario"], e["grounding_method"], e["views"], e["seed"])])
    return TaskBenchReport(aggregate(episodes), episodes, frozen_hash(), time.perf_counter() - t0, _stage_walls(episodes))


def aggregate(episodes: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows of the table: one per scenario x method x views, in first-seen order."""
    rows: dict[tuple, dict[str, Any]] = {}
    for e in episodes:
        key = (e["scenario"], e["grounding_method"], e["views"])
        row = rows.setdefault(key, {"scenario": key[0], "method": key[1], "views": key[2], "episodes": 0,
                                    "successes": 0, "failures": {}, "_wall": []})
        row["episodes"] += 1
        row["successes"] += int(bool(e["success"]))
        if not e["success"]:
            k = e.get("failure_key") or "condition_not_met"
            row["failures"][k] = row["failures"].get(k, 0) + 1
        row["_wall"].append(float(e.get("wall_s_total", 0.0)))
    out = []
    for row in rows.values():
        walls = row.pop("_wall")
        row["success_frac"] = row["successes"] / row["episodes"] if row["episodes"] else 0.0
        row["wall_s_per_episode"] = sum(walls) / len(walls) if walls else 0.0
        out.append(row)
    return out


def report_to_json(report: TaskBenchReport, machine: dict[str, Any]) -> dict[str, Any]:
    """The benchmark's JSON: machine, VLM label, the frozen hash, the rows, and one line per episode
    (`episodes`: scenario, method, views, seed, success, failure_key, wall_s)."""
    return {"machine": machine, "vlm": "simulated VLM (sim:default)", "frozen_hash": report.frozen_hash,
            "wall_s": report.wall_s, "stage_wall_s_mean": report.stage_wall_s, "results": report.results,
            "episodes": [episode_line(e) for e in report.episodes]}


def episode_line(doc: dict[str, Any]) -> dict[str, Any]:
    """The short record of one episode the benchmark's JSON lists: which one it was and how it ended."""
    return {"scenario": doc.get("scenario"), "method": doc.get("grounding_method"), "views": doc.get("views"),
            "seed": doc.get("seed"), "success": bool(doc.get("success")), "failure_key": doc.get("failure_key"),
            "wall_s": float(doc.get("wall_s_total", 0.0))}


def _episode(job: dict[str, Any]) -> dict[str, Any]:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    run_dir = Path(job["run_dir"])
    run_dir.mkdir(parents=True, exist_ok=True)
    settings = {k: v for k, v in job.items() if k != "run_dir"}
    try:
        doc = run_sim_episode(settings, run_dir)
    except Exception as exc:  # a crash is counted against its stage-less episode, and shown
        doc = crashed_episode(job, exc)
    doc["run_dir"] = str(run_dir)
    try:  # the episode's document beside its stages, as `zerodex run` leaves it
        write_json_atomic(run_dir / EPISODE_FILE, doc)
    except (OSError, TypeError, ValueError) as exc:  # the figures still reach the table
        doc["episode_file_error"] = f"{type(exc).__name__}: {exc}"
    return doc


def crashed_episode(job: dict[str, Any], exc: BaseException) -> dict[str, Any]:
    """The document of an episode that raised `exc` (or whose worker died): a failure keyed
    `crash:<exception type>`, with the message's start as its detail."""
    return {"scenario": job["scenario"], "seed": job["seed"], "grounding_method": job["grounding"],
            "views": job["views"], "success": False, "failure_key": f"crash:{type(exc).__name__}",
            "detail": str(exc)[:300], "wall_s_total": 0.0, "wall_s": {}, "run_dir": job.get("run_dir")}


def _run_local(jobs: list[dict[str, Any]], workers: int, progress) -> list[dict[str, Any]]:
    out = []
    if workers <= 1:
        for i, job in enumerate(jobs):
            out.append(_episode(job))
            if progress:
                progress(i + 1, len(jobs), out[-1])
        return out
    with worker_pool(workers) as pool:
        futures = [pool.submit(_episode, job) for job in jobs]
        for i, fut in enumerate(as_completed(futures)):
            out.append(fut.result())
            if progress:
                progress(i + 1, len(jobs), out[-1])
    return out


def _run_ray(jobs: list[dict[str, Any]], workers: int, progress) -> list[dict[str, Any]]:
    """Each episode as one Ray task on the cluster `RAY_ADDRESS` names, else on a local cluster of
    `workers` CPUs started here (and shut down at the end; usage statistics off). An episode whose
    task fails in Ray (a worker that died) is counted as a crash, as in the local pool."""
    try:
        import ray
    except ImportError:
        raise RuntimeError("--executor ray needs Ray: pip install 'zerodex[ray]' (or ray>=2.60); "
                           "RAY_ADDRESS picks the cluster, a local one is started otherwise") from None
    started = False
    if not ray.is_initialized():
        address = os.environ.get("RAY_ADDRESS")
        if address:
            ray.init(address=address)
        else:
            os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        started = True
    try:
        remote = ray.remote(num_cpus=1)(_episode)
        job_of = {remote.remote(job): job for job in jobs}
        pending = list(job_of)
        out = []
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            try:
                out.append(ray.get(done[0]))
            except ray.exceptions.RayError as exc:
                out.append(crashed_episode(job_of[done[0]], exc))
            if progress:
                progress(len(out), len(jobs), out[-1])
        return out
    finally:
        if started:
            ray.shutdown()


def _stage_walls(episodes: Sequence[dict[str, Any]]) -> dict[str, float]:
    sums: dict[str, list[float]] = {}
    for e in episodes:
        for stage, s in (e.get("wall_s") or {}).items():
            sums.setdefault(stage, []).append(float(s))
        if "build_s" in e:
            sums.setdefault("build", []).append(float(e["build_s"]))
    return {k: sum(v) / len(v) for k, v in sums.items()}
