"""The shared machinery of backends that call a model over the network (Gemini, OpenAI-compatible).

`RemoteBackend.respond(query)`:
  1. resizes and encodes the images (`ResizePolicy`), renders the prompt with the backend's
     coordinate adapter (`render_prompt`);
  2. looks the call up in the response cache (if one is attached and not "off"); a hit is parsed
     and returned without a request; replay-only and a miss raise `VLMCacheMiss`;
  3. sends the request (`_generate`, implemented per API) under the per-call timeout, the
     requests-per-minute cap and the retry policy (`call_with_retries`);
  4. parses the raw text tolerantly (`parse_answer`); if that fails, re-asks once, sending the
     previous answer and the list of problems; if that fails too, raises `VLMAnswerError`
     holding the last raw text;
  5. stores the accepted raw text in the cache.
Subclasses implement `_generate(request) -> RawOutput` and `_classify(exc) -> Failure`.
"""

from __future__ import annotations

import asyncio
import random
from abc import abstractmethod
from dataclasses import dataclass, replace
from typing import Any

from zerodex.vlm.backend import VLMBackend, VLMReply
from zerodex.vlm.cache import ResponseCache, cache_key
from zerodex.vlm.calllog import CallLog
from zerodex.vlm.coords import get_adapter
from zerodex.vlm.errors import VLMAnswerError, VLMBackendError, VLMCacheError, VLMConfigError
from zerodex.vlm.images import ResizePolicy, SentImage, prepare_image
from zerodex.vlm.parsing import parse_answer, reask_text
from zerodex.vlm.prompts import RenderedPrompt, render_prompt
from zerodex.vlm.queries import VLMQuery
from zerodex.vlm.reliability import Failure, RateLimiter, RetryPolicy, call_with_retries
from zerodex.vlm.transport import url_for_messages


@dataclass(frozen=True)
class GenerationRequest:
    """One request to the model: the prompt, the images as sent, and for a re-ask the previous
    raw answer and the correction message."""

    prompt: RenderedPrompt
    images: tuple[SentImage, ...]
    previous_text: str | None = None
    correction: str | None = None


@dataclass(frozen=True)
class RawOutput:
    """The model's raw text and token counts (None where the server does not say)."""

    text: str
    tokens_in: int | None = None
    tokens_out: int | None = None


class RemoteBackend(VLMBackend):
    """Base of network backends; see the module docstring."""

    #: Whether prompts carry the strict (OpenAI structured outputs) form of the schema.
    strict_schema: bool = False

    def __init__(
        self,
        *,
        model: str,
        adapter: str = "yx1000",
        resize: ResizePolicy | None = None,
        timeout_s: float = 60.0,
        retry: RetryPolicy | None = None,
        requests_per_minute: float | None = None,
        max_concurrency: int = 8,
        cache: ResponseCache | None = None,
        call_log: CallLog | None = None,
        reask: bool = True,
    ) -> None:
        super().__init__(model=model, max_concurrency=max_concurrency, call_log=call_log)
        if not model:
            raise VLMConfigError(f"{self.name}: a model name is needed")
        if timeout_s <= 0:
            raise VLMConfigError(f"{self.name}: timeout_s must be > 0, got {timeout_s}")
        self.adapter = get_adapter(adapter)
        self.resize = resize or ResizePolicy()
        self.timeout_s = float(timeout_s)
        self.retry = retry or RetryPolicy()
        self.limiter = RateLimiter(requests_per_minute) if requests_per_minute else None
        self.cache = cache
        self.reask = reask
        self._rng = random.Random(self.retry.seed)
        self._sdk_client: Any = None
        self._client_loop: asyncio.AbstractEventLoop | None = None

    # ---- per API -----------------------------------------------------------------------------

    @abstractmethod
    async def _generate(self, request: GenerationRequest) -> RawOutput:
        """Send one request; raise the SDK's exceptions (classified by `_classify`)."""

    @abstractmethod
    def _classify(self, exc: BaseException) -> Failure:
        """Map an exception raised by `_generate` to a typed, possibly retryable failure."""

    @abstractmethod
    def _make_client(self) -> Any:
        """A new SDK client (raise `VLMConfigError` when it cannot be made)."""

    async def _close_client(self, client: Any) -> None:
        """Close an SDK client; the default does nothing."""

    def _client(self) -> Any:
        """The SDK client of the running event loop. SDK async clients hold connections bound to
        the loop that opened them, so each new loop (each `ask_sync`, say) gets its own client; the
        current one is kept referenced (an unreferenced genai.Client closes itself)."""
        loop = asyncio.get_running_loop()
        if self._sdk_client is None or (self._client_loop is not None and self._client_loop is not loop):
            self._sdk_client = self._make_client()
        self._client_loop = loop
        return self._sdk_client

    async def aclose(self) -> None:
        client, self._sdk_client, self._client_loop = self._sdk_client, None, None
        if client is not None:
            try:
                await self._close_client(client)
            except Exception:  # closing is best effort; nothing is lost if it fails
                pass

    def _generation_settings(self) -> dict[str, Any]:
        """API-specific generation settings for the cache key (no secrets)."""
        return {}

    # ---- shared ------------------------------------------------------------------------------

    def settings(self) -> dict[str, Any]:
        return {
            **self._generation_settings(),
            "adapter": self.adapter.name,
            "resize_max_side_px": self.resize.max_side_px,
            "resize_multiple_of": self.resize.multiple_of,
        }

    async def respond(self, query: VLMQuery) -> VLMReply:
        # encoding is CPU work: off the event loop, so concurrent calls keep their requests going
        sent = await asyncio.to_thread(lambda: tuple(prepare_image(img, self.resize) for img in query.images))
        size = (sent[0].width_px, sent[0].height_px)
        prompt = render_prompt(query, adapter=self.adapter, image_size_px=size, strict_schema=self.strict_schema)
        key = None
        if self.cache is not None and self.cache.mode != "off":
            key = cache_key(
                backend=self.name,
                model=self.model,
                settings=self.settings(),
                template_tag=prompt.template_tag,
                prompt_text=prompt.text,
                image_sha256=[img.sha256() for img in query.images],
            )
            cached = self.cache.get(key)
            if cached is not None:
                outcome = parse_answer(query, cached.raw_text, adapter=self.adapter, image_size_px=size)
                if outcome.answer is None:
                    raise VLMCacheError(
                        f"cache entry {self.cache.path_for(key)} no longer parses as a {query.kind} answer: "
                        + "; ".join(outcome.problems)
                    )
                return VLMReply(outcome.answer, cached.raw_text, cached.tokens_in, cached.tokens_out, cache_hit=True)

        request = GenerationRequest(prompt=prompt, images=sent)
        out, retries = await self._call(request)
        tokens_in, tokens_out = out.tokens_in, out.tokens_out
        outcome = parse_answer(query, out.text, adapter=self.adapter, image_size_px=size)
        reasks = 0
        if outcome.answer is None and self.reask:
            reasks = 1
            retry_request = replace(request, previous_text=out.text, correction=reask_text(outcome.problems))
            out, more = await self._call(retry_request)
            retries += more
            tokens_in = _add(tokens_in, out.tokens_in)
            tokens_out = _add(tokens_out, out.tokens_out)
            outcome = parse_answer(query, out.text, adapter=self.adapter, image_size_px=size)
        if outcome.answer is None:
            what = "after one re-ask" if reasks else "(re-ask disabled)"
            raise VLMAnswerError(
                f"{self.name} {self.model}: {query.kind} answer unusable {what}: " + "; ".join(outcome.problems),
                raw_text=out.text,
                kind=query.kind,
                problems=outcome.problems,
            )
        if key is not None and self.cache is not None:
            self.cache.put(
                key,
                raw_text=out.text,
                tokens_in=tokens_in,
                tokens_out=tokens_out,
                meta={
                    "backend": self.name,
                    "model": self.model,
                    "kind": query.kind,
                    "template": prompt.template_tag,
                    "views": list(query.view_names),
                    "settings": self.settings(),
                },
            )
        return VLMReply(outcome.answer, out.text, tokens_in, tokens_out, retries=retries, reasks=reasks)

    async def _call(self, request: GenerationRequest) -> tuple[RawOutput, int]:
        try:
            return await call_with_retries(
                lambda: self._generate(request),
                classify=self._classify,
                policy=self.retry,
                timeout_s=self.timeout_s,
                rng=self._rng,
                limiter=self.limiter,
                backend=f"{self.name} {self.model}",
            )
        except VLMBackendError as exc:
            # A failure at a server the user named (--base-url) says which one, without its key.
            base_url = getattr(self, "base_url", None)
            if base_url:
                exc.args = (f"{exc} [base URL {url_for_messages(base_url)}]",)
            raise


def _add(a: int | None, b: int | None) -> int | None:
    if a is None and b is None:
        return None
    return (a or 0) + (b or 0)


def view_caption(image: SentImage, index: int, count: int) -> str:
    """The text introducing an image in a multi-image request."""
    return f'Image {index + 1} of {count}: camera "{image.view}"'
