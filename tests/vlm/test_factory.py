"""make_backend: each family by name, with the missing piece named in the error."""

from __future__ import annotations

import pytest

from tests.vlm.helpers import FAKE_GEMINI_KEY
from zerodex.vlm.cache import ResponseCache
from zerodex.vlm.errors import VLMConfigError
from zerodex.vlm.factory import make_backend
from zerodex.vlm.gemini import DEFAULT_GEMINI_MODEL, GeminiBackend
from zerodex.vlm.openai_compat import OpenAICompatBackend


def test_gemini_and_openai_get_the_shared_options(monkeypatch, tmp_path):
    monkeypatch.setenv("GEMINI_API_KEY", FAKE_GEMINI_KEY)
    cache = ResponseCache(tmp_path)
    g = make_backend("gemini", cache=cache, max_concurrency=3, requests_per_minute=30)
    assert isinstance(g, GeminiBackend) and g.model == DEFAULT_GEMINI_MODEL
    assert g.cache is cache and g.max_concurrency == 3 and g.limiter is not None
    o = make_backend("openai", model="Qwen/Qwen2.5-VL-7B-Instruct", base_url="http://127.0.0.1:1/v1")
    assert isinstance(o, OpenAICompatBackend) and o.adapter.name == "qwen2.5-vl" and o.resize.multiple_of == 28


@pytest.mark.parametrize(
    "name,kwargs,message",
    [
        ("gemini", {}, "GEMINI_API_KEY"),
        ("openai", {}, "--model"),
        ("sim", {}, "simulated capture"),
        ("sim", {"truth": object()}, "ground truth"),
        ("llava", {}, "known: gemini, openai, sim"),
    ],
)
def test_missing_configuration_is_a_config_error(name, kwargs, message):
    with pytest.raises(VLMConfigError, match=message):
        make_backend(name, **kwargs)
