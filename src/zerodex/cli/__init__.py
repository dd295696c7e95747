"""The `zerodex` command: one typer app, a sub-app per noun (rig, sim, vlm, bench)."""

import os

from zerodex.sim.errors import SimError
from zerodex.sim.gl import gl_backend


def _default_headless_gl() -> None:
    """Render offscreen unless the user chose a backend: MuJoCo reads MUJOCO_GL once, when it is first
    imported, and without it `mujoco.Renderer` (the grasp pictures) finds no OpenGL context. The
    backend `gl_backend` picks (EGL when its library is there, else OSMesa); EGL when neither is
    found, whose renderer then says what to install."""
    if "MUJOCO_GL" not in os.environ:
        try:
            os.environ["MUJOCO_GL"] = gl_backend()
        except SimError:
            os.environ["MUJOCO_GL"] = "egl"
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])


_default_headless_gl()

from zerodex.cli.app import app, main  # noqa: E402  (after the GL default: it imports mujoco)

__all__ = ["app", "main"]
