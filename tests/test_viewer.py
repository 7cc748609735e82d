"""The live viewer (swarm-clean view, render_mode="human") under a virtual X display (Debian's xvfb-run)."""

import os
import shutil
import signal
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

import swarm_clean as sc
from swarm_clean.interfaces import cli

SMALL = {"rows": 6, "cols": 6}
SCREEN = "-screen 0 1024x768x24"


def xvfb_run() -> str:
    """The path of xvfb-run; skips when it is missing, unless SWARM_CLEAN_REQUIRE_CLIENTS says it must be there."""
    path = shutil.which("xvfb-run")
    if path is None:
        if os.environ.get("SWARM_CLEAN_REQUIRE_CLIENTS"):
            pytest.fail("xvfb-run is missing and SWARM_CLEAN_REQUIRE_CLIENTS is set: `sudo apt-get install xvfb`")
        pytest.skip("xvfb-run is not installed (Debian package xvfb); the viewer needs a display")
    return path


def under_xvfb(*command: str, timeout: float = 180) -> subprocess.CompletedProcess:
    """Runs ``command`` on a fresh virtual display; past ``timeout`` it is killed with its X server and fails."""
    process = subprocess.Popen([xvfb_run(), "-a", "-s", SCREEN, *command], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        stdout, stderr = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)  # xvfb-run, Xvfb and the command: nothing is left running
        stdout, stderr = process.communicate()
        pytest.fail(f"{command[:4]} ran past {timeout} s under xvfb-run: {stderr[-2000:]}")
    return subprocess.CompletedProcess(process.args, process.returncode, stdout, stderr)


def view(*args: str) -> subprocess.CompletedProcess:
    return under_xvfb(sys.executable, "-m", "swarm_clean.interfaces.cli", "view", "--policy", "boustrophedon",
                      "--robots", "2", "--arena", "6x6", *args)


def dirt_and_clean_pixels(path) -> tuple[int, int]:
    """How many pixels of the screenshot have the dirty tiles' dark brown, and the clean floor's light grey."""
    image = np.asarray(Image.open(path).convert("RGB")).astype(int)
    red, blue = image[..., 0], image[..., 2]
    dirt = (red < 90) & (red > blue + 8)  # render.DIRTY_RGBA lit; walls and the background are grey or black
    clean = (image.min(axis=-1) > 200) & (image.max(axis=-1) - image.min(axis=-1) < 10)
    return int(dirt.sum()), int(clean.sum())


def test_view_plays_for_its_seconds_and_its_window_shows_dirty_and_clean_tiles(tmp_path):
    shot = tmp_path / "window.png"
    result = view("--dirt", "0.5", "--speed", "8", "--seconds", "3", "--screenshot", str(shot))
    assert result.returncode == 0, result.stderr
    assert f"wrote {shot}" in result.stdout
    dirt, clean = dirt_and_clean_pixels(shot)
    assert dirt > 5000 and clean > 5000  # a 6 x 6 floor tile is ~50 x 50 px

    # The dark tiles are the dirt the viewer draws: a floor without dirt has none.
    bare = tmp_path / "bare.png"
    result = view("--dirt", "none", "--follow", "1", "--seconds", "2", "--screenshot", str(bare))
    assert result.returncode == 0, result.stderr
    dirt, clean = dirt_and_clean_pixels(bare)
    assert dirt < 50 and clean > 5000


SCRIPT = """
import swarm_clean as sc
from pettingzoo.test import render_test

robot = sc.gym_env(arena={small}, render_mode="human", max_steps=6)
robot.reset(seed=0)
for _ in range(4):
    robot.step(robot.action_space.sample())
assert robot.render() is None and robot._viewer.running
robot.close()
assert robot._viewer is None
team = sc.parallel_env(arena={small}, n_robots=2, render_mode="human", max_steps=6)
team.reset(seed=0)
while team.agents:
    team.step({{agent: team.action_space(agent).sample() for agent in team.agents}})
team.close()
print("stepped")
render_test(lambda render_mode=None: sc.env(arena={small}, n_robots=2, max_steps=20, render_mode=render_mode))
print("render_test passed")
"""


def test_render_mode_human_steps_in_the_viewer_and_pettingzoo_render_test_passes():
    assert "human" in sc.gym_env().metadata["render_modes"]
    assert "human" in sc.env().metadata["render_modes"]
    result = under_xvfb(sys.executable, "-c", SCRIPT.format(small=SMALL))
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["stepped", "render_test", "passed"]


KEYS_SCRIPT = """
import ctypes, faulthandler, json, threading, time
faulthandler.dump_traceback_later(90, exit=True)  # a hang fails with every thread's traceback
import swarm_clean as sc
from swarm_clean.analysis.evaluate import run_episode
from swarm_clean.analysis.viewer import LiveViewer, ViewerClosed

# Key presses as a user's, through the XTest extension of the X server.
x11, xtst = ctypes.CDLL("libX11.so.6"), ctypes.CDLL("libXtst.so.6")
x11.XOpenDisplay.restype, x11.XOpenDisplay.argtypes = ctypes.c_void_p, [ctypes.c_char_p]
x11.XKeysymToKeycode.argtypes = [ctypes.c_void_p, ctypes.c_ulong]
x11.XFlush.argtypes = x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
xtst.XTestFakeKeyEvent.argtypes = [ctypes.c_void_p, ctypes.c_uint, ctypes.c_int, ctypes.c_ulong]
xtst.XTestFakeMotionEvent.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_ulong]
display = x11.XOpenDisplay(None)
SPACE, RIGHT, MINUS = 0x20, 0xFF53, 0x2D  # X keysyms


def press(keysym):
    code = x11.XKeysymToKeycode(display, keysym)
    xtst.XTestFakeMotionEvent(display, -1, 300, 300, 0)  # no window manager: the window under the pointer has the keys
    xtst.XTestFakeKeyEvent(display, code, 1, 0)
    xtst.XTestFakeKeyEvent(display, code, 0, 0)
    x11.XFlush(display)


def wait_for(condition, seconds=20):
    end = time.monotonic() + seconds
    while not condition() and time.monotonic() < end:
        time.sleep(0.05)
    return condition()


env = sc.make_env(sc.ArenaSpec(rows=6, cols=6), 2, max_steps=500, seed=0)
viewer = LiveViewer(env, speed=4, seconds=60)
seen = {}


def user():
    wait_for(lambda: env.task.step_index >= 2)
    press(SPACE)
    seen["paused"] = wait_for(lambda: viewer.paused)
    seen["paused_at"] = env.task.step_index
    time.sleep(1.0)
    seen["a_second_later"] = env.task.step_index
    press(RIGHT)
    wait_for(lambda: env.task.step_index > seen["paused_at"])
    time.sleep(1.0)
    seen["after_right"] = env.task.step_index
    press(MINUS)
    wait_for(lambda: viewer.speed != 4)
    seen["speed"] = viewer.speed
    press(SPACE)
    seen["resumed"] = wait_for(lambda: env.task.step_index > seen["after_right"])
    done.set()


def tick(physics):
    viewer.tick(physics)
    if done.is_set():  # the window is closed on this thread, as a user's program would
        raise ViewerClosed


done = threading.Event()
threading.Thread(target=user, daemon=True).start()
try:
    run_episode(env, sc.load_team("boustrophedon", 2), seed=0, on_tick=tick, tick_steps=5)
except ViewerClosed:
    pass
viewer.close()
env.close()
x11.XCloseDisplay(display)
print(json.dumps(seen))
"""


def test_space_pauses_right_steps_once_and_minus_halves_the_speed():
    import ctypes.util
    import json

    xvfb_run()
    if ctypes.util.find_library("Xtst") is None:
        if os.environ.get("SWARM_CLEAN_REQUIRE_CLIENTS"):
            pytest.fail("libXtst is missing and SWARM_CLEAN_REQUIRE_CLIENTS is set: `sudo apt-get install libxtst6`")
        pytest.skip("libXtst (Debian package libxtst6) is not installed: no way to press the viewer's keys")
    result = under_xvfb(sys.executable, "-c", KEYS_SCRIPT)
    assert result.returncode == 0, result.stderr
    seen = json.loads(result.stdout.splitlines()[-1])
    assert seen["paused"] and seen["a_second_later"] == seen["paused_at"]
    assert seen["after_right"] == seen["paused_at"] + 1
    assert seen["speed"] == 2.0 and seen["resumed"]


def test_the_overlay_gives_the_step_the_share_cleaned_and_each_robots_tiles_and_battery():
    from swarm_clean.analysis.viewer import overlay_text
    from swarm_clean.maps import rooms

    env = sc.make_env(rooms.generate(1, 0, bases=2), 2, battery=sc.BatteryConfig(), seed=0, max_steps=50)
    env.reset()
    env.step(np.array([0, 0]))
    labels, values = overlay_text(env.task, 50, speed=2.0)
    maps, levels = env.task.maps, env.task.feature("battery").fraction()
    cleaned = 100 * (1 - maps.dirty_remaining / maps.dirty_initial)
    assert labels.splitlines() == ["step", "cleaned", "speed", "robot 0", "robot 1"]
    assert values.splitlines() == ["1/50", f"{cleaned:.0f}%", "2x"] + [
        f"{tiles} tile{'' if tiles == 1 else 's'}, battery {100 * level:.0f}%"
        for tiles, level in zip(maps.cleaned, levels)]
    assert overlay_text(env.task, 50, paused=True)[1].splitlines()[2] == "paused"


def test_without_a_display_view_and_human_mode_say_so_in_one_line(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert cli.main(["view", "--policy", "random", "--seconds", "1"]) == 2
    error = capsys.readouterr().err
    assert len(error.strip().splitlines()) == 1 and "DISPLAY" in error and "xvfb-run" in error
    # Gymnasium's and PettingZoo's checkers make every declared render mode: "human" warns and runs on.
    team = sc.parallel_env(arena=SMALL, render_mode="human", max_steps=3)
    with pytest.warns(UserWarning, match="render_mode='human' shows nothing: .*DISPLAY is not set.*xvfb-run"):
        team.reset(seed=0)
    team.step({agent: 0 for agent in team.agents})
    assert team.render() is None
    team.close()
    monkeypatch.setenv("DISPLAY", ":4711")  # no X server there
    assert cli.main(["view", "--policy", "random", "--seconds", "1"]) == 2
    error = capsys.readouterr().err
    assert error.splitlines() == [("swarm-clean view: error: the viewer cannot open a window on DISPLAY=':4711' (X11: "
                                   "Failed to open display :4711): check DISPLAY, or run under a virtual display with "
                                   "`xvfb-run -a`")]


def test_view_refuses_a_robot_it_cannot_follow():
    result = view("--follow", "2", "--seconds", "1")
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == ["swarm-clean view: error: --follow 2: use a robot from 0 to 1"]
