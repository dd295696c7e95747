"""Execution: the single-step pipeline from an instruction to an executed plan, stage by stage."""

from zerodex.execution.errors import ExecutionError
from zerodex.execution.grasp_input import GraspProblem, grasp_object_from_known, grasp_problem, ranked_candidates
from zerodex.execution.pipeline import EpisodeReport, PipelineSettings, run_single_step
from zerodex.execution.stage_store import StageStore
from zerodex.execution.stages import FAILURE_CODES, STAGES, StageFailure

__all__ = [
    "FAILURE_CODES",
    "STAGES",
    "EpisodeReport",
    "ExecutionError",
    "GraspProblem",
    "PipelineSettings",
    "StageFailure",
    "StageStore",
    "grasp_object_from_known",
    "grasp_problem",
    "ranked_candidates",
    "run_single_step",
]
