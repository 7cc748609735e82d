"""Episode replay pages: one self-contained HTML file to scrub through an episode in a browser.

    from swarm_clean.analysis import replay
    env = make_env(arena, n_robots, max_steps=300, seed=s)
    record = replay.record_episode(env, team, seed=s)   # -> EpisodeRecord(data, result)
    replay.write_page(record, "episode.html")          # open it from disk; nothing is fetched

The episode is played by ``evaluate.run_episode`` (so with the same ``seed`` it is evaluation
episode ``s``) through a thin wrapper of the env that notes, after every step, only what changed:
the robots' poses (in tiles, rounded to 1/100 tile, headings in whole degrees), the tiles cleaned
and by whom, the robots that collided, every robot's reward so far (rounded to 1/100), the radio's
deliveries of that step (each receiver, sender pair that heard in the step's slots) when a radio is
on, the battery levels (whole percent) when a battery is on, and the tiles whose mark strength
changed, in tenths of a fresh mark, when marks are on. The page draws it on a <canvas> with plain
JavaScript: tiles by state (dirty, clean, obstacle, outside), bases, marks as a heat layer, robots
with heading and trail, radio links, battery bars, a timeline slider with play/pause/speed and
per-robot counters at the current step, which at the last step are ``env.task.stats()``'s
``cleaned_per_robot``, ``collisions_per_robot`` and ``reward_per_robot``. A 1000-step episode of 6 robots on 20x20 tiles makes a file of about 0.2 MB.
"""

from __future__ import annotations

import importlib.resources
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from swarm_clean.analysis.evaluate import EpisodeResult, run_episode
from swarm_clean.policies.base import Policy
from swarm_clean.sim.mjcf import robot_color

PAGE_TEMPLATE = "replay_page.html"
PAGE_EXTENSIONS = (".html",)
DATA_PLACEHOLDER = "/*REPLAY_DATA*/null"
MARK_LEVELS = 10  # marks are stored as strength tenths of a fresh mark
# Tile codes of the page's floor string, one character per tile, index iy * cols + ix.
OUTSIDE, OBSTACLE, DIRTY, CLEAN = "x", "#", "d", "."


@dataclass(frozen=True)
class EpisodeRecord:
    """A recorded episode: ``data`` is what the page embeds (plain JSON), ``result`` run_episode's."""

    data: dict
    result: EpisodeResult


class _StepRecorder:
    """The env, seen by ``run_episode``, with a note of what changed after ``reset`` and every ``step``.

    Every other attribute is the env's own, so the episode plays exactly as it does unrecorded.
    """

    def __init__(self, env):
        self._env = env
        task = env.task
        self._layout, self._maps = task.layout, task.maps
        self.radio, self.battery, self.marks = task.feature("comm"), task.feature("battery"), task.feature("marks")
        self.frames: dict[str, list] = {name: [] for name in ("poses", "cleaned", "cleaners", "collisions",
                                                              "reward", "battery", "links", "marks")}

    def __getattr__(self, name):
        return getattr(self._env, name)

    def reset(self):
        """The env's first timestep, after noting the start of the episode."""
        timestep = self._env.reset()
        for frames in self.frames.values():
            frames.clear()
        self.initial_floor = self._floor()
        self._dirt = self._maps.dirt.copy()
        self._cleaned = self._maps.cleaned.copy()
        self._collisions = self._env.task.tracker.collisions.copy()
        self._mark_levels = np.zeros(self._layout.shape, dtype=np.int64)
        self._note()
        return timestep

    def step(self, action, **kwargs):
        """The env's next timestep, after noting what the step changed."""
        timestep = self._env.step(action, **kwargs)
        self._note()
        return timestep

    def _floor(self) -> str:
        """The floor now as one character per tile (OUTSIDE, OBSTACLE, DIRTY, CLEAN), index iy * cols + ix."""
        layout, dirt = self._layout, self._maps.dirt
        cols, rows = layout.shape
        outside = layout.walls | layout.outside
        return "".join(OUTSIDE if (ix, iy) in outside else OBSTACLE if (ix, iy) in layout.obstacles
                       else DIRTY if dirt[ix, iy] else CLEAN for iy in range(rows) for ix in range(cols))

    def _note(self) -> None:
        task, layout, frames = self._env.task, self._layout, self.frames
        cols, _ = layout.shape
        tile_size = layout.spec.tile_size
        width, height = layout.size
        poses = []
        for x, y, yaw in self._env.physics.pose_list():
            poses += [round((x + width / 2) / tile_size, 2), round((y + height / 2) / tile_size, 2),
                      round(math.degrees(yaw)) % 360]
        frames["poses"].append(poses)
        dirt = self._maps.dirt
        frames["cleaned"].append([int(iy * cols + ix) for ix, iy in np.argwhere(self._dirt & ~dirt)])
        self._dirt = dirt.copy()
        cleaned, collisions = self._maps.cleaned.copy(), task.tracker.collisions.copy()
        frames["cleaners"].append(_repeated(cleaned - self._cleaned))
        frames["collisions"].append(_repeated(collisions - self._collisions))
        self._cleaned, self._collisions = cleaned, collisions
        frames["reward"].append([round(float(r), 2) for r in task.rewards.per_robot()])
        if self.battery is not None:
            frames["battery"].append([round(100 * float(f)) for f in self.battery.fraction()])
        if self.radio is not None:
            frames["links"].append(self._deliveries(task.step_index))
        if self.marks is not None:
            frames["marks"].append(self._mark_changes(cols))

    def _deliveries(self, step_index: int) -> list[int]:
        """receiver * n + sender for every packet the channel delivered in this step's slots."""
        if step_index == 0:
            return []
        first_slot = step_index * self.radio.config.slots_per_step
        n = self._env.task.n_robots
        return [receiver * n + sender for receiver in range(n)
                for sender, slot in enumerate(self.radio.last_heard(receiver)[1])
                if sender != receiver and slot >= first_slot]

    def _mark_changes(self, cols: int) -> list[int]:
        """[tile, level, tile, level, …] for the tiles whose mark strength (in tenths) changed."""
        strength = self.marks.grid()["strength"] / self.marks.config.strength
        levels = np.clip(np.ceil(strength * MARK_LEVELS - 1e-6), 0, MARK_LEVELS).astype(np.int64)
        changes = []
        for ix, iy in np.argwhere(levels != self._mark_levels):
            changes += [int(iy * cols + ix), int(levels[ix, iy])]
        self._mark_levels = levels
        return changes


def _repeated(increments: np.ndarray) -> list[int]:
    """Robot ids, each as often as its counter went up (``[0, 2, 0]`` -> ``[1, 1]``)."""
    return [int(robot) for robot, count in enumerate(increments.tolist()) for _ in range(int(count))]


def record_episode(env, policies: Sequence[Policy], *, seed: int | None = None, max_steps: int | None = None,
                   title: str = "") -> EpisodeRecord:
    """Plays one episode (``evaluate.run_episode``, no learning) and keeps what its replay page shows.

    ``seed`` reaches the policies as in ``run_episode``: with ``make_env(..., seed=s)`` and
    ``seed=s`` it is evaluation episode ``s``. ``title`` heads the page (e.g. the policy spec).
    """
    recorder = _StepRecorder(env)
    result = run_episode(recorder, policies, seed=seed, max_steps=max_steps)
    task, layout = env.task, env.task.layout
    cols, rows = layout.shape
    frames = recorder.frames
    radio, marks = recorder.radio, recorder.marks
    data = {
        "title": title,
        "seed": seed,
        "cols": cols,
        "rows": rows,
        "steps": result.steps,
        "max_steps": result.max_steps,
        "robots": task.n_robots,
        "colors": ["#" + "".join(f"{round(255 * c):02x}" for c in robot_color(i)[:3]) for i in range(task.n_robots)],
        "floor": recorder.initial_floor,
        "bases": [[int(ix), int(iy)] for ix, iy in layout.bases],
        "dirty_initial": task.maps.dirty_initial,
        **{name: frames[name] for name in ("poses", "cleaned", "cleaners", "collisions", "reward")},
        "battery": frames["battery"] if recorder.battery is not None else None,
        "radio": None if radio is None else {"mode": radio.config.mode, "links": frames["links"]},
        "marks": None if marks is None else {"kind": marks.config.kind, "levels": MARK_LEVELS,
                                             "changes": frames["marks"]},
    }
    return EpisodeRecord(data=data, result=result)


def final_counters(data: dict) -> dict[str, list]:
    """The per-robot counters a page shows at its last step: cleaned, collisions, reward (and battery %)."""
    n = data["robots"]
    counters = {"cleaned": [0] * n, "collisions": [0] * n, "reward": list(data["reward"][-1])}
    for step_cleaners, step_collisions in zip(data["cleaners"], data["collisions"]):
        for robot in step_cleaners:
            counters["cleaned"][robot] += 1
        for robot in step_collisions:
            counters["collisions"][robot] += 1
    if data["battery"] is not None:
        counters["battery"] = list(data["battery"][-1])
    return counters


def check_path(path: str | Path) -> Path:
    """``path`` as a Path once its name is known to end in .html; ValueError otherwise."""
    path = Path(path)
    if path.suffix.lower() not in PAGE_EXTENSIONS:
        raise ValueError(f"replay path {str(path)!r}: the file name must end in .html")
    return path


def page_html(data: dict) -> str:
    """The replay page of ``data`` (``record_episode``'s): HTML with the data inlined, nothing to fetch."""
    template = importlib.resources.files("swarm_clean.analysis").joinpath(PAGE_TEMPLATE).read_text(encoding="utf-8")
    # "</" cannot end the <script> early once escaped; JSON reads "<\/" as "</".
    embedded = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    return template.replace(DATA_PLACEHOLDER, embedded)


def write_page(record: EpisodeRecord | dict, path: str | Path) -> Path:
    """Writes the replay page of ``record`` (or its data) to ``path`` (.html); returns the path."""
    path = check_path(path)
    data = record.data if isinstance(record, EpisodeRecord) else record
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(page_html(data), encoding="utf-8")
    return path


def write_episode(env, policies: Sequence[Policy], path: str | Path, *, seed: int | None = None,
                  max_steps: int | None = None, title: str = "") -> EpisodeRecord:
    """``record_episode`` then ``write_page`` to ``path``; returns the record."""
    path = check_path(path)
    record = record_episode(env, policies, seed=seed, max_steps=max_steps, title=title)
    write_page(record, path)
    return record


def describe(record: EpisodeRecord, path: str | Path) -> str:
    """One line about a written replay page: where, its size and the episode it holds."""
    stats = record.result.stats
    size_kb = Path(path).stat().st_size / 1e3
    return (f"wrote {path} ({size_kb:.0f} kB, open it in a browser): {record.result.steps} steps, cleaned "
            f"{stats['dirty_initial'] - stats['dirty_remaining']}/{stats['dirty_initial']} dirty tiles, "
            f"per robot {stats['cleaned_per_robot']}")
