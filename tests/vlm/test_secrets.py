"""API keys: read from the environment, registered, scrubbed from text."""

from __future__ import annotations

import pytest

from zerodex.vlm import secrets
from zerodex.vlm.secrets import api_key_from_env, redact_secrets, register_secret


def test_first_set_variable_wins_and_is_scrubbed(monkeypatch):
    monkeypatch.setenv("GOOGLE_API_KEY", "google-key-abcdef")
    assert api_key_from_env(("GEMINI_API_KEY", "GOOGLE_API_KEY")) == "google-key-abcdef"
    monkeypatch.setenv("GEMINI_API_KEY", "gemini-key-abcdef")
    assert api_key_from_env(("GEMINI_API_KEY", "GOOGLE_API_KEY")) == "gemini-key-abcdef"
    assert redact_secrets("a gemini-key-abcdef b google-key-abcdef") == "a *** b ***"
    assert api_key_from_env(("NOT_SET_ANYWHERE",)) is None


@pytest.fixture
def empty_registry(monkeypatch):
    """A registry of its own, so that short keys registered here hide nothing in other tests."""
    monkeypatch.setattr(secrets, "_registered", set())
    for name in secrets.KEY_ENV_VARS:
        monkeypatch.delenv(name, raising=False)


@pytest.mark.parametrize(
    "text, expected",
    [
        ("q7Z", "***"),
        ("Incorrect API key provided: q7Z.", "Incorrect API key provided: ***."),
        ("GET /v1?key=q7Z&alt=json", "GET /v1?key=***&alt=json"),
        ("Authorization: Bearer q7Z", "Authorization: Bearer ***"),
        ('{"api_key": "q7Z"}', '{"api_key": "***"}'),
        ("q7Zebra and xq7Z and q7Z_1 stay", "q7Zebra and xq7Z and q7Z_1 stay"),
    ],
)
def test_a_key_shorter_than_6_characters_is_redacted_as_a_whole_token(empty_registry, text, expected):
    register_secret("q7Z")
    assert redact_secrets(text) == expected


def test_a_one_character_key_from_the_environment_is_redacted(empty_registry, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "k")
    assert redact_secrets("api_key=k, keep k9 and kk") == "api_key=***, keep k9 and kk"


def test_a_key_of_6_characters_or_more_is_redacted_wherever_it_occurs(empty_registry):
    register_secret("s3cr3t")
    assert redact_secrets("xs3cr3ty s3cr3t") == "x***y ***"


def test_blank_values_register_nothing(empty_registry):
    register_secret("")
    register_secret("   ")
    register_secret(None)
    assert secrets._registered == set()
    assert redact_secrets("a b  c") == "a b  c"
