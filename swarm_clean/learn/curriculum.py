"""Curriculum learning for the robot vacuum (the seed's chapter 5.4): levels of rooms, unlocked by success.

Training starts on the first level's rooms. Every episode draws one of the level's
``maps_per_level`` training rooms (``rooms.generate(level, seed)`` with seeds 0, 1, ...), turned
by a random multiple of 90 degrees, maybe mirrored, its bases placed afresh (``augment``).
Every ``eval_every`` episodes the learners run (acting, not learning) once on each of the level's
``held_out`` test rooms (seeds 1000, 1001, ..., never trained on); when the share of successes
reaches ``threshold`` the next level unlocks. Success: every robot returned to its base with at
least ``min_clean`` of the dirt cleaned. The seed also asks for zero collisions; with the
e-puck's bump-and-back primitives almost every episode touches a wall, so it is left out (say
``max_collisions`` to require it). With ``deterministic`` the held-out episodes take each
policy's most likely action instead of sampling (training episodes always sample).

The record, one row per evaluation (episode, level, success_rate, unlocked), goes to
``curriculum.csv`` and ``curriculum.png`` in the run folder.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from swarm_clean.core.plain import check_number, from_mapping, to_dict
from swarm_clean.maps import rooms
from swarm_clean.maps.arena import ArenaSpec

TEST_SEEDS = 1000  # held-out rooms are generated from seeds 1000, 1001, ...


@dataclass(frozen=True)
class CurriculumConfig:
    """Levels, rooms per level, and the rule that unlocks the next level."""

    levels: tuple[int, ...] = (0, 1, 2, 3, 4)
    maps_per_level: int = 8
    held_out: int = 2
    threshold: float = 0.7
    eval_every: int = 20
    min_clean: float = 0.8
    max_collisions: int | None = None
    augment: bool = True
    deterministic: bool = False

    def __post_init__(self):
        owner = "curriculum"
        levels = self.levels
        if (not isinstance(levels, (list, tuple)) or not levels
                or any(isinstance(v, bool) or v not in rooms.LEVELS for v in levels)):
            raise ValueError(f"{owner}.levels must be a list of room levels from {list(rooms.LEVELS)}, got {levels!r}")
        object.__setattr__(self, "levels", tuple(levels))
        check_number(owner, "maps_per_level", self.maps_per_level, minimum=1, integer=True)
        check_number(owner, "held_out", self.held_out, minimum=1, integer=True)
        check_number(owner, "threshold", self.threshold, minimum=0, maximum=1)
        check_number(owner, "eval_every", self.eval_every, minimum=1, integer=True)
        check_number(owner, "min_clean", self.min_clean, minimum=0, maximum=1)
        if self.max_collisions is not None:
            check_number(owner, "max_collisions", self.max_collisions, minimum=0, integer=True)
        for name in ("augment", "deterministic"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{owner}.{name} must be true or false, got {getattr(self, name)!r}")

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "CurriculumConfig":
        """A config from a mapping (YAML); an unknown key is a ValueError naming it."""
        return from_mapping(cls, values, "curriculum")

    def to_dict(self) -> dict[str, Any]:
        """The config as plain data."""
        return to_dict(self)


def succeeded(stats: dict, min_clean: float, max_collisions: int | None = None) -> bool:
    """Whether an episode's ``task.stats()`` is a success: all robots returned, enough dirt cleaned."""
    cleaned = 1.0 - stats["dirty_remaining"] / stats["dirty_initial"] if stats["dirty_initial"] else 1.0
    returned = all(stats.get("battery", {}).get("returned", [False]))
    collisions_ok = max_collisions is None or max(stats["collisions_per_robot"]) <= max_collisions
    return returned and cleaned >= min_clean and collisions_ok


class Curriculum:
    """Where a run stands in its curriculum: the level, the evaluations so far, the rooms to use."""

    def __init__(self, config: CurriculumConfig, n_robots: int, seed: int = 0, tile_size: float = 0.2):
        self.config = config
        self.n_robots = n_robots
        self.seed = seed
        self.tile_size = tile_size
        self.stage = 0  # index into config.levels
        self.history: list[dict] = []

    @property
    def level(self) -> int:
        """The room level episodes are drawn from now."""
        return self.config.levels[self.stage]

    def arena(self, episode: int) -> ArenaSpec:
        """The training room of ``episode``: fixed by the run's seed, the episode and the current level."""
        rng = np.random.RandomState(np.random.SeedSequence([self.seed, episode, self.level]).generate_state(1))
        room = rooms.generate(self.level, int(rng.randint(self.config.maps_per_level)), bases=self.n_robots,
                              tile_size=self.tile_size)
        return rooms.augment(room, rng, self.n_robots) if self.config.augment else room

    def test_arenas(self) -> list[ArenaSpec]:
        """The current level's held-out rooms (never trained on), as generated."""
        return [rooms.generate(self.level, TEST_SEEDS + k, bases=self.n_robots, tile_size=self.tile_size)
                for k in range(self.config.held_out)]

    def due(self, episode: int) -> bool:
        """True after every ``eval_every``-th episode."""
        return episode % self.config.eval_every == 0

    def evaluate(self, run_test: Callable[[ArenaSpec], dict]) -> float:
        """Share of the held-out rooms where ``run_test(arena)`` (an episode's stats) is a success."""
        results = [succeeded(run_test(arena), self.config.min_clean, self.config.max_collisions)
                   for arena in self.test_arenas()]
        return float(np.mean(results))

    def record(self, episode: int, success_rate: float) -> bool:
        """Notes an evaluation; unlocks the next level (returns True) when the rate reaches the threshold."""
        unlock = success_rate >= self.config.threshold and self.stage + 1 < len(self.config.levels)
        self.history.append({"episode": episode, "level": self.level, "success_rate": round(success_rate, 6),
                             "unlocked": int(unlock)})
        if unlock:
            self.stage += 1
        return unlock

    def unlock_episodes(self) -> dict[int, int]:
        """Level -> the episode whose evaluation unlocked it (the first level at 0)."""
        out = {self.config.levels[0]: 0}
        stage = 0
        for row in self.history:
            if row["unlocked"]:
                stage += 1
                out[self.config.levels[stage]] = row["episode"]
        return out

    # --- persistence ----------------------------------------------------------------------------
    def state(self) -> dict:
        """Plain data to resume from (``restore``)."""
        return {"stage": self.stage, "history": [dict(row) for row in self.history]}

    def restore(self, state: dict) -> None:
        """Continues from a ``state()``."""
        self.stage = int(state["stage"])
        self.history = [dict(row) for row in state["history"]]

    def write(self, folder: str | Path) -> list[Path]:
        """Writes curriculum.csv (one row per evaluation) and curriculum.png; returns their paths."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        folder = Path(folder)
        table = folder / "curriculum.csv"
        with table.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=("episode", "level", "success_rate", "unlocked"))
            writer.writeheader()
            writer.writerows(self.history)
        figure = Figure(figsize=(6, 3.6), dpi=100)
        FigureCanvasAgg(figure)
        axes = figure.add_subplot()
        episodes = [row["episode"] for row in self.history]
        axes.plot(episodes, [row["success_rate"] for row in self.history], marker="o", label="success rate")
        axes.axhline(self.config.threshold, color="0.5", linestyle=":", label="threshold")
        axes.set_ylim(-0.05, 1.05)
        axes.set_xlabel("episode")
        axes.set_ylabel("held-out success rate")
        levels = axes.twinx()
        levels.step(episodes, [row["level"] for row in self.history], where="post", color="tab:orange",
                    label="level")
        levels.set_ylabel("level")
        for level, episode in self.unlock_episodes().items():
            if episode:
                axes.axvline(episode, color="tab:orange", alpha=0.4)
        axes.legend(loc="upper left")
        figure.tight_layout()
        picture = folder / "curriculum.png"
        figure.savefig(picture)
        return [table, picture]
