"""Chooses MuJoCo's OpenGL backend before mujoco or dm_control is imported.

MUJOCO_GL is read once, when mujoco is imported, so this module runs first (``swarm_clean``
imports it before anything else). A user's MUJOCO_GL always wins; otherwise EGL (Mesa's software
EGL renders without a display or a GPU), then OSMesa, each probed first with a few ctypes calls
(~50 ms). Only rendering needs a backend: when none works, rendering is switched off so that
training and evaluation still run (dm_control would fail at import), and the first picture raises
``GLBackendError`` naming the Debian packages to install.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys

BACKENDS = ("egl", "osmesa")
# Debian packages that provide each backend (Mesa's software renderers included).
PACKAGES = {"egl": "libegl1 libegl-mesa0", "osmesa": "libosmesa6"}
_DISABLED = ("off", "disable", "disabled", "false", "0")  # MUJOCO_GL values that turn rendering off
# What both mujoco and dm_control accept for MUJOCO_GL besides BACKENDS and _DISABLED (GLFW and its aliases).
_GLFW = ("glfw", "on", "enable", "enabled", "true", "1")
VALID = BACKENDS + ("glfw",)
_EGL_PLATFORM_DEVICE_EXT = 0x313F
_MAX_EGL_DEVICES = 16

# How MUJOCO_GL was settled at import: "user" (theirs), "auto" (ours), "default" (none works, but
# a display may let mujoco's GLFW default render), "off" (none works: rendering switched off),
# "invalid" (the user's value is none that mujoco knows: rendering switched off, so that
# everything else still imports) or "mujoco first" (mujoco was imported before this module).
choice = "user"
invalid_value = ""  # the user's MUJOCO_GL when choice is "invalid"
# Why each backend tried at import cannot render, e.g. {"egl": "libEGL is not installed"}.
problems: dict[str, str] = {}


class GLBackendError(ValueError):
    """No OpenGL backend can render on this machine; the message says what to install.

    A ValueError, so the command line reports it in one line instead of a traceback.
    """


def _probe_egl() -> str | None:
    # What mujoco and dm_control do at import: initialise a display on some EGL device.
    name = ctypes.util.find_library("EGL")
    if not name:
        return "libEGL is not installed"
    try:
        egl = ctypes.CDLL(name)
    except OSError as error:
        return f"libEGL does not load ({error})"
    get_proc = egl.eglGetProcAddress
    get_proc.restype, get_proc.argtypes = ctypes.c_void_p, [ctypes.c_char_p]
    query, platform_display = get_proc(b"eglQueryDevicesEXT"), get_proc(b"eglGetPlatformDisplayEXT")
    if not (query and platform_display):
        return "libEGL lacks the device extensions for headless rendering"
    query_devices = ctypes.CFUNCTYPE(ctypes.c_uint, ctypes.c_int, ctypes.POINTER(ctypes.c_void_p),
                                     ctypes.POINTER(ctypes.c_int))(query)
    get_display = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_uint, ctypes.c_void_p, ctypes.c_void_p)(platform_display)
    egl.eglInitialize.restype = ctypes.c_uint
    egl.eglInitialize.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
    egl.eglTerminate.argtypes = [ctypes.c_void_p]
    devices, count = (ctypes.c_void_p * _MAX_EGL_DEVICES)(), ctypes.c_int()
    if not query_devices(_MAX_EGL_DEVICES, devices, ctypes.byref(count)) or count.value == 0:
        return "libEGL finds no device (no EGL vendor library such as libegl-mesa0)"
    for device in devices[:count.value]:
        display = get_display(_EGL_PLATFORM_DEVICE_EXT, device, None)
        if display and egl.eglInitialize(display, None, None):
            egl.eglTerminate(display)
            return None
    return "no EGL device display could be initialised"


def _probe_osmesa() -> str | None:
    name = ctypes.util.find_library("OSMesa")
    if not name:
        return "libOSMesa is not installed"
    try:
        library = ctypes.CDLL(name)
    except OSError as error:
        return f"libOSMesa does not load ({error})"
    if not hasattr(library, "OSMesaCreateContextExt"):
        return "libOSMesa lacks OSMesaCreateContextExt"
    return None


def probe(backend: str) -> str | None:
    """None when ``backend`` ("egl" or "osmesa") can render here, else why not, in a few words."""
    return _probe_egl() if backend == "egl" else _probe_osmesa()


def has_display() -> bool:
    """Whether a window system is there to open windows on (DISPLAY or WAYLAND_DISPLAY set)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _use(backend: str) -> str:
    os.environ["MUJOCO_GL"] = backend
    os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    return backend


def choose_backend() -> str | None:
    """Settles MUJOCO_GL (and PYOPENGL_PLATFORM) as the module docstring says; returns the backend or None."""
    global choice, invalid_value
    problems.clear()
    user = os.environ.get("MUJOCO_GL", "").strip()
    if user and "mujoco" not in sys.modules and user.lower() not in BACKENDS + _GLFW + _DISABLED:
        # mujoco and dm_control raise at import on such a value: only rendering should fail.
        choice, invalid_value = "invalid", user
        os.environ["MUJOCO_GL"] = "disable"
        return None
    if user:
        problem = probe(user.lower()) if user.lower() in BACKENDS else None
        if problem is None:
            choice = "user"
            return _use(user.lower()) if user.lower() in BACKENDS else user
        problems[user.lower()] = problem
    elif "mujoco" in sys.modules:
        choice = "mujoco first"
        return None
    else:
        preferred = os.environ.get("PYOPENGL_PLATFORM", "").lower()
        for backend in sorted(BACKENDS, key=lambda b: b != preferred):
            problem = probe(backend)
            if problem is None:
                choice = "auto"
                return _use(backend)
            problems[backend] = problem
        if has_display():
            choice = "default"
            return None
    choice = "off"
    os.environ["MUJOCO_GL"] = "disable"
    os.environ.pop("PYOPENGL_PLATFORM", None)
    return None


def backend() -> str | None:
    """The backend mujoco was told to use (MUJOCO_GL), or None when rendering is off or left to mujoco."""
    chosen = os.environ.get("MUJOCO_GL", "").strip()
    return None if not chosen or chosen.lower() in _DISABLED else chosen


def install_hint() -> str:
    """How to get a working backend on Debian or Ubuntu, in one sentence."""
    return (f"install Mesa's software renderers with `sudo apt-get install -y {PACKAGES['egl']} "
            f"{PACKAGES['osmesa']}`, or set MUJOCO_GL=egl|osmesa to pick one")


def require_backend() -> str | None:
    """The backend in use (None: mujoco's own default); raises GLBackendError when rendering cannot work."""
    if choice == "invalid":
        raise GLBackendError(f"MUJOCO_GL={invalid_value!r} is not an OpenGL backend; set it to one of "
                             f"{', '.join(VALID)}, or unset it to choose one automatically")
    if choice == "mujoco first":
        raise GLBackendError("mujoco was imported before swarm_clean, so no headless OpenGL backend was chosen: "
                             "import swarm_clean first, or set MUJOCO_GL=egl (or osmesa) before starting Python")
    if choice == "off" and len(problems) == 1:
        failed, problem = next(iter(problems.items()))
        other = next(b for b in BACKENDS if b != failed)
        raise GLBackendError(f"MUJOCO_GL={failed} cannot render here ({problem}): install `{PACKAGES[failed]}`, "
                             f"or try MUJOCO_GL={other} ({PACKAGES[other]})")
    if choice == "off":
        details = "; ".join(f"{b}: {p}" for b, p in problems.items())
        raise GLBackendError(f"no OpenGL backend can render offscreen ({details}): {install_hint()}")
    if backend() is None and os.environ.get("MUJOCO_GL"):
        raise GLBackendError(f"rendering is off (MUJOCO_GL={os.environ['MUJOCO_GL']}); "
                             "unset MUJOCO_GL or set it to egl or osmesa")
    return backend()


def context_error(error: Exception) -> GLBackendError:
    """A GLBackendError explaining that the backend in use failed to create a context."""
    chosen = backend() or "glfw"
    package = PACKAGES.get(chosen.lower())
    fix = f"install `{package}`" if package else "check your OpenGL driver and display"
    other = next((b for b in BACKENDS if b != chosen.lower()), "egl")
    cause = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
    return GLBackendError(f"OpenGL backend MUJOCO_GL={chosen} could not create an offscreen context ({cause}): "
                          f"{fix}, or try MUJOCO_GL={other} ({PACKAGES[other]})")


choose_backend()
