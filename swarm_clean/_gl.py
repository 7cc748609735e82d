"""Chooses MuJoCo's OpenGL backend before mujoco or dm_control is imported.

MUJOCO_GL is read once, when mujoco is imported, so this module runs first (``swarm_clean``
imports it before anything else). A user's MUJOCO_GL always wins; otherwise EGL (Mesa's software
EGL renders without a display or a GPU), then OSMesa. Only rendering needs a backend: when none is
found, training and evaluation still run, and the first picture raises ``GLBackendError`` with
the Debian packages to install.
"""

from __future__ import annotations

import ctypes.util
import glob
import os
import sys

BACKENDS = ("egl", "osmesa")
# Debian packages that provide each backend (Mesa's software renderers included).
PACKAGES = {"egl": "libegl1 libegl-mesa0", "osmesa": "libosmesa6"}
_LIBRARIES = {"egl": "EGL", "osmesa": "OSMesa"}
_EGL_VENDOR_DIRS = ("/etc/glvnd/egl_vendor.d", "/usr/share/glvnd/egl_vendor.d", "/usr/local/share/glvnd/egl_vendor.d")


class GLBackendError(ValueError):
    """No OpenGL backend can render on this machine; the message says what to install.

    A ValueError, so the command line reports it in one line instead of a traceback.
    """


def _egl_vendor_installed() -> bool:
    # libglvnd's libEGL.so.1 alone cannot render: it dispatches to a vendor (Mesa, NVIDIA) named
    # by a JSON file; without one every EGL display fails.
    if os.environ.get("__EGL_VENDOR_LIBRARY_FILENAMES"):
        return any(os.path.isfile(f) for f in os.environ["__EGL_VENDOR_LIBRARY_FILENAMES"].split(":"))
    dirs = os.environ.get("__EGL_VENDOR_LIBRARY_DIRS", ":".join(_EGL_VENDOR_DIRS)).split(":")
    return any(glob.glob(os.path.join(d, "*.json")) for d in dirs)


def available_backends() -> list[str]:
    """The headless backends whose system libraries are installed, best first."""
    found = [b for b in BACKENDS if ctypes.util.find_library(_LIBRARIES[b])]
    if "egl" in found and not _egl_vendor_installed():
        found.remove("egl")
        found.append("egl")  # still worth a try, after OSMesa
    return found


def choose_backend() -> str | None:
    """Sets MUJOCO_GL (and PYOPENGL_PLATFORM) unless the user set it; returns the backend or None.

    Sets nothing when mujoco was imported already: it has made its choice (GLFW by default).
    """
    chosen = os.environ.get("MUJOCO_GL")
    if not chosen:
        if "mujoco" in sys.modules:
            return None
        found = available_backends()
        if not found:
            return None
        platform = os.environ.get("PYOPENGL_PLATFORM", "").lower()
        chosen = platform if platform in found else found[0]
        os.environ["MUJOCO_GL"] = chosen
    if chosen.lower() in BACKENDS:
        os.environ.setdefault("PYOPENGL_PLATFORM", chosen.lower())
    return chosen


def backend() -> str | None:
    """The backend mujoco was told to use (MUJOCO_GL), or None when there is none."""
    return os.environ.get("MUJOCO_GL") or None


def install_hint() -> str:
    """How to get a working backend on Debian or Ubuntu, in one sentence."""
    return (f"install Mesa's software renderers with `sudo apt-get install -y {PACKAGES['egl']} "
            f"{PACKAGES['osmesa']}`, or set MUJOCO_GL=egl|osmesa to pick one")


def require_backend() -> str:
    """The backend in use; raises GLBackendError when no headless backend was found at import."""
    chosen = backend()
    if chosen is None and _MUJOCO_FIRST:
        raise GLBackendError("mujoco was imported before swarm_clean, so no headless OpenGL backend was chosen: "
                             "import swarm_clean first, or set MUJOCO_GL=egl (or osmesa) before starting Python")
    if chosen is None:
        raise GLBackendError(f"no OpenGL backend for offscreen rendering (neither libEGL nor libOSMesa "
                             f"was found): {install_hint()}")
    return chosen


def context_error(error: Exception) -> GLBackendError:
    """A GLBackendError explaining that the chosen backend failed to create a context."""
    chosen = backend() or "none"
    package = PACKAGES.get(chosen.lower())
    fix = f"install `{package}`" if package else "check your OpenGL driver"
    other = [b for b in BACKENDS if b != chosen.lower()]
    alternative = f", or try MUJOCO_GL={other[0]} ({PACKAGES[other[0]]})" if other else ""
    cause = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
    return GLBackendError(f"OpenGL backend MUJOCO_GL={chosen} could not create an offscreen context ({cause}): "
                          f"{fix}{alternative}")


_MUJOCO_FIRST = "mujoco" in sys.modules and not os.environ.get("MUJOCO_GL")
choose_backend()
