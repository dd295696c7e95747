"""The VLM layer: typed queries and answers, prompts, backends, reliability, response cache, call log."""

from zerodex.vlm.backend import VLMBackend, VLMReply
from zerodex.vlm.cache import ResponseCache, cache_key
from zerodex.vlm.calllog import CallLog, CallRecord, summarize_calls, summary_table
from zerodex.vlm.coords import (
    ADAPTERS,
    CoordinateAdapter,
    adapter_for_model,
    get_adapter,
)
from zerodex.vlm.errors import (
    VLMAnswerError,
    VLMBackendError,
    VLMCacheError,
    VLMCacheMiss,
    VLMConfigError,
    VLMError,
    VLMQueryError,
    VLMRateLimitError,
    VLMTimeoutError,
    VLMTransportError,
)
from zerodex.vlm.factory import BACKENDS, make_backend
from zerodex.vlm.gemini import DEFAULT_GEMINI_MODEL, GeminiBackend
from zerodex.vlm.images import ResizePolicy
from zerodex.vlm.latency import LatencyBackend
from zerodex.vlm.openai_compat import OpenAICompatBackend
from zerodex.vlm.parsing import ParseOutcome, extract_json, parse_answer
from zerodex.vlm.prompts import RenderedPrompt, load_template, render_prompt
from zerodex.vlm.queries import (
    QUERY_TYPES,
    GraspAffordanceAnswer,
    GraspAffordanceQuery,
    LocatedPoint,
    LongHorizonAnswer,
    LongHorizonQuery,
    Marker,
    PlanStep,
    PointsAnswer,
    PointTarget,
    QueryImage,
    RayVoteAnswer,
    RayVoteQuery,
    ReferencePointsQuery,
    RoleObject,
    RolesPlanAnswer,
    RolesPlanQuery,
    ViewDescription,
    ViewPointsQuery,
    VLMAnswer,
    VLMQuery,
    point_targets_from_plan,
)
from zerodex.vlm.reliability import RateLimiter, RetryPolicy
from zerodex.vlm.schema import answer_schema

__all__ = [
    "ADAPTERS",
    "BACKENDS",
    "DEFAULT_GEMINI_MODEL",
    "CoordinateAdapter",
    "GeminiBackend",
    "LatencyBackend",
    "OpenAICompatBackend",
    "ParseOutcome",
    "RateLimiter",
    "RenderedPrompt",
    "ResizePolicy",
    "ResponseCache",
    "RetryPolicy",
    "adapter_for_model",
    "answer_schema",
    "cache_key",
    "extract_json",
    "get_adapter",
    "load_template",
    "make_backend",
    "parse_answer",
    "render_prompt",
    "QUERY_TYPES",
    "CallLog",
    "CallRecord",
    "GraspAffordanceAnswer",
    "GraspAffordanceQuery",
    "LocatedPoint",
    "LongHorizonAnswer",
    "LongHorizonQuery",
    "Marker",
    "PlanStep",
    "PointTarget",
    "PointsAnswer",
    "QueryImage",
    "RayVoteAnswer",
    "RayVoteQuery",
    "ReferencePointsQuery",
    "RoleObject",
    "RolesPlanAnswer",
    "RolesPlanQuery",
    "VLMAnswer",
    "VLMAnswerError",
    "VLMBackend",
    "VLMBackendError",
    "VLMCacheError",
    "VLMCacheMiss",
    "VLMConfigError",
    "VLMError",
    "VLMQuery",
    "VLMQueryError",
    "VLMRateLimitError",
    "VLMReply",
    "VLMTimeoutError",
    "VLMTransportError",
    "ViewDescription",
    "ViewPointsQuery",
    "point_targets_from_plan",
    "summarize_calls",
    "summary_table",
]
