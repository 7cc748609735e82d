"""Chooses MuJoCo's OpenGL backend before mujoco or dm_control is imported.

MUJOCO_GL is read once, at import time, so this must run first. A user's MUJOCO_GL always wins;
otherwise EGL (Mesa's software EGL works without a display or GPU), then OSMesa.
"""

from __future__ import annotations

import ctypes.util
import os

BACKENDS = ("egl", "osmesa")
_LIBRARIES = {"egl": ("EGL",), "osmesa": ("OSMesa",)}


def available_backends() -> list[str]:
    """The GL backends whose system library can be found on this machine, best first."""
    return [b for b in BACKENDS if any(ctypes.util.find_library(lib) for lib in _LIBRARIES[b])]


def choose_backend() -> str | None:
    """Sets MUJOCO_GL (and PYOPENGL_PLATFORM) unless the user set it; returns the backend or None."""
    chosen = os.environ.get("MUJOCO_GL")
    if not chosen:
        found = available_backends()
        if not found:
            return None
        chosen = found[0]
        os.environ["MUJOCO_GL"] = chosen
    if chosen in BACKENDS:
        os.environ.setdefault("PYOPENGL_PLATFORM", chosen)
    return chosen


choose_backend()
