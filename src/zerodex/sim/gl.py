"""Which offscreen OpenGL backend MuJoCo renders with, decided without importing MuJoCo (which reads
`MUJOCO_GL` once, when it is first imported: the command line sets it from here first)."""

from __future__ import annotations

import ctypes.util
import os

from zerodex.sim.errors import SimError


def gl_backend() -> str:
    """The OpenGL backend this process renders with: 'egl' or 'osmesa'."""
    requested = os.environ.get("MUJOCO_GL", "").strip().lower()
    if requested == "osmesa":
        return "osmesa"
    if requested == "egl" or ctypes.util.find_library("EGL") is not None:
        return "egl"
    if ctypes.util.find_library("OSMesa") is not None:
        return "osmesa"
    raise SimError(
        "no offscreen OpenGL library found: install libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0 "
        "(EGL) or libosmesa6 (OSMesa), e.g. `apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0`"
    )
