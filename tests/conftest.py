"""Shared test setup: headless MuJoCo rendering and fixed hypothesis settings."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

from hypothesis import settings  # noqa: E402

settings.register_profile("zerodex", deadline=None, derandomize=True, max_examples=60)
settings.load_profile("zerodex")
