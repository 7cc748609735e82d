"""MuJoCo's interactive viewer on a running environment: ``swarm-clean view`` and ``render_mode="human"``.

    from swarm_clean.analysis.viewer import LiveViewer, watch
    watch(env, team, episodes=2, seconds=60)          # what ``swarm-clean view`` does
    with LiveViewer(env, follow=0) as viewer:         # or drive it yourself
        run_episode(env, team, on_tick=viewer.tick)   # the window shows the robots as they move

The window is ``mujoco.viewer.launch_passive``: the environment steps its own physics and the
viewer shows it. Tiles the model does not draw (dirt, marks) are ``render.FloorMarkers`` in the
viewer's ``user_scn``, exactly as in the videos; obstacles, bases and robots are the model's own
geoms. The text at the top left gives the step, the share of the dirt cleaned and, per robot, the
tiles it cleaned and its battery (with the battery feature).

Keys (in the window, besides MuJoCo's own mouse and keyboard controls): Space pauses and resumes,
Right arrow plays one env step while paused, ``-`` and ``=`` halve and double the speed
(simulated seconds per second, 1 to start with). ``follow=K`` starts the camera tracking robot K
(drag to orbit around it; Esc frees the camera); without it the camera is the model's top view.

The viewer needs a display (an X server: ``DISPLAY``, or a virtual one under ``xvfb-run``); without
one, ``LiveViewer`` raises a one-line ValueError saying so. It does not use ``MUJOCO_GL``: that
variable picks the backend of the offscreen renderers (``swarm_clean.sim._gl`` sets egl or osmesa
at import, for videos), while the viewer makes its own window and OpenGL context through GLFW, so
both work in one process and nothing has to be set before mujoco is imported.
"""

from __future__ import annotations

import os
import re
import threading
import time
import warnings
from pathlib import Path

import mujoco
import numpy as np

from swarm_clean.analysis.evaluate import EpisodeResult, run_episode, team_list
from swarm_clean.analysis.render import FloorMarkers
from swarm_clean.sim import _gl

TICK_STEPS = 5  # physics steps between two ticks (10 ms of simulated time)
# A refresh waits for the window's thread (~25 ms with Mesa's software GL), so ticks refresh the
# window at most this often and the robots move at --speed whatever the frame rate.
FRAME_INTERVAL = 1 / 30  # s
MIN_SPEED, MAX_SPEED = 1 / 16, 64.0  # simulated seconds per second
# GLFW key codes (glfw.KEY_*), given to the key callback.
KEY_SPACE, KEY_RIGHT, KEY_MINUS, KEY_EQUAL = 32, 262, 45, 61
FOLLOW_DISTANCE = 0.8  # m from the followed robot
FOLLOW_ELEVATION = -45.0  # degrees: looking down at it
_CLOSE_WAIT = 5.0  # s to wait for the window's thread to finish, so the physics outlive it
_window_system_checked = False  # GLFW started once in this process: the display works


class ViewerClosed(Exception):
    """The window was closed, or the viewer's time (``seconds``) ran out: the run stops there."""


def require_display() -> None:
    """Raises a one-line ValueError when there is no display for a window."""
    if not _gl.has_display():
        raise ValueError("the viewer needs a display and DISPLAY is not set: run it on a desktop, "
                         "set DISPLAY, or run it under a virtual display with `xvfb-run -a swarm-clean view ...`")


def _check_window_system() -> None:
    # The viewer starts GLFW on its own thread, where a failure ends the process with no message we
    # can catch (e.g. DISPLAY names no X server); so GLFW is started and stopped here first, once.
    global _window_system_checked
    if _window_system_checked:
        return
    import glfw

    with warnings.catch_warnings(record=True) as caught:  # the glfw package reports errors as warnings
        warnings.simplefilter("always")
        started = glfw.init()
    if not started:
        reason = str(caught[-1].message) if caught else "GLFW could not start"
        reason = re.sub(r"^\(\d+\) b'(.*)'$", r"\1", reason)  # "(65550) b'X11: Failed to open display :9'"
        raise ValueError(f"the viewer cannot open a window on DISPLAY={os.environ.get('DISPLAY', '')!r} ({reason}): "
                         "check DISPLAY, or run under a virtual display with `xvfb-run -a`")
    glfw.terminate()
    _window_system_checked = True


class LiveViewer:
    """A MuJoCo viewer window on ``env``: tiles by state, the overlay, the pause/step/speed keys.

    Use it as a context manager (or call ``close``, on the thread that opened it: closing it from
    another thread has crashed the interpreter at exit). ``tick(physics)`` is an ``on_tick`` hook
    (``env.step``, ``run_episode``) that refreshes the window and keeps the pace; ``refresh()``
    redraws it without waiting (``render_mode="human"``).

    Args:
      follow: robot whose tracking camera starts the view (None: the top view).
      speed: simulated seconds per second of wall time; None runs as fast as the env steps.
      seconds: the viewer closes itself after this many seconds (``tick`` raises ViewerClosed).
      max_steps: the overlay's "step k/max_steps" (default ``env.max_steps``).
      tints: squares drawn over the floor (see ``render.FloorRenderer``).
    """

    def __init__(self, env, *, follow: int | None = None, speed: float | None = 1.0, seconds: float | None = None,
                 max_steps: int | None = None, tints=None):
        if follow is not None and not 0 <= follow < env.n_robots:
            raise ValueError(f"--follow {follow}: use a robot from 0 to {env.n_robots - 1}")
        if speed is not None and not MIN_SPEED <= speed <= MAX_SPEED:
            raise ValueError(f"--speed {speed:g}: use {MIN_SPEED:g} to {MAX_SPEED:g} simulated seconds per second")
        require_display()
        _check_window_system()
        import mujoco.viewer  # imports glfw, which needs its library: only when a window is wanted

        self.env = env
        self.speed = speed
        self.max_steps = max_steps or env.max_steps
        self.paused = False
        self._play_until = 0  # Right arrow while paused: play on until the task reaches this step
        self._markers = FloorMarkers(env, tints)
        self._deadline = None if seconds is None else time.monotonic() + seconds
        self._pace_start: tuple[float, float] | None = None  # (wall, simulated) time the pace is kept from
        self._last_refresh = -np.inf  # wall time (time.monotonic)
        model, data = env.physics.model.ptr, env.physics.data.ptr
        # launch_passive starts the window's thread, which Handle does not expose; it is found here so
        # that close() can wait for it: the window reads the env's model until its thread is done.
        before = set(threading.enumerate())
        # MuJoCo's side panels start hidden, leaving the floor in view; Tab and Shift+Tab show them.
        self._handle = mujoco.viewer.launch_passive(model, data, key_callback=self._on_key,
                                                    show_left_ui=False, show_right_ui=False)
        self._thread = next((t for t in threading.enumerate() if t not in before), None)
        with self._handle.lock():
            self._handle.opt.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = False  # the IR rays hide the floor
            self._aim_camera(model, follow)
        self.refresh()

    def _aim_camera(self, model: mujoco.MjModel, follow: int | None) -> None:
        camera = self._handle.cam
        if follow is None:
            camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
            camera.fixedcamid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "top")
            return
        camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        camera.trackbodyid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"epuck_{follow}/")
        camera.distance, camera.elevation = FOLLOW_DISTANCE, FOLLOW_ELEVATION

    def _on_key(self, key: int) -> None:
        # Called on the window's thread; the main thread reads these between ticks.
        if key == KEY_SPACE:
            self.paused = not self.paused
        elif key == KEY_RIGHT and self.paused:
            self._play_until = max(self._play_until, self.env.task.step_index) + 1
        elif key in (KEY_MINUS, KEY_EQUAL) and self.speed is not None:
            factor = 0.5 if key == KEY_MINUS else 2.0
            self.speed = float(np.clip(self.speed * factor, MIN_SPEED, MAX_SPEED))
        self._pace_start = None  # the pace starts again from now

    @property
    def running(self) -> bool:
        """Whether the window is open."""
        return self._handle.is_running()

    def refresh(self) -> None:
        """Shows the env as it is now: robots, tiles and overlay."""
        task = self.env.task
        with self._handle.lock():
            scene = self._handle.user_scn
            scene.ngeom = 0
            self._markers.add_to(scene)
        self._last_refresh = time.monotonic()
        self._handle.set_texts((mujoco.mjtFontScale.mjFONTSCALE_150, mujoco.mjtGridPos.mjGRID_TOPLEFT,
                                *overlay_text(task, self.max_steps, self.speed, self.paused)))
        self._handle.sync()

    def tick(self, physics) -> None:
        """An ``on_tick`` hook: refreshes the window (every FRAME_INTERVAL), keeps the pace, waits while paused."""
        if time.monotonic() - self._last_refresh >= FRAME_INTERVAL:
            self.refresh()
        self._check_open()
        if self.speed is not None:
            self._keep_pace(physics.data.time)
        self._wait_while_paused()

    def _keep_pace(self, simulated: float) -> None:
        now = time.monotonic()
        if self._pace_start is None or simulated < self._pace_start[1]:  # a new episode starts at 0
            self._pace_start = (now, simulated)
            return
        wall_start, simulated_start = self._pace_start
        ahead = (simulated - simulated_start) / self.speed - (now - wall_start)
        if ahead > 0:
            time.sleep(min(ahead, self._time_left()))

    def _wait_while_paused(self) -> None:
        while self.paused and self.env.task.step_index >= self._play_until:
            self.refresh()  # the overlay says "paused", and the keys and the mouse still work
            self._check_open()
            time.sleep(0.05)

    def hold(self) -> None:
        """Keeps showing the env as it is until the window is closed or the time is up: raises ViewerClosed."""
        while True:
            self.refresh()
            self._check_open()
            time.sleep(0.05)

    def _time_left(self) -> float:
        return np.inf if self._deadline is None else max(0.0, self._deadline - time.monotonic())

    def _check_open(self) -> None:
        if not self.running or self._time_left() == 0.0:
            raise ViewerClosed

    def screenshot(self, path) -> Path:
        """Writes a PNG of the screen the window is on (the X display, e.g. xvfb-run's); returns its path."""
        from PIL import ImageGrab

        time.sleep(0.3)  # the window's thread draws the last sync within a frame or two
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        ImageGrab.grab(xdisplay=os.environ.get("DISPLAY") or None).save(path)
        return path

    def close(self) -> None:
        """Closes the window and waits for its thread, so that the env may be closed next."""
        self._handle.close()
        if self._thread is not None:
            self._thread.join(_CLOSE_WAIT)

    def __enter__(self) -> "LiveViewer":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


def overlay_text(task, max_steps: int, speed: float | None = None, paused: bool = False) -> tuple[str, str]:
    """The overlay's (labels, values) columns: step, share cleaned, then each robot's tiles and battery."""
    maps = task.maps
    cleaned = 1.0 - maps.dirty_remaining / maps.dirty_initial if maps.dirty_initial else 1.0
    state = "paused" if paused else ("as fast as it steps" if speed is None else f"{speed:g}x")
    labels = ["step", "cleaned", "speed"]
    values = [f"{task.step_index}/{max_steps}", f"{100 * cleaned:.0f}%", state]
    battery = task.feature("battery")
    levels = battery.fraction() if battery is not None and hasattr(battery, "level") else None
    for robot, tiles in enumerate(maps.cleaned.tolist()):
        labels.append(f"robot {robot}")
        values.append(f"{tiles} tile{'' if tiles == 1 else 's'}"
                      + ("" if levels is None else f", battery {100 * levels[robot]:.0f}%"))
    return "\n".join(labels), "\n".join(values)


def watch(env, policies, *, episodes: int = 1, seed: int | None = None, max_steps: int | None = None,
          follow: int | None = None, speed: float | None = 1.0, seconds: float | None = None,
          screenshot=None, tints=None) -> list[EpisodeResult]:
    """Plays ``episodes`` episodes of ``policies`` in the viewer window (no learning); returns the finished ones.

    Episode k gives its policies seed ``seed + k`` (as ``evaluate`` and ``render.record`` do). After
    the last episode the window stays open on its final state; the run ends when the window is
    closed or after ``seconds``. ``screenshot`` (a PNG path) is written just before the window closes.
    """
    policies = team_list(policies)
    max_steps = env.max_steps if max_steps is None else min(int(max_steps), env.max_steps)
    results = []
    with LiveViewer(env, follow=follow, speed=speed, seconds=seconds, max_steps=max_steps, tints=tints) as viewer:
        try:
            for k in range(episodes):
                results.append(run_episode(env, policies, seed=None if seed is None else seed + k,
                                           max_steps=max_steps, on_tick=viewer.tick, tick_steps=TICK_STEPS))
            viewer.hold()  # the last state stays on screen until the window is closed (or the time is up)
        except ViewerClosed:
            pass
        if screenshot is not None and viewer.running:
            viewer.refresh()
            viewer.screenshot(screenshot)
    return results
