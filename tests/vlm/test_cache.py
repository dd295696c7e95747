"""Response cache: content-addressed keys, atomic entries, off / read-write / replay-only."""

from __future__ import annotations

import json

import pytest

from zerodex.vlm.cache import ResponseCache, cache_key
from zerodex.vlm.errors import VLMCacheError, VLMCacheMiss, VLMConfigError

BASE = dict(backend="gemini", model="m", settings={"temperature": 0.0}, template_tag="view_points@1", prompt_text="p", image_sha256=["a" * 64])


@pytest.mark.parametrize(
    "change",
    [{"backend": "openai"}, {"model": "m2"}, {"settings": {"temperature": 0.5}}, {"template_tag": "view_points@2"},
     {"prompt_text": "q"}, {"image_sha256": ["b" * 64]}, {"image_sha256": ["a" * 64, "a" * 64]}],
)
def test_key_changes_with_every_component(change):
    assert cache_key(**BASE) != cache_key(**{**BASE, **change})


def test_key_is_stable_and_ignores_dict_order():
    assert cache_key(**BASE) == cache_key(**{**BASE, "settings": {"temperature": 0.0}})
    k1 = cache_key(**{**BASE, "settings": {"a": 1, "b": 2}})
    k2 = cache_key(**{**BASE, "settings": {"b": 2, "a": 1}})
    assert k1 == k2


def test_read_write_miss_then_hit(tmp_path):
    cache = ResponseCache(tmp_path, "read-write")
    key = cache_key(**BASE)
    assert cache.get(key) is None
    path = cache.put(key, raw_text='{"x": 1}', tokens_in=3, tokens_out=4, meta={"kind": "view_points"})
    assert path == cache.path_for(key) and path.exists()
    assert not list(path.parent.glob("*.tmp"))
    hit = cache.get(key)
    assert (hit.raw_text, hit.tokens_in, hit.tokens_out) == ('{"x": 1}', 3, 4)
    assert (cache.hits, cache.misses) == (1, 1)


def test_replay_only_miss_is_a_typed_error_and_writes_nothing(tmp_path):
    cache = ResponseCache(tmp_path, "replay_only")
    key = cache_key(**BASE)
    with pytest.raises(VLMCacheMiss) as info:
        cache.get(key)
    assert info.value.key == key
    assert cache.put(key, raw_text="x", tokens_in=None, tokens_out=None, meta={}) is None
    assert not any(tmp_path.iterdir())


def test_off_mode_neither_reads_nor_writes(tmp_path):
    rw = ResponseCache(tmp_path, "read-write")
    key = cache_key(**BASE)
    rw.put(key, raw_text="x", tokens_in=None, tokens_out=None, meta={})
    off = ResponseCache(tmp_path, "off")
    assert off.get(key) is None
    other = cache_key(**{**BASE, "prompt_text": "another prompt"})
    assert off.put(other, raw_text="y", tokens_in=None, tokens_out=None, meta={}) is None
    assert not off.path_for(other).exists()
    assert [p.name for p in tmp_path.rglob("*.json")] == [f"{key}.json"]
    assert (off.hits, off.misses) == (0, 0)


def test_corrupt_entry_and_bad_mode_are_typed(tmp_path):
    cache = ResponseCache(tmp_path)
    key = cache_key(**BASE)
    cache.path_for(key).parent.mkdir(parents=True)
    cache.path_for(key).write_text("{not json")
    with pytest.raises(VLMCacheError, match="unreadable"):
        cache.get(key)
    with pytest.raises(VLMConfigError):
        ResponseCache(tmp_path, "sometimes")


def test_entries_are_scrubbed_of_keys(tmp_path, monkeypatch):
    monkeypatch.setenv("GEMINI_API_KEY", "AIza-secret-in-env-123")
    cache = ResponseCache(tmp_path)
    key = cache_key(**BASE)
    path = cache.put(key, raw_text="model echoed AIza-secret-in-env-123", tokens_in=None, tokens_out=None, meta={"note": "AIza-secret-in-env-123"})
    assert "AIza-secret-in-env-123" not in path.read_text()


def test_a_key_equal_to_a_field_name_leaves_the_entry_readable(tmp_path, monkeypatch):
    from zerodex.vlm import secrets

    monkeypatch.setattr(secrets, "_registered", set())
    monkeypatch.setenv("OPENAI_API_KEY", "key")  # a placeholder key that is also one of the entry's field names
    cache = ResponseCache(tmp_path)
    key = cache_key(**BASE)
    path = cache.put(key, raw_text='{"points": []} key', tokens_in=3, tokens_out=4, meta={"backend": "openai"})
    doc = json.loads(path.read_text())  # still the entry's JSON, with its field names intact
    assert doc["key"] == key and doc["raw_text"] == '{"points": []} ***'
    assert cache.get(key).raw_text == '{"points": []} ***'
