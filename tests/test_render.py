"""Headless rendering: tile colours in the top view, videos (MP4 frame count, GIF), both GL backends."""

import os
import subprocess
import sys
import textwrap

import imageio.v2 as imageio
import imageio.v3 as iio
import numpy as np
import pytest

from swarm_clean import FORWARD, TURN_LEFT, ArenaSpec, make_env
from swarm_clean.analysis import render
from swarm_clean.analysis.evaluate import run_episode
from swarm_clean.analysis.registry import load_team
from swarm_clean.interfaces.cli import main

SIZE = (320, 240)
# Robot 0 starts on (1, 1) facing +x; (2, 1) ahead of it is dirty under the reference rule.
START = [(1, 1, 0)]
DIRTY_AHEAD = (2, 1)
NEVER_DIRTY = (1, 1)


class Scripted:
    """Plays a fixed list of actions, then keeps turning left."""

    def __init__(self, actions):
        self.actions = list(actions)

    def reset(self, robot_id, env_spec):
        self.step = 0

    def act(self, observation):
        self.step += 1
        return self.actions[self.step - 1] if self.step <= len(self.actions) else TURN_LEFT


def pixel_of(env, xy, size=SIZE):
    """(row, col) of a floor point in the top camera's image (camera looks straight down, +y up)."""
    model = env.physics.model
    camera = model.name2id("top", "camera")
    cx, cy, cz = model.cam_pos[camera]
    width, height = size
    focal = (height / 2) / np.tan(np.radians(model.cam_fovy[camera]) / 2)
    return (int(round(height / 2 - focal * (xy[1] - cy) / cz)), int(round(width / 2 + focal * (xy[0] - cx) / cz)))


def tile_brightness(env, frame, tile):
    """Mean brightness of a small patch off the tile's centre (beside a robot standing on it)."""
    centre = env.task.layout.tile_center(*tile) + 0.06
    row, col = pixel_of(env, centre)
    return float(frame[row - 1:row + 2, col - 1:col + 2].mean())


def test_top_view_shows_dirty_tiles_dark_and_cleaned_tiles_light():
    env = make_env(ArenaSpec(), 1, start_poses=START, seed=0)
    env.reset()
    with render.FloorRenderer(env, SIZE, overlay=False) as renderer:
        before = renderer.frame()
        assert before.shape == (SIZE[1], SIZE[0], 3) and before.dtype == np.uint8
        assert tile_brightness(env, before, DIRTY_AHEAD) < 80
        assert tile_brightness(env, before, NEVER_DIRTY) > 170
        env.step([FORWARD])
        assert env.task.stats()["cleaned_per_robot"] == [1]
        after = renderer.frame()
    assert tile_brightness(env, after, DIRTY_AHEAD) > 170
    assert tile_brightness(env, after, DIRTY_AHEAD) - tile_brightness(env, before, DIRTY_AHEAD) > 100


def test_marks_are_drawn_as_a_tint_that_fades_with_their_strength():
    from swarm_clean import MarkConfig

    env = make_env(ArenaSpec(), 1, start_poses=START, seed=0, marks=MarkConfig(kind="visited", decay=0.25))
    env.reset()

    def centre(frame, tile):
        row, col = pixel_of(env, env.task.layout.tile_center(*tile))
        return frame[row - 1:row + 2, col - 1:col + 2].reshape(-1, 3).mean(axis=0)

    with render.FloorRenderer(env, SIZE, overlay=False) as renderer:
        env.step([FORWARD])  # the robot leaves (1, 1), never marked, for (2, 1) and marks (2, 1)
        env.step([FORWARD])  # on to (3, 1): (2, 1) holds a mark of 0.75
        frame = renderer.frame()
        unmarked, older = centre(frame, NEVER_DIRTY), centre(frame, (2, 1))
        for _ in range(3):
            env.step([TURN_LEFT])  # (2, 1) fades to 0
        faded = centre(renderer.frame(), (2, 1))
    green = lambda rgb: rgb[1] - (rgb[0] + rgb[2]) / 2
    assert green(older) > green(unmarked) + 20  # visited marks are green
    assert np.abs(faded - unmarked).max() < 10  # a mark that faded to 0 is not drawn
    assert env.task.feature("marks").grid()["strength"][2, 1] == 0


def test_obstacles_are_red_and_the_overlay_follows_the_cleaning():
    env = make_env(ArenaSpec(), 1, start_poses=START, seed=0)
    env.reset()
    with render.FloorRenderer(env, SIZE) as renderer:
        before = renderer.frame()
        env.step([FORWARD])
        after = renderer.frame()
    row, col = pixel_of(env, env.task.layout.tile_center(2, 2))
    red, green, blue = before[row, col].astype(int)
    assert red > 150 and green < 80 and blue < 80
    band = slice(0, renderer._overlay.band_height)
    assert not np.array_equal(before[band], after[band])  # "step 0 ... cleaned 0%" became "step 1 ... 3%"


def test_short_mp4_has_one_frame_per_fixed_slice_of_simulated_time(tmp_path):
    env = make_env(ArenaSpec(), 1, start_poses=START, seed=0, max_steps=50)
    fps, speed = 10, 2.0
    path = tmp_path / "short.mp4"
    recording = render.record(env, [Scripted([FORWARD, FORWARD, TURN_LEFT])], path, max_steps=3, size=(160, 120),
                              fps=fps, speed=speed, progress=False)
    reader = imageio.get_reader(path)
    frames = reader.count_frames()
    assert reader.get_meta_data()["size"] == (160, 120)
    assert frames == recording.frames
    # Frames every speed/fps = 0.2 s of motion from the first tick (0.1 s), plus the final state.
    simulated = env.physics.data.time
    assert frames == int(np.floor((simulated - 0.1) / (speed / fps) + 1e-6)) + 2
    assert frames > 3 * 3  # many frames per decision: the motion is smooth
    assert recording.episodes[0].steps == 3
    assert env.max_steps == 50  # record leaves the env as it found it (no hooks left on it)


def test_gif_by_extension(tmp_path):
    env = make_env(ArenaSpec(), 1, start_poses=START, seed=0)
    recording = render.record(env, [Scripted([FORWARD])], tmp_path / "clip.gif", max_steps=1, size=(80, 60),
                              fps=10, progress=False)
    assert (tmp_path / "clip.gif").read_bytes()[:6] == b"GIF89a"
    images = iio.imread(tmp_path / "clip.gif", index=None)
    assert images.shape[1:3] == (60, 80) and 2 <= len(images) <= recording.frames


@pytest.mark.parametrize("name", ["long.mp4", "long.gif"])
def test_a_video_past_the_frame_cap_is_refused_and_leaves_no_partial_file(tmp_path, monkeypatch, name):
    monkeypatch.setattr(render, "MAX_FRAMES", 5)
    env = make_env(ArenaSpec(rows=3, cols=3), 1, seed=0, max_steps=4)
    with pytest.raises(ValueError, match="would pass 5 frames, so none was written"):
        render.record(env, [Scripted([FORWARD] * 4)], tmp_path / name, max_steps=4, size=(64, 48), fps=10,
                      progress=False)
    assert list(tmp_path.iterdir()) == []


def test_episodes_follow_one_another_in_one_video(tmp_path):
    env = make_env(ArenaSpec(), 1, seed=0)
    one = render.record(env, [Scripted([FORWARD])], tmp_path / "one.mp4", max_steps=1, size=(64, 48), fps=10)
    two = render.record(env, [Scripted([FORWARD])], tmp_path / "two.mp4", max_steps=1, episodes=2,
                        size=(64, 48), fps=10)
    assert [e.steps for e in two.episodes] == [1, 1]
    assert imageio.get_reader(tmp_path / "two.mp4").count_frames() == two.frames > one.frames


def test_recording_does_not_change_the_episode(tmp_path):
    plain = run_episode(make_env(ArenaSpec(), 2, seed=3, max_steps=6), load_team("grassfire", 2), seed=3)
    filmed = render.record(make_env(ArenaSpec(), 2, seed=3, max_steps=6), load_team("grassfire", 2), tmp_path / "g.mp4",
                           seed=3, size=(64, 48), progress=False)
    assert filmed.episodes[0].stats == plain.stats


def test_floor_png_and_coverage_heatmap(tmp_path):
    env = make_env(ArenaSpec(), 1, start_poses=START, seed=0)
    env.reset()
    env.step([FORWARD])
    paths = render.save_episode_pictures(env, tmp_path / "pictures", size=SIZE)
    assert iio.imread(paths["floor"]).shape[:2] == (SIZE[1], SIZE[0])
    assert iio.imread(paths["coverage"]).ndim == 3
    with pytest.raises(ValueError, match=r"visits has shape \(3, 3\)"):
        render.save_coverage_heatmap(env, tmp_path / "bad.png", visits=np.zeros((3, 3)))


@pytest.mark.parametrize("argv, message", [
    (["--camera", "robot:1"], "--camera='robot:1'"),
    (["--size", "641x480"], "--size='641x480'"),
    (["--out", "clip.avi"], ".mp4 or .gif"),
])
def test_render_command_rejects_bad_flags(tmp_path, capsys, argv, message):
    args = ["render", "--policy", "random", "--max-steps", "1", "--quiet", "--out", str(tmp_path / "x.mp4")]
    assert main(args + argv) == 2
    assert message in capsys.readouterr().err


def test_render_command_writes_the_video(tmp_path, capsys):
    out = tmp_path / "team.mp4"
    assert main(["render", "--policy", "grassfire", "--robots", "2", "--arena", "6x6", "--max-steps", "2",
                 "--size", "160x120", "--camera", "robot:1", "--quiet", "--out", str(out)]) == 0
    assert imageio.get_reader(out).get_meta_data()["size"] == (160, 120)
    assert f"wrote {out}" in capsys.readouterr().out


def test_render_command_takes_the_arena_and_team_from_a_training_config(tmp_path, capsys):
    config = tmp_path / "small.yaml"
    config.write_text("name: small\nrobots: 3\narena: {rows: 5, cols: 6, dirt: all, obstacles: none}\nsteps: 2\n")
    out = tmp_path / "config.gif"
    assert main(["render", "--config", str(config), "--policy", "random", "--size", "80x60", "--quiet",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "episode 1: 2 steps, cleaned" in printed and "/30 dirty tiles" in printed  # 5 x 6, all dirty
    assert printed.rstrip().endswith("]") and printed.rsplit("[", 1)[1].count(",") == 2  # three robots
    assert out.read_bytes()[:6] == b"GIF89a"
    assert main(["render", "--config", str(config), "--robots", "2", "--policy", "random", "--out", str(out)]) == 2
    assert "drop --robots" in capsys.readouterr().err


def run_python(code: str, **env):
    """Runs ``code`` in a fresh interpreter (MUJOCO_GL is read once, at import) with ``env`` set."""
    environ = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    environ.update(env)
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          env=environ, timeout=120)


NO_VENDOR = "/nonexistent/50_mesa.json"
FRAME_SCRIPT = """
    import mujoco, os
    from swarm_clean import ArenaSpec, make_env
    from swarm_clean.analysis import render
    env = make_env(ArenaSpec(), 1, start_poses=[(1, 1, 0)], seed=0)
    env.reset()
    with render.FloorRenderer(env, (320, 240), overlay=False) as renderer:
        frame = renderer.frame()
    print(os.environ["MUJOCO_GL"], mujoco.GLContext.__module__, frame.shape, int(frame.min()), int(frame.max()))
"""


@pytest.mark.parametrize("backend", ["egl", "osmesa"])
def test_each_backend_renders(backend):
    result = run_python(FRAME_SCRIPT, MUJOCO_GL=backend)
    assert result.returncode == 0, (f"MUJOCO_GL={backend} failed (Debian package: "
                                    f"{render._gl.PACKAGES[backend]}):\n{result.stderr}")
    name, module, *shape, low, high = result.stdout.replace("(", "").replace(")", "").replace(",", "").split()
    assert (name, module) == (backend, f"mujoco.{backend}")
    assert shape == ["240", "320", "3"] and int(low) < 60 and int(high) > 200


def test_backend_choice_prefers_egl_then_osmesa_and_respects_mujoco_gl():
    code = "import os, swarm_clean; print(os.environ['MUJOCO_GL'], os.environ['PYOPENGL_PLATFORM'])"
    assert run_python(code).stdout.split() == ["egl", "egl"]
    assert run_python(code, MUJOCO_GL="osmesa").stdout.split() == ["osmesa", "osmesa"]
    # libEGL without a vendor library (libegl-mesa0) cannot initialise a display: OSMesa it is.
    assert run_python(code, __EGL_VENDOR_LIBRARY_FILENAMES=NO_VENDOR).stdout.split() == ["osmesa", "osmesa"]


RENDER_CLI = """
    import sys
    {patch}
    from swarm_clean.interfaces.cli import main
    sys.exit(main(["render", "--policy", "random", "--max-steps", "1", "--quiet", "--out", {out!r}]))
"""


def test_no_backend_is_a_one_line_message_naming_the_packages(tmp_path):
    # As on a machine without libEGL and libOSMesa: no library is found.
    patch = "import ctypes.util; ctypes.util.find_library = lambda name: None"
    result = run_python(RENDER_CLI.format(patch=patch, out=str(tmp_path / "x.mp4")))
    assert result.returncode == 2
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert "libosmesa6" in result.stderr and "libegl" in result.stderr


def test_broken_egl_is_a_one_line_message_suggesting_osmesa(tmp_path):
    # The user asks for EGL, which cannot initialise a display: swarm_clean still imports, and
    # rendering says what to do.
    result = run_python(RENDER_CLI.format(patch="", out=str(tmp_path / "x.mp4")), MUJOCO_GL="egl",
                        __EGL_VENDOR_LIBRARY_FILENAMES=NO_VENDOR)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert "MUJOCO_GL=egl cannot render here" in result.stderr and "MUJOCO_GL=osmesa" in result.stderr


def test_the_video_of_a_ppo_team_shows_the_episode_evaluate_reports(tmp_path):
    from swarm_clean.analysis.evaluate import evaluate
    from swarm_clean.learn.config import PPOConfig, TrainConfig
    from swarm_clean.learn.train import train

    config = TrainConfig(name="tiny", robots=2, arena=ArenaSpec(rows=3, cols=3, dirt="all", obstacles="none"),
                         steps=6, episodes=1, ppo=PPOConfig(n_epochs=1, batch_size=4))
    train(config, tmp_path / "run", progress=False)
    spec = f"ppo:{tmp_path / 'run'}"
    reported = evaluate(spec, episodes=1, seed=4).episodes[0]
    filmed = render.record(config.make_env(seed=4), load_team(spec, 2), tmp_path / "ppo.mp4", seed=4,
                           size=(64, 48), progress=False)
    assert filmed.episodes[0].stats == reported.stats
