"""Gemini backend through google-genai (default model gemini-robotics-er-2-preview).

The key comes from GEMINI_API_KEY, else GOOGLE_API_KEY (or the `api_key` argument); it is
registered for scrubbing and never stored elsewhere. Requests are `generateContent` calls
with the images inline (PNG after the resize policy, longest side <= 1024 px by default),
each preceded by a line naming its camera, then the rendered prompt; JSON output is asked with
`response_mime_type="application/json"` and the answer's JSON schema as
`response_json_schema`. Temperature, thinking budget or thinking level, and the output token
limit are configurable (None: the server's default). Gemini speaks our [y, x] 0..1000 natively,
which is normalized and so independent of the resize. `base_url` points the client elsewhere
(a proxy, or the loopback stub of the tests); the SDK's own retries are left off, ours apply.
One client per event loop, kept referenced while in use (an unreferenced `genai.Client`
closes itself).
"""

from __future__ import annotations

from typing import Any

from zerodex.vlm.cache import ResponseCache
from zerodex.vlm.calllog import CallLog
from zerodex.vlm.errors import VLMBackendError, VLMConfigError
from zerodex.vlm.images import ResizePolicy
from zerodex.vlm.reliability import Failure, RetryPolicy
from zerodex.vlm.remote import GenerationRequest, RawOutput, RemoteBackend, view_caption
from zerodex.vlm.secrets import api_key_from_env, register_secret
from zerodex.vlm.transport import classify_status, classify_transport

DEFAULT_GEMINI_MODEL = "gemini-robotics-er-2-preview"
GEMINI_KEY_ENV = ("GEMINI_API_KEY", "GOOGLE_API_KEY")


class GeminiBackend(RemoteBackend):
    """Gemini through google-genai; see the module docstring."""

    name = "gemini"

    def __init__(
        self,
        *,
        model: str = DEFAULT_GEMINI_MODEL,
        api_key: str | None = None,
        base_url: str | None = None,
        api_version: str = "v1beta",
        temperature: float | None = None,
        thinking_budget: int | None = None,
        thinking_level: str | None = None,
        max_output_tokens: int | None = None,
        resize: ResizePolicy | None = None,
        timeout_s: float = 60.0,
        retry: RetryPolicy | None = None,
        requests_per_minute: float | None = None,
        max_concurrency: int = 8,
        cache: ResponseCache | None = None,
        call_log: CallLog | None = None,
        reask: bool = True,
    ) -> None:
        super().__init__(
            model=model,
            adapter="yx1000",
            resize=resize,
            timeout_s=timeout_s,
            retry=retry,
            requests_per_minute=requests_per_minute,
            max_concurrency=max_concurrency,
            cache=cache,
            call_log=call_log,
            reask=reask,
        )
        key = api_key or api_key_from_env(GEMINI_KEY_ENV)
        if not key:
            raise VLMConfigError("gemini: no API key; set GEMINI_API_KEY or GOOGLE_API_KEY")
        register_secret(key)
        self.temperature = temperature
        self.thinking_budget = thinking_budget
        self.thinking_level = thinking_level
        self.max_output_tokens = max_output_tokens
        self.base_url = base_url
        from google import genai
        from google.genai import types

        self._types = types
        self._genai = genai
        self._key = key
        self._http_options = types.HttpOptions(
            base_url=base_url,
            api_version=api_version,
            timeout=int((self.timeout_s + 5.0) * 1000),  # ms; our own wait_for fires first
        )
        self._sdk_client = self._make_client()  # fail early on bad configuration

    def _make_client(self) -> Any:
        try:
            return self._genai.Client(api_key=self._key, http_options=self._http_options)
        except Exception as exc:
            raise VLMConfigError(f"gemini: cannot create the client: {type(exc).__name__}") from None

    async def _close_client(self, client: Any) -> None:
        await client.aio.aclose()

    def _generation_settings(self) -> dict[str, Any]:
        return {
            "temperature": self.temperature,
            "thinking_budget": self.thinking_budget,
            "thinking_level": self.thinking_level,
            "max_output_tokens": self.max_output_tokens,
            "response_json_schema": True,
        }

    def _config(self, request: GenerationRequest) -> Any:
        t = self._types
        thinking = None
        if self.thinking_budget is not None or self.thinking_level is not None:
            thinking = t.ThinkingConfig(thinking_budget=self.thinking_budget, thinking_level=self.thinking_level)
        return t.GenerateContentConfig(
            temperature=self.temperature,
            max_output_tokens=self.max_output_tokens,
            response_mime_type="application/json",
            response_json_schema=request.prompt.schema,
            thinking_config=thinking,
        )

    def _contents(self, request: GenerationRequest) -> list[Any]:
        t = self._types
        parts: list[Any] = []
        n = len(request.images)
        for i, img in enumerate(request.images):
            parts.append(t.Part.from_text(text=view_caption(img, i, n)))
            parts.append(t.Part.from_bytes(data=img.data, mime_type=img.mime_type))
        parts.append(t.Part.from_text(text=request.prompt.text))
        contents = [t.Content(role="user", parts=parts)]
        if request.previous_text is not None and request.correction is not None:
            contents.append(t.Content(role="model", parts=[t.Part.from_text(text=request.previous_text or " ")]))
            contents.append(t.Content(role="user", parts=[t.Part.from_text(text=request.correction)]))
        return contents

    async def _generate(self, request: GenerationRequest) -> RawOutput:
        response = await self._client().aio.models.generate_content(
            model=self.model, contents=self._contents(request), config=self._config(request)
        )
        try:
            text = response.text or ""
        except Exception:  # the SDK raises on some blocked or empty candidates
            text = ""
        usage = getattr(response, "usage_metadata", None)
        tokens_in = getattr(usage, "prompt_token_count", None) if usage else None
        out = [getattr(usage, "candidates_token_count", None), getattr(usage, "thoughts_token_count", None)] if usage else []
        known = [v for v in out if v is not None]
        return RawOutput(text=text, tokens_in=tokens_in, tokens_out=sum(known) if known else None)

    def _classify(self, exc: BaseException) -> Failure:
        from google.genai import errors as genai_errors

        backend = f"gemini {self.model}"
        if isinstance(exc, genai_errors.APIError):
            headers = getattr(getattr(exc, "response", None), "headers", None)
            return classify_status(int(exc.code or 0), str(exc.message or exc.status or ""), backend, headers)
        failure = classify_transport(exc, backend)
        if failure is not None:
            return failure
        return Failure(VLMBackendError(f"{backend}: {type(exc).__name__}: {exc}", backend=backend), retryable=False)

