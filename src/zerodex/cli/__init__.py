"""The `zerodex` command: one typer app, a sub-app per noun (rig, sim, vlm, bench)."""

import ctypes.util
import os


def _default_headless_gl() -> None:
    """Render offscreen unless the user chose a backend: MuJoCo reads MUJOCO_GL once, when it is first
    imported, and without it `mujoco.Renderer` (the grasp pictures) finds no OpenGL context. EGL when
    its library is there, else OSMesa (as `zerodex.sim.render.gl_backend` chooses)."""
    if "MUJOCO_GL" not in os.environ:
        osmesa_only = ctypes.util.find_library("EGL") is None and ctypes.util.find_library("OSMesa") is not None
        os.environ["MUJOCO_GL"] = "osmesa" if osmesa_only else "egl"
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])


_default_headless_gl()

from zerodex.cli.app import app, main  # noqa: E402  (after the GL default: it imports mujoco)

__all__ = ["app", "main"]
