"""Each completed stage of an episode, written to the run directory so a run can be inspected and resumed.

`stages/<NN>_<stage>.pkl` holds the stage's value for `zerodex run --resume` (a pickle: read it
only from run directories you made), `stages/<NN>_<stage>.json` a summary for people and tools.
Both are written atomically; the JSON is written last, so its presence marks the stage complete.
"""

from __future__ import annotations

import copyreg
import json
import pickle
from pathlib import Path
from types import MappingProxyType
from typing import Any

from zerodex.atomic import write_bytes_atomic, write_json_atomic
from zerodex.execution.errors import ExecutionError
from zerodex.execution.stages import STAGES

STAGE_FOLDER = "stages"



def read_only_mapping(items: dict) -> MappingProxyType:
    """A read-only view of `items` (what an unpickled read-only mapping is rebuilt with)."""
    return MappingProxyType(items)


# Read-only mappings (frozen values use them) pickle as the plain dict they wrap.
copyreg.pickle(MappingProxyType, lambda m: (read_only_mapping, (dict(m),)))


class StageStore:
    """The stage records of one run directory."""

    def __init__(self, run_dir: str | Path) -> None:
        self.root = Path(run_dir) / STAGE_FOLDER

    def _paths(self, stage: str) -> tuple[Path, Path]:
        if stage not in STAGES:
            raise ExecutionError(f"stage store: unknown stage {stage!r} (stages: {', '.join(STAGES)})")
        stem = f"{STAGES.index(stage):02d}_{stage}"
        return self.root / f"{stem}.pkl", self.root / f"{stem}.json"

    def save(self, stage: str, value: Any, summary: dict[str, Any]) -> Path:
        """Record `stage` as complete with its value and a JSON summary; returns the summary's path."""
        pkl, js = self._paths(stage)
        self.root.mkdir(parents=True, exist_ok=True)
        write_bytes_atomic(pkl, pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))
        write_json_atomic(js, {"stage": stage, **summary})
        return js

    def save_failure(self, stage: str, summary: dict[str, Any]) -> Path:
        """Record why `stage` failed (`<NN>_<stage>.failed.json`); the stage stays incomplete."""
        _, js = self._paths(stage)
        self.root.mkdir(parents=True, exist_ok=True)
        return write_json_atomic(js.with_suffix(".failed.json"), {"stage": stage, **summary})

    def completed(self) -> tuple[str, ...]:
        """The stages recorded as complete, in execution order (a gap ends the sequence)."""
        done = []
        for stage in STAGES:
            pkl, js = self._paths(stage)
            if not (pkl.is_file() and js.is_file()):
                break
            done.append(stage)
        return tuple(done)

    def load(self, stage: str) -> Any:
        """The value recorded for `stage`."""
        pkl, js = self._paths(stage)
        if not (pkl.is_file() and js.is_file()):
            raise ExecutionError(f"{pkl.parent}: stage {stage!r} is not recorded as complete")
        try:
            return pickle.loads(pkl.read_bytes())
        except Exception as exc:  # a truncated or foreign file
            raise ExecutionError(f"{pkl}: cannot read the stage record ({type(exc).__name__}: {exc})") from None

    def summary(self, stage: str) -> dict[str, Any]:
        _, js = self._paths(stage)
        try:
            return json.loads(js.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise ExecutionError(f"{js}: cannot read the stage summary ({exc})") from None

    def clear_from(self, stage: str) -> None:
        """Forget `stage` and every later one (a resumed run redoes them)."""
        for later in STAGES[STAGES.index(stage):]:
            pkl, js = self._paths(later)
            for path in (pkl, js, js.with_suffix(".failed.json")):
                path.unlink(missing_ok=True)
