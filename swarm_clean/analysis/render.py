"""Headless pictures and videos of cleaning episodes (MuJoCo offscreen rendering, EGL or OSMesa).

Rendering never runs inside a training loop; training and evaluation call these at their end:

    from swarm_clean.analysis import render
    env = make_env(arena, n_robots, max_steps=300, seed=s)
    render.record(env, team, "run/episode.mp4", seed=s)   # -> Recording(path, frames, fps, episodes)
    render.save_episode_pictures(env, "run/")            # floor.png and coverage.png of that episode
    render.save_floor_png(env, "run/floor.png")          # the floor as it is now (top camera)
    render.save_coverage_heatmap(env, "run/coverage.png", visits=summed_visits)  # no GL needed
    with render.FloorRenderer(env, (640, 480)) as renderer:
        image = renderer.frame()                         # (480, 640, 3) uint8, any time

``team`` is one ``swarm_clean.policies.Policy`` per robot (``load_team`` reads a spec); with the
same ``seed`` as ``make_env`` the video is exactly evaluation episode ``s`` (``evaluate``).
Videos are MP4 (H.264, via imageio-ffmpeg) or GIF (kept in memory: short clips), chosen by the
file's extension. Frames are taken at a fixed simulated rate while the robots move (``speed``
simulated seconds per video second), not one per decision, and carry an overlay: the step, the
percentage of the dirt cleaned and the tiles each robot cleaned.
Dirty tiles are drawn dark over the light floor at render time (the physics model has no tile
geoms); obstacles are the model's red boxes and every robot has its own shell colour. Marks on
the floor (``make_env(marks=...)``) are tinted squares on their tiles, green (visited), blue
(target) or orange (dirt_seen), more opaque the stronger the mark. ``tints`` (e.g. a relational
team's ``attention.LiveAttention``) adds squares of any colour, asked for at every frame.

Cameras: ``"top"`` (the whole arena, framed for 4:3) or ``"robot:K"`` (behind robot K).
When no OpenGL backend works, ``_gl.GLBackendError`` (a ValueError) says what to install.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from pathlib import Path
from typing import Sequence

import imageio.v2 as imageio
import mujoco
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from matplotlib.ticker import MaxNLocator
from PIL import Image, ImageDraw, ImageFont
from tqdm import tqdm

from swarm_clean.analysis.evaluate import EpisodeResult, run_episode, team_list
from swarm_clean.core.memory import HeldFrames
from swarm_clean.core.plain import parse_pair
from swarm_clean.policies.base import Policy
from swarm_clean.sim import _gl
from swarm_clean.sim.mjcf import PHYSICS_TIMESTEP, robot_color

DIRTY_RGBA = np.array([0.10, 0.08, 0.06, 1.0], dtype=np.float32)
TILE_FILL = 0.94  # a dirty patch covers this fraction of its tile's side, so the grid stays visible
MARK_FILL = 0.6  # a mark is a tinted square of this fraction of its tile's side
TINT_FILL = 0.8  # a tint (``tints``) is a square of this fraction of its tile's side
MARK_RGB = {"visited": (0.15, 0.75, 0.25), "target": (0.2, 0.35, 0.95), "dirt_seen": (0.95, 0.55, 0.1)}
TILE_THICKNESS = 0.001  # m
MAX_SIZE = 4096  # px, per side
MAX_FRAMES = 30 * 3600  # an hour of video at 30 fps: more is a mistake (a tiny --speed), not a film
VIDEO_EXTENSIONS = (".mp4", ".gif")
# No multisampling: it halves the frame rate of Mesa's software renderer, and tiles are axis-aligned.
OFFSCREEN_SAMPLES = 0
# The model's lights add up to ~1.5x on upward faces, which washes the robots' colours out; frames
# scale them so a top face is lit about 1x (ambient 0.45 + diffuse ~0.55).
LIGHT_DIFFUSE_SCALE = 0.5
LIGHT_SPECULAR_SCALE = 0.3


@dataclasses.dataclass(frozen=True)
class Recording:
    """What ``record`` wrote: the video, its length in frames and each episode's result."""

    path: Path
    frames: int
    fps: int
    episodes: list[EpisodeResult]

    @property
    def seconds(self) -> float:
        """Length of the video in seconds."""
        return self.frames / self.fps


def parse_camera(camera: str, n_robots: int) -> str:
    """The model camera for ``"top"`` or ``"robot:K"``; a ValueError names the valid choices."""
    if camera == "top":
        return "top"
    kind, _, index = camera.partition(":")
    if kind == "robot" and index.isdigit() and int(index) < n_robots:
        return f"epuck_{int(index)}/chase"
    raise ValueError(f"--camera={camera!r}: use 'top' or 'robot:K' with K in 0..{n_robots - 1}")


def parse_size(value) -> tuple[int, int]:
    """(width, height) from 'WxH' or a pair; both must be even (H.264) and at most MAX_SIZE."""
    text = "x".join(map(str, value)) if isinstance(value, (tuple, list)) else value
    width, height = parse_pair(text, "--size", ("WIDTH", "HEIGHT"), "640x480")
    if not (2 <= width <= MAX_SIZE and 2 <= height <= MAX_SIZE) or width % 2 or height % 2:
        raise ValueError(f"--size={value!r}: width and height must be even numbers of pixels "
                         f"between 2 and {MAX_SIZE}, e.g. 640x480")
    return width, height


class FloorMarkers:
    """What the physics model does not draw, as geoms added to a scene: dirty tiles, marks and ``tints``.

    ``FloorRenderer`` adds them to its frames, the live viewer (``analysis.viewer``) to its window.
    """

    def __init__(self, env, tints=None):
        self.env = env
        self.tints = tints
        layout = env.task.layout
        cols, rows = layout.shape
        ix, iy = np.meshgrid(np.arange(cols), np.arange(rows), indexing="ij")
        centres = layout.tile_center(ix, iy)
        self._tile_pos = np.concatenate([centres, np.full((cols, rows, 1), TILE_THICKNESS / 2)], axis=-1)
        half = layout.spec.tile_size * TILE_FILL / 2
        self._tile_size = np.array([half, half, TILE_THICKNESS / 2])
        self._identity = np.eye(3).ravel()
        # At most a dirt patch and a mark per tile, and the tints' cells.
        self.max_geoms = 2 * cols * rows + (tints.max_cells if tints is not None else 0)

    def add_to(self, scene: mujoco.MjvScene) -> None:
        """Appends the current dirt, marks and tints to ``scene`` (which needs room for ``max_geoms`` more)."""
        self._add_dirt(scene)
        self._add_marks(scene)
        self._add_tints(scene)

    def _add_dirt(self, scene: mujoco.MjvScene) -> None:
        dirty = np.argwhere(self.env.task.maps.dirt)
        for ix, iy in dirty:
            geom = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_BOX, self._tile_size, self._tile_pos[ix, iy],
                                self._identity, DIRTY_RGBA)
            geom.specular = 0.0  # dirt is matt: no highlight under the camera's headlight
            scene.ngeom += 1

    def _add_marks(self, scene: mujoco.MjvScene) -> None:
        marks = self.env.task.feature("marks")
        if marks is None:
            return
        strength = marks.grid()["strength"]
        rgb = MARK_RGB[marks.config.kind]
        size = self._tile_size * np.array([MARK_FILL / TILE_FILL, MARK_FILL / TILE_FILL, 1.0])
        lift = np.array([0.0, 0.0, TILE_THICKNESS])  # just above the dirt
        for ix, iy in np.argwhere(strength > 0):
            alpha = 0.25 + 0.65 * float(strength[ix, iy]) / marks.config.strength
            geom = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_BOX, size, self._tile_pos[ix, iy] + lift,
                                self._identity, np.array([*rgb, alpha], dtype=np.float32))
            geom.specular = 0.0
            scene.ngeom += 1

    def _add_tints(self, scene: mujoco.MjvScene) -> None:
        if self.tints is None:
            return
        size = self._tile_size * np.array([TINT_FILL / TILE_FILL, TINT_FILL / TILE_FILL, 1.0])
        lift = np.array([0.0, 0.0, 2 * TILE_THICKNESS])  # above the dirt and the marks
        for ix, iy, rgba in self.tints.cells(self.env.task.layout.shape):
            geom = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_BOX, size, self._tile_pos[ix, iy] + lift,
                                self._identity, np.asarray(rgba, dtype=np.float32))
            geom.specular = 0.0
            scene.ngeom += 1


class FloorRenderer:
    """Offscreen frames of one environment: tiles coloured by their current state, optional overlay.

    Use it as a context manager (or call ``close``): it owns a GL context. ``tints``: anything with
    ``cells((cols, rows))`` -> [(ix, iy, rgba)] and ``max_cells``, drawn as squares above the floor.
    """

    def __init__(self, env, size=(640, 480), camera: str = "top", overlay: bool = True, max_steps: int | None = None,
                 tints=None):
        self.width, self.height = parse_size(size)
        self.camera = parse_camera(camera, env.n_robots)
        self.env = env
        self.max_steps = max_steps  # the overlay's "step k/max_steps" (default: env.max_steps)
        self._overlay = _Overlay(self.width, self.height) if overlay else None
        self._markers = FloorMarkers(env, tints)
        self._options = mujoco.MjvOption()
        self._options.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = False
        model = env.physics.model.ptr
        _gl.require_backend()
        # The offscreen buffer's size and samples are read once, when the GL context is made.
        saved = (model.vis.global_.offwidth, model.vis.global_.offheight, model.vis.quality.offsamples)
        model.vis.global_.offwidth, model.vis.global_.offheight = self.width, self.height
        model.vis.quality.offsamples = OFFSCREEN_SAMPLES
        try:
            self._renderer = mujoco.Renderer(model, self.height, self.width,
                                             max_geom=model.ngeom + self._markers.max_geoms + 64)
        except Exception as error:  # EGL, OSMesa and PyOpenGL fail with many types; all mean "no context"
            raise _gl.context_error(error) from error
        finally:
            model.vis.global_.offwidth, model.vis.global_.offheight, model.vis.quality.offsamples = saved

    @property
    def tints(self):
        """The squares drawn over the floor at every frame (see the class docstring), or None."""
        return self._markers.tints

    @tints.setter
    def tints(self, tints) -> None:
        self._markers.tints = tints

    def frame(self) -> np.ndarray:
        """The scene now, as a (height, width, 3) uint8 RGB image."""
        physics = self.env.physics
        self._renderer.update_scene(physics.data.ptr, camera=self.camera, scene_option=self._options)
        scene = self._renderer.scene
        for light in scene.lights[:scene.nlight]:
            light.diffuse *= LIGHT_DIFFUSE_SCALE
            light.specular *= LIGHT_SPECULAR_SCALE
        self._markers.add_to(scene)
        image = self._renderer.render()
        if self._overlay is not None:
            self._overlay.draw(image, self.env.task, self.max_steps or self.env.max_steps)
        return image

    def close(self) -> None:
        """Frees the GL context."""
        self._renderer.close()

    def __enter__(self) -> "FloorRenderer":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


class _Overlay:
    """A dark band at the top of a frame: step, % of the dirt cleaned, tiles cleaned per robot.

    The text is drawn (PIL) only when the figures change and blended into every frame.
    """

    def __init__(self, width: int, height: int):
        self.width = width
        self.font = ImageFont.load_default(size=max(9, height // 32))
        self.band_height = min(height, int(self.font.size * 1.6))
        self.margin = max(2, self.font.size // 2)
        self._shown = None
        self._colour = self._alpha = None

    def draw(self, image: np.ndarray, task, max_steps: int) -> None:
        """Writes the overlay of ``task``'s progress into ``image`` in place."""
        maps = task.maps
        shown = (task.step_index, max_steps, maps.dirty_initial, maps.dirty_remaining, tuple(maps.cleaned.tolist()))
        if shown != self._shown:
            self._shown = shown
            self._colour, self._alpha = self._text_layer(*shown)
        band = image[:self.band_height]
        band[:] = band * self._alpha + self._colour

    def _text_layer(self, step, max_steps, initial, remaining, cleaned_per_robot):
        # Returns (premultiplied colour, what is left of the scene): the band is the scene at a third.
        layer = Image.new("RGBA", (self.width, self.band_height), (0, 0, 0, 0))
        draw = ImageDraw.Draw(layer)
        cleaned = 100.0 * (initial - remaining) / initial if initial else 100.0
        text = f"step {step}/{max_steps}   cleaned {cleaned:.0f}%   tiles"
        y = (self.band_height - self.font.size) // 2
        x = self.margin
        draw.text((x, y), text, font=self.font, fill=(255, 255, 255, 255))
        x += draw.textlength(text, font=self.font) + self.margin
        side = self.font.size * 0.8
        top = (self.band_height - side) / 2
        for i, count in enumerate(cleaned_per_robot):
            draw.rectangle((x, top, x + side, top + side), fill=tuple(int(255 * c) for c in robot_color(i)))
            x += side + self.margin / 2
            draw.text((x, y), str(count), font=self.font, fill=(255, 255, 255, 255))
            x += draw.textlength(str(count), font=self.font) + self.margin
        rgba = np.asarray(layer, dtype=np.float32) / 255
        alpha = rgba[..., 3:]
        return 255 * rgba[..., :3] * alpha, (1 - alpha) / 3


@contextlib.contextmanager
def _open_video(path: Path, fps: int):
    """An imageio writer for ``path``, closed on the way out even after an error (imageio's own ``__exit__``
    leaves it, and its ffmpeg process, running then, and ffmpeg may write the file after it was removed)."""
    writer = _video_writer(path, fps)
    try:
        yield writer
    finally:
        writer.close()


def _video_writer(path: Path, fps: int):
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".gif":
        return HeldFrames(imageio.get_writer(path, mode="I", duration=1000 / fps, loop=0),
                          "write an .mp4 (streamed to disk), or raise --speed or lower --max-steps or --episodes")
    return imageio.get_writer(path, format="FFMPEG", fps=fps, codec="libx264", pixelformat="yuv420p",
                              macro_block_size=2, quality=None, ffmpeg_log_level="error",
                              ffmpeg_params=["-preset", "veryfast", "-crf", "23"])


class _FrameGrabber:
    """The task's on_tick hook: writes a frame each time another ``interval`` of simulated time passed."""

    def __init__(self, renderer: FloorRenderer, video, interval: float, bar):
        self.renderer = renderer
        self.video = video
        self.interval = interval
        self.bar = bar
        self.frames = 0
        self.next_time: float | None = None
        self.steps_before = 0  # steps of the earlier episodes, for the progress bar

    def __call__(self, physics) -> None:
        time = physics.data.time + 1e-6  # data.time drifts by ~1e-13 per step; timesteps are >= 1e-4
        if self.next_time is None:  # the episode's first tick, a fraction of a second after reset
            self.next_time = physics.data.time
        if time < self.next_time:
            return
        image = self.renderer.frame()
        while time >= self.next_time:  # a frame interval shorter than a tick repeats the frame
            self.write(image)
            self.next_time += self.interval
        self.bar.update(self.steps_before + self.renderer.env.task.step_index - self.bar.n)

    def start_episode(self, steps_before: int) -> None:
        """Restarts the clock (the next tick gives the episode's first frame) after ``steps_before`` steps."""
        self.next_time = None
        self.steps_before = steps_before

    def write(self, image: np.ndarray) -> None:
        """Appends one frame to the video; a ValueError past MAX_FRAMES."""
        if self.frames >= MAX_FRAMES:
            raise ValueError(f"the video would pass {MAX_FRAMES} frames, so none was written; raise --speed or "
                             "lower --max-steps or --episodes")
        self.video.append_data(image)
        self.frames += 1


def record(env, policies: Sequence[Policy], path, *, max_steps: int | None = None, episodes: int = 1,
           seed: int | None = None, camera: str = "top", size=(640, 480), fps: int = 30, speed: float = 4.0,
           progress: bool = True, tints=None) -> Recording:
    """Plays ``episodes`` episodes (``evaluate.run_episode``, no learning) and writes them to one MP4 or GIF.

    Args:
      policies: one Policy per robot (``load_team(spec, n_robots)`` for a ``--policy`` spec).
      max_steps: steps per episode at most (default and upper bound: ``env.max_steps``); an
        episode also ends when no dirt is left.
      seed: episode k gives its policies seed ``seed + k`` (as ``evaluate`` does); a fresh
        ``make_env(..., seed=s)`` with ``seed=s`` films exactly evaluation episode ``s``.
      camera: "top" or "robot:K".
      size: (width, height) in pixels, or "WxH".
      speed: simulated seconds per second of video; a frame is taken every ``speed / fps``
        simulated seconds of motion.
      progress: show a progress bar (steps) on stderr.
      tints: squares drawn over the floor at every frame (see ``FloorRenderer``), e.g. the
        ``attention.LiveAttention`` of a relational team, whose ``policies`` are then the team.
    Returns:
      A Recording: the path, the number of frames and each episode's EpisodeResult.
    """
    policies = team_list(policies)
    path = Path(path)
    if path.suffix.lower() not in VIDEO_EXTENSIONS:
        raise ValueError(f"video path {str(path)!r}: the file name must end in .mp4 or .gif")
    max_steps = env.max_steps if max_steps is None else max_steps
    if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or max_steps < 1:
        raise ValueError(f"--max-steps={max_steps!r} must be a positive integer")
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ValueError(f"--episodes={episodes!r} must be a positive integer")
    if isinstance(fps, bool) or not isinstance(fps, (int, np.integer)) or not 1 <= fps <= 120:
        raise ValueError(f"--fps={fps!r} must be an integer from 1 to 120")
    if isinstance(speed, bool) or not isinstance(speed, (int, float)) or not 0 < speed < math.inf:
        raise ValueError(f"--speed={speed!r} must be a positive number of simulated seconds per video second")
    if speed / fps < PHYSICS_TIMESTEP / 10:
        raise ValueError(f"--speed={speed!r} at {fps} fps takes over ten frames per physics step "
                         f"({PHYSICS_TIMESTEP} s); use --speed {PHYSICS_TIMESTEP * fps:g} or more")
    interval = speed / fps
    max_steps = min(int(max_steps), env.max_steps)
    tick_steps = _tick_steps(interval, env.physics.timestep(), env.task.motion.control_period)
    results = []
    # Encoded beside the target under a hidden name and renamed once whole, so ``path`` never holds a partial video.
    partial = path.with_name(f".{path.stem}.partial{path.suffix}")
    try:
        with FloorRenderer(env, size, camera, max_steps=max_steps, tints=tints) as renderer, \
                _open_video(partial, fps) as video, \
                tqdm(total=max_steps * episodes, unit="step", desc=path.name, disable=not progress, leave=False) as bar:
            grabber = _FrameGrabber(renderer, video, interval, bar)
            for k in range(episodes):
                grabber.start_episode(steps_before=max_steps * k)
                results.append(run_episode(env, policies, seed=None if seed is None else seed + k,
                                           max_steps=max_steps, on_tick=grabber, tick_steps=tick_steps))
                grabber.write(renderer.frame())  # the final state, with the last step's overlay
                bar.update(max_steps * (k + 1) - bar.n)
    except BaseException:  # the frame cap, a failed frame or Ctrl-C: no partial video is left behind
        partial.unlink(missing_ok=True)
        raise
    partial.replace(path)
    return Recording(path=path, frames=grabber.frames, fps=fps, episodes=results)


def _tick_steps(interval: float, timestep: float, control_period: float) -> int:
    """Physics steps between ticks so that every frame time falls on a tick when it can."""
    frame_steps = interval / timestep
    period_steps = max(1, int(round(control_period / timestep)))
    if abs(frame_steps - round(frame_steps)) > 1e-6:
        return 1
    return math.gcd(int(round(frame_steps)), period_steps)


def save_floor_png(env, path, *, size=(640, 480), camera: str = "top", overlay: bool = True) -> Path:
    """Writes a PNG of the scene as it is now (by default the top view of the floor); returns its path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with FloorRenderer(env, size, camera, overlay=overlay) as renderer:
        imageio.imwrite(path, renderer.frame())
    return path


def save_coverage_heatmap(env, path, *, visits: np.ndarray | None = None, title: str | None = None) -> Path:
    """Writes a PNG heat-map of how often each tile was visited; returns its path.

    Args:
      visits: counts [ix, iy] (e.g. summed over evaluation episodes); default
        ``env.task.visit_counts()``, the current episode's. Obstacle tiles are hatched grey.
    """
    layout = env.task.layout
    visits = env.task.visit_counts() if visits is None else np.asarray(visits)
    if visits.shape != layout.shape:
        raise ValueError(f"visits has shape {visits.shape}; the arena needs [ix, iy] = {layout.shape}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    w, h = layout.size
    extent = (-w / 2, w / 2, -h / 2, h / 2)
    figure = Figure(figsize=(5.2, 4.4), dpi=100)
    FigureCanvasAgg(figure)
    axes = figure.add_subplot()
    counts = np.ma.masked_array(visits.T, mask=layout.obstacle_mask().T)
    shown = axes.imshow(counts, origin="lower", extent=extent, cmap="viridis", interpolation="nearest",
                        vmin=0, vmax=max(1, int(visits.max())))
    axes.set_facecolor("0.6")
    side = layout.spec.tile_size
    for ix, iy in layout.obstacles:
        x, y = layout.tile_center(ix, iy) - side / 2
        axes.add_patch(Rectangle((x, y), side, side, facecolor="0.6", edgecolor="0.3", hatch="///", linewidth=0))
    figure.colorbar(shown, ax=axes, label="visits", ticks=MaxNLocator(integer=True))
    axes.set_xlabel("x (m)")
    axes.set_ylabel("y (m)")
    coverage = (visits[~layout.obstacle_mask()] > 0).mean()
    axes.set_title(title or f"coverage: {100 * coverage:.0f}% of the free tiles visited")
    figure.tight_layout()
    figure.savefig(path)
    return path


def save_episode_pictures(env, folder, *, size=(640, 480)) -> dict[str, Path]:
    """Writes floor.png (top view) and coverage.png into ``folder``; returns their paths by name."""
    folder = Path(folder)
    return {"floor": save_floor_png(env, folder / "floor.png", size=size),
            "coverage": save_coverage_heatmap(env, folder / "coverage.png")}
