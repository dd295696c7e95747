"""make_backend: each family by name, with the missing piece named in the error; the registry."""

from __future__ import annotations

import pytest

from tests.vlm.helpers import FAKE_GEMINI_KEY
from zerodex.vlm.cache import ResponseCache
from zerodex.vlm.errors import VLMConfigError
from zerodex.vlm.factory import make_backend
from zerodex.vlm.registry import register_backend, registered_backends, unregister_backend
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
        ("llava", {}, "unknown backend 'llava'; known: gemini, openai"),
    ],
)
def test_missing_configuration_is_a_config_error(name, kwargs, message):
    with pytest.raises(VLMConfigError, match=message):
        make_backend(name, **kwargs)


@pytest.mark.parametrize(
    "kwargs,message",
    [({}, "simulated capture"), ({"truth": object()}, "ground truth"), ({"truth": object(), "seed": -1}, "seed")],
)
def test_the_simulated_vlm_registers_itself_on_import(kwargs, message):
    import zerodex.sim.sim_vlm  # noqa: F401  (the import registers "sim")

    assert "sim" in registered_backends()
    with pytest.raises(VLMConfigError, match=message):
        make_backend("sim", **kwargs)


def test_a_registered_builder_gets_every_option():
    seen = []

    def build(options):
        seen.append(options)
        return make_backend("openai", model=options.model, base_url="http://127.0.0.1:1/v1")

    register_backend("toy", build)
    try:
        backend = make_backend("toy", model="m", seed=7, profile="hard", max_concurrency=2)
        assert isinstance(backend, OpenAICompatBackend) and "toy" in registered_backends()
        (options,) = seen
        assert (options.model, options.seed, options.profile, options.max_concurrency) == ("m", 7, "hard", 2)
    finally:
        unregister_backend("toy")
    with pytest.raises(VLMConfigError, match="unknown backend 'toy'"):
        make_backend("toy")


@pytest.mark.parametrize("name", ["", " sim", 3])
def test_a_backend_name_must_be_a_word(name):
    with pytest.raises(ValueError, match="non-empty word"):
        register_backend(name, lambda options: None)
