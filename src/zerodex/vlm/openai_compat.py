"""OpenAI-compatible chat-completions backend (vLLM, SGLang, Ollama, LM Studio, OpenAI).

Configured by `base_url` (e.g. http://localhost:8000/v1), `model` and a key (argument, else
OPENAI_API_KEY; local servers that need none get the placeholder "EMPTY"). Images go inline as
base64 data URLs, each after a text line naming its camera, then the rendered prompt.

Structured output, `response_format` = "json_schema" (default: the answer's schema in strict
form), "json_object", or "none". A server that rejects the json_schema format with HTTP 400 or
422 is asked again at once without it, and this backend stays on plain output from then on (the
prompt still carries the schema, and parsing is tolerant).

Coordinates: `adapter` names the model's native convention (`zerodex.vlm.coords`): "yx1000"
(ours), "qwen2.5-vl" (absolute pixels of the image as sent, x first; images are then sent with
sides rounded to multiples of 28 so the model's processor does not resize them again),
"qwen3-vl" (0..1000, x first) or "molmo" (percent, x first); None guesses from the model name.
"""

from __future__ import annotations

import base64
from typing import Any

from zerodex.vlm.cache import ResponseCache
from zerodex.vlm.calllog import CallLog
from zerodex.vlm.coords import adapter_for_model
from zerodex.vlm.errors import (
    VLMBackendError,
    VLMConfigError,
    VLMTimeoutError,
    VLMTransportError,
)
from zerodex.vlm.images import ResizePolicy
from zerodex.vlm.reliability import Failure, RetryPolicy
from zerodex.vlm.remote import GenerationRequest, RawOutput, RemoteBackend, view_caption
from zerodex.vlm.secrets import api_key_from_env, register_secret
from zerodex.vlm.transport import classify_status, classify_transport

OPENAI_KEY_ENV = ("OPENAI_API_KEY",)
RESPONSE_FORMATS = ("json_schema", "json_object", "none")


class OpenAICompatBackend(RemoteBackend):
    """Chat completions on any OpenAI-compatible server; see the module docstring."""

    name = "openai"

    def __init__(
        self,
        *,
        model: str,
        base_url: str | None = None,
        api_key: str | None = None,
        adapter: str | None = None,
        response_format: str = "json_schema",
        temperature: float | None = 0.0,
        max_tokens: int | None = 2048,
        resize: ResizePolicy | None = None,
        timeout_s: float = 60.0,
        retry: RetryPolicy | None = None,
        requests_per_minute: float | None = None,
        max_concurrency: int = 8,
        cache: ResponseCache | None = None,
        call_log: CallLog | None = None,
        reask: bool = True,
    ) -> None:
        adapter_name = adapter or adapter_for_model(model or "")
        if resize is None:
            resize = ResizePolicy(multiple_of=28) if adapter_name == "qwen2.5-vl" else ResizePolicy()
        super().__init__(
            model=model,
            adapter=adapter_name,
            resize=resize,
            timeout_s=timeout_s,
            retry=retry,
            requests_per_minute=requests_per_minute,
            max_concurrency=max_concurrency,
            cache=cache,
            call_log=call_log,
            reask=reask,
        )
        if response_format not in RESPONSE_FORMATS:
            raise VLMConfigError(f"openai: response_format must be one of {list(RESPONSE_FORMATS)}, got {response_format!r}")
        self.response_format = response_format
        self.active_format = response_format
        self.strict_schema = response_format == "json_schema"
        self.temperature = temperature
        self.max_tokens = max_tokens
        self.base_url = base_url
        key = api_key or api_key_from_env(OPENAI_KEY_ENV) or "EMPTY"
        register_secret(key)
        self._key = key
        self._sdk_client = self._make_client()  # fail early on bad configuration

    def _make_client(self) -> Any:
        import openai

        try:
            return openai.AsyncOpenAI(base_url=self.base_url, api_key=self._key, max_retries=0, timeout=self.timeout_s + 5.0)
        except Exception as exc:
            raise VLMConfigError(f"openai: cannot create the client: {type(exc).__name__}") from None

    async def _close_client(self, client: Any) -> None:
        await client.close()

    def _generation_settings(self) -> dict[str, Any]:
        return {"temperature": self.temperature, "max_tokens": self.max_tokens, "response_format": self.response_format}

    def _messages(self, request: GenerationRequest) -> list[dict[str, Any]]:
        content: list[dict[str, Any]] = []
        n = len(request.images)
        for i, img in enumerate(request.images):
            content.append({"type": "text", "text": view_caption(img, i, n)})
            url = f"data:{img.mime_type};base64,{base64.b64encode(img.data).decode('ascii')}"
            content.append({"type": "image_url", "image_url": {"url": url}})
        content.append({"type": "text", "text": request.prompt.text})
        messages: list[dict[str, Any]] = [{"role": "user", "content": content}]
        if request.previous_text is not None and request.correction is not None:
            messages.append({"role": "assistant", "content": request.previous_text or " "})
            messages.append({"role": "user", "content": request.correction})
        return messages

    def _format_param(self, request: GenerationRequest) -> dict[str, Any] | None:
        if self.active_format == "json_schema":
            return {
                "type": "json_schema",
                "json_schema": {"name": f"zerodex_{request.prompt.kind}", "schema": request.prompt.schema, "strict": True},
            }
        if self.active_format == "json_object":
            return {"type": "json_object"}
        return None

    async def _generate(self, request: GenerationRequest) -> RawOutput:
        import openai

        body: dict[str, Any] = {"model": self.model, "messages": self._messages(request)}
        if self.temperature is not None:
            body["temperature"] = self.temperature
        if self.max_tokens is not None:
            body["max_tokens"] = self.max_tokens
        fmt = self._format_param(request)
        try:
            completion = await self._post({**body, **({"response_format": fmt} if fmt else {})})
        except (openai.BadRequestError, openai.UnprocessableEntityError):
            if fmt is None or self.active_format != "json_schema":
                raise
            self.active_format = "none"  # the server does not take a JSON schema: plain output from now on
            completion = await self._post(body)
        choices = getattr(completion, "choices", None) or []
        text = ""
        if choices:
            message = getattr(choices[0], "message", None)
            text = (getattr(message, "content", None) or "") if message is not None else ""
        usage = getattr(completion, "usage", None)
        return RawOutput(
            text=text,
            tokens_in=getattr(usage, "prompt_tokens", None) if usage else None,
            tokens_out=getattr(usage, "completion_tokens", None) if usage else None,
        )

    async def _post(self, body: dict[str, Any]) -> Any:
        # The client's documented low-level request (auth, timeout, error mapping as for
        # chat.completions.create) without the typed-parameter transform, which walks every
        # base64 image string and costs ~10 ms per call; the body is already plain JSON.
        from openai.types.chat import ChatCompletion

        return await self._client().post("/chat/completions", body=body, cast_to=ChatCompletion)

    def _classify(self, exc: BaseException) -> Failure:
        import openai

        backend = f"openai {self.model}"
        if isinstance(exc, openai.APITimeoutError):
            return Failure(VLMTimeoutError(f"{backend}: request timed out", backend=backend), retryable=True)
        if isinstance(exc, openai.APIStatusError):
            return classify_status(int(exc.status_code), str(exc.message), backend, getattr(exc.response, "headers", None))
        if isinstance(exc, openai.APIConnectionError):
            return Failure(VLMTransportError(f"{backend}: connection error: {exc}", backend=backend), retryable=True)
        failure = classify_transport(exc, backend)
        if failure is not None:
            return failure
        return Failure(VLMBackendError(f"{backend}: {type(exc).__name__}: {exc}", backend=backend), retryable=False)

