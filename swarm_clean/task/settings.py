"""EnvSettings: every ``make_env`` argument but the seed, parsed once at the edge and passed down.

``EnvSettings`` holds every ``make_env`` argument but the seed, parsed once where the user gives
them (CLI flags, a YAML file, Python) and passed down; ``TrainConfig`` is a whole training run
(one YAML file under experiments/), and gives its ``EnvSettings``. All of them are read from plain
data with ``from_dict`` (unknown keys are a ValueError naming them) and written with ``to_dict``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Mapping

from swarm_clean.core.plain import from_mapping, to_dict
from swarm_clean.maps.arena import ArenaSpec
from swarm_clean.task.environment import check_settings
from swarm_clean.task.features.battery import BatteryConfig
from swarm_clean.task.features.lidar import LidarConfig
from swarm_clean.task.features.marks import MarkConfig
from swarm_clean.task.features.radio import CommConfig
from swarm_clean.task.rewards import RewardConfig

UPDATE_HELP = "'episode', 'step' or 'every:N' (N env steps, N >= 1)"


def parse_comm(value) -> CommConfig | None:
    return None if value is None else CommConfig.from_dict(value)


@dataclass(frozen=True)
class EnvSettings:
    """Everything ``make_env`` is built from but the seed.

    ``action_mode`` / ``observation`` None: as the team's policies declare (else "discrete" /
    "local"); see ``swarm_clean.analysis.evaluate.fit_team``.
    """

    arena: ArenaSpec = field(default_factory=ArenaSpec)
    n_robots: int = 1
    action_mode: str | None = None
    observation: str | None = None
    reward: RewardConfig = field(default_factory=RewardConfig)
    comm: CommConfig | None = None
    max_steps: int = 1000
    wheel_period: float = 0.1
    patch_radius: int = 2
    perception: str = "cross"
    compass: bool = False
    battery: BatteryConfig | None = None
    lidar: LidarConfig | None = None
    marks: MarkConfig | None = None

    def __post_init__(self):
        owner = "settings"
        for name, cls in (("battery", BatteryConfig), ("lidar", LidarConfig), ("marks", MarkConfig)):
            value = getattr(self, name)
            if isinstance(value, Mapping):
                object.__setattr__(self, name, cls.from_dict(value))
            elif value is not None and not isinstance(value, cls):
                raise ValueError(f"{owner}.{name} must be a mapping of {cls.__name__} fields or null, got {value!r}")
        for name, cls in (("arena", ArenaSpec), ("reward", RewardConfig)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"{owner}.{name} must be a {cls.__name__}, got {getattr(self, name)!r}")
        if self.comm is not None and not isinstance(self.comm, CommConfig):
            object.__setattr__(self, "comm", parse_comm(self.comm))
        check_settings(owner, arena=self.arena, n_robots=self.n_robots, action_mode=self.action_mode,
                       observation=self.observation, max_steps=self.max_steps, wheel_period=self.wheel_period,
                       patch_radius=self.patch_radius, perception=self.perception, compass=self.compass)

    def make_env(self, seed: int | None = None, **extra):
        """A fresh environment with these settings; ``extra`` (start_poses, motion) goes to ``make_env``."""
        from swarm_clean.task.environment import make_env

        return make_env(self.arena, self.n_robots, action_mode=self.action_mode or "discrete",
                        observation=self.observation or "local", reward=self.reward, comm=self.comm,
                        max_steps=self.max_steps, wheel_period=self.wheel_period,
                        patch_radius=self.patch_radius, perception=self.perception, compass=self.compass,
                        battery=self.battery, lidar=self.lidar, marks=self.marks, seed=seed, **extra)

    def replace(self, **changes) -> "EnvSettings":
        """A copy with ``changes``; a change that is None keeps the current value."""
        return dataclasses.replace(self, **{k: v for k, v in changes.items() if v is not None})

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "EnvSettings":
        """Settings from a mapping; an unknown key is a ValueError naming it."""
        return from_mapping(cls, values, "settings", arena=ArenaSpec.from_dict, reward=RewardConfig.from_dict,
                            comm=parse_comm)

    def to_dict(self) -> dict[str, Any]:
        """The settings as plain data; ``from_dict`` reads them back."""
        return to_dict(self)
