"""Fixtures of the CLI tests: the VLM tests' loopback stub servers and key-free environment."""

from tests.vlm.conftest import _no_real_keys, stub  # noqa: F401  (fixtures, re-exported for tests/cli)
