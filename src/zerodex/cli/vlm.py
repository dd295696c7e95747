"""`zerodex vlm ...`: check a VLM backend's configuration with one small query; read call logs.

`zerodex vlm ping --backend gemini|openai|sim` sends one query and reports the answer, the
latency and the tokens. Without `--capture` the query is synthetic: a 320x240 grey image with a
red disc at a known place, and the backend is asked for the disc's centre (the report gives the
error in 0..1000 units, a quick check of the coordinate convention). With `--capture DIR` it is
the roles-and-plan query on that capture's images and instruction. The simulated VLM (`sim`,
from `zerodex.sim.sim_vlm`, imported only when asked for; see `backends.py`) answers from a
simulated capture's ground truth, so it needs `--capture`.
"""

from __future__ import annotations

import asyncio
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import typer
from rich.markup import escape
from rich.table import Table

from zerodex.cli.backends import BACKENDS, make_backend
from zerodex.cli.common import console, err_console, fail, json_safe, print_json
from zerodex.vlm.backend import VLMBackend
from zerodex.vlm.errors import VLMConfigError, VLMError
from zerodex.vlm.queries import (
    PointsAnswer,
    PointTarget,
    QueryImage,
    ReferencePointsQuery,
    RolesPlanAnswer,
    RolesPlanQuery,
    VLMQuery,
)

app = typer.Typer(help="VLM backends: check configuration, summarize call logs.", no_args_is_help=True)

#: Where the ping's synthetic red disc is, [y, x] in 0..1000 on its 320x240 image.
PING_DISC_YX_1000 = (625.0, 281.25)
#: The longest per-call timeout `vlm ping` accepts (one hour).
MAX_TIMEOUT_S = 3600.0


@app.command("ping")
def ping(
    backend: str = typer.Option("gemini", "--backend", help="gemini, openai or sim."),
    model: str | None = typer.Option(None, "--model", help="Model name (gemini default: gemini-robotics-er-2-preview)."),
    base_url: str | None = typer.Option(None, "--base-url", help="Server URL (openai: e.g. http://localhost:8000/v1)."),
    adapter: str | None = typer.Option(None, "--adapter", help="openai coordinate adapter: yx1000, qwen2.5-vl, qwen3-vl, molmo."),
    capture: Path | None = typer.Option(None, "--capture", help="Capture directory: ask roles-and-plan on it instead."),
    profile: str = typer.Option("default", "--profile", help="sim: noise profile name or TOML path."),
    seed: int = typer.Option(0, "--seed", min=0, help="sim: seed (0 or more)."),
    timeout_s: float = typer.Option(60.0, "--timeout-s", help=f"Per-call timeout in seconds (more than 0, at most {MAX_TIMEOUT_S:g})."),
    retries: int = typer.Option(2, "--retries", min=0, max=20, help="Retries on 429, 5xx and transport errors (0 to 20)."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
) -> None:
    """Send one small query to a backend and report the answer, latency and tokens."""
    from zerodex.vlm.reliability import RetryPolicy

    if not (math.isfinite(timeout_s) and 0 < timeout_s <= MAX_TIMEOUT_S):
        raise VLMConfigError(f"--timeout-s {timeout_s}: must be a number of seconds above 0 and at most {MAX_TIMEOUT_S:g}")
    if backend not in BACKENDS:
        raise VLMConfigError(f"--backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    cap = _load_capture(capture) if capture is not None else None
    retry = RetryPolicy(max_retries=retries)
    vlm = make_backend(backend, model=model, base_url=base_url, adapter=adapter, timeout_s=timeout_s, retry=retry,
                       truth=cap, profile=profile, seed=seed)
    query = _capture_query(cap) if cap is not None else ping_query()
    start = time.perf_counter()
    try:
        reply = asyncio.run(_ask_and_close(vlm, query))
        error: VLMError | None = None
    except VLMError as exc:
        reply, error = None, exc
    latency_s = time.perf_counter() - start
    result: dict[str, Any] = {
        "backend": vlm.name,
        "model": vlm.model,
        "query": query.kind,
        "ok": error is None,
        "latency_s": round(latency_s, 3),
    }
    if error is not None:
        result["error"] = f"{type(error).__name__}: {error}"
    else:
        result.update({"tokens_in": reply.tokens_in, "tokens_out": reply.tokens_out, "retries": reply.retries,
                       "reasks": reply.reasks, **_answer_summary(reply.answer)})
    if error is not None and json_out:  # the one JSON object of an error: {"error": {"type", "message"}}
        fail(_named_by_backend(vlm, error), 2, type(error).__name__)
    if json_out:
        print_json(result)
    else:
        table = Table(title=f"zerodex vlm ping: {vlm.name} {vlm.model}" + (" (simulated VLM)" if vlm.name == "sim" else ""))
        table.add_column("field")
        table.add_column("value")
        for k, v in result.items():
            table.add_row(k, str(v))
        console.print(table)
        if error is None:
            console.print(f"ok: {vlm.name} {vlm.model} answered a {query.kind} query in {latency_s:.2f} s", highlight=False, markup=False)
    if error is not None:
        fail(_named_by_backend(vlm, error), 2, type(error).__name__)


def _named_by_backend(vlm: Any, error: Exception) -> str:
    """The error's message, led by the backend and model once (remote backends already lead with them)."""
    prefix = f"{vlm.name} {vlm.model}"
    text = str(error)
    return text if text.startswith(prefix) else f"{prefix}: {text}"


@app.command("calls")
def calls(
    path: Path = typer.Argument(..., help="A call log (runs/<name>/vlm_calls.jsonl)."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
) -> None:
    """Summarize a run's VLM call log: calls, failures, cache hits, retries, latency, tokens.

    With --json, a number that is not finite in the log (NaN, inf) is reported as null. A log in a
    run directory whose run did not finish is read, with a note on stderr ("run_complete": false)."""
    from zerodex.run_folder import RunFolderError, read_marker
    from zerodex.vlm.calllog import CallLog, summarize_calls, summary_table

    records = CallLog.read(path)
    try:
        marker = read_marker(path.parent)
    except RunFolderError:
        marker = None
    complete = None if marker is None else marker.complete
    if complete is False:
        err_console.print(f"[yellow]note:[/] {escape(str(path.parent))}: the `zerodex {escape(marker.command)}` run that wrote this log "
                          "did not finish; the log holds the calls made until it stopped", highlight=False)
    if json_out:
        print_json(json_safe({"path": str(path), "run_complete": complete, "rows": summarize_calls(records)}))
        return
    console.print(summary_table(records, title=f"{path}: {len(records)} call(s)"))
    console.print(f"{len(records)} call(s), {sum(not r.ok for r in records)} failed, {sum(r.cache_hit for r in records)} cache hit(s)")


def ping_query() -> ReferencePointsQuery:
    """The synthetic ping query: find the centre of a red disc on a 320x240 grey image."""
    h, w = 240, 320
    yy, xx = np.mgrid[0:h, 0:w]
    cy = PING_DISC_YX_1000[0] / 1000.0 * h - 0.5
    cx = PING_DISC_YX_1000[1] / 1000.0 * w - 0.5
    img = np.full((h, w, 3), 128, dtype=np.uint8)
    img[(yy - cy) ** 2 + (xx - cx) ** 2 <= 18.0**2] = (220, 30, 30)
    return ReferencePointsQuery(
        instruction="point at the red disc",
        images=(QueryImage("ping", img),),
        targets=(PointTarget(name="disc_centre", step_index=0, label="GRASP", description="the centre of the red disc"),),
    )


def _capture_query(capture: Any) -> VLMQuery:
    images = tuple(QueryImage(name, capture.images[name]) for name in capture.camera_names)
    return RolesPlanQuery(instruction=capture.instruction or "describe the scene", images=images)


def _load_capture(path: Path) -> Any:
    from zerodex.capture import load_capture

    return load_capture(path)


def _answer_summary(answer: Any) -> dict[str, Any]:
    if isinstance(answer, PointsAnswer):
        point = answer.by_name().get("disc_centre")
        err = None
        if point is not None:
            err = float(np.hypot(point[0] - PING_DISC_YX_1000[0], point[1] - PING_DISC_YX_1000[1]))
        return {"point_yx_1000": point, "expected_yx_1000": list(PING_DISC_YX_1000),
                "error_1000": None if err is None else round(err, 1)}
    if isinstance(answer, RolesPlanAnswer):
        return {"best_view": answer.best_view, "need_tool": answer.need_tool,
                "plan": [s.label for s in answer.plan]}
    return {"answer": answer.model_dump(mode="json")}


async def _ask_and_close(vlm: VLMBackend, query: VLMQuery) -> Any:
    try:
        return await vlm.ask_reply(query)
    finally:
        await vlm.aclose()
