"""API keys: read from the environment, registered, scrubbed from text."""

from __future__ import annotations

from zerodex.vlm.secrets import api_key_from_env, redact_secrets, register_secret


def test_first_set_variable_wins_and_is_scrubbed(monkeypatch):
    monkeypatch.setenv("GOOGLE_API_KEY", "google-key-abcdef")
    assert api_key_from_env(("GEMINI_API_KEY", "GOOGLE_API_KEY")) == "google-key-abcdef"
    monkeypatch.setenv("GEMINI_API_KEY", "gemini-key-abcdef")
    assert api_key_from_env(("GEMINI_API_KEY", "GOOGLE_API_KEY")) == "gemini-key-abcdef"
    assert redact_secrets("a gemini-key-abcdef b google-key-abcdef") == "a *** b ***"
    assert api_key_from_env(("NOT_SET_ANYWHERE",)) is None


def test_short_values_are_not_treated_as_secrets():
    register_secret("abc")
    assert redact_secrets("abc") == "abc"
