"""EnvSettings: every ``make_env`` argument but the seed, parsed once at the edge and passed down.

``EnvSettings`` holds every ``make_env`` argument but the seed, parsed once where the user gives
them (CLI flags, a YAML file, Python) and passed down; ``TrainConfig`` is a whole training run
(one YAML file under experiments/), and gives its ``EnvSettings``. All of them are read from plain
data with ``from_dict`` (unknown keys are a ValueError naming them) and written with ``to_dict``.
Besides the fields below, every built-in feature has a field of its name (``comm``, ``marks`` …,
see ``swarm_clean.task.features.registry``), and ``features`` names your own (``FeatureSpec``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from swarm_clean.core.plain import from_mapping, to_dict
from swarm_clean.maps.arena import ArenaSpec
from swarm_clean.task.environment import check_backend, check_settings, make_env
from swarm_clean.task.features.registry import FEATURES, parse_feature_fields, with_feature_fields
from swarm_clean.task.rewards import RewardConfig


@dataclass(frozen=True)
@with_feature_fields
class EnvSettings:
    """Everything ``make_env`` is built from but the seed.

    ``action_mode`` / ``observation`` None: as the team's policies declare (else "discrete" /
    "local"); see ``swarm_clean.analysis.evaluate.fit_team``. ``backend``: "physics" (MuJoCo, the
    default) or "tiles" (tile kinematics, discrete actions only; see ``make_env``).
    """

    arena: ArenaSpec = field(default_factory=ArenaSpec)
    n_robots: int = 1
    action_mode: str | None = None
    observation: str | None = None
    reward: RewardConfig = field(default_factory=RewardConfig)
    max_steps: int = 1000
    wheel_period: float = 0.1
    patch_radius: int = 2
    perception: str = "cross"
    backend: str = "physics"

    def __post_init__(self):
        owner = "settings"
        for name, cls in (("arena", ArenaSpec), ("reward", RewardConfig)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"{owner}.{name} must be a {cls.__name__}, got {getattr(self, name)!r}")
        parse_feature_fields(self, owner)
        check_settings(owner, arena=self.arena, n_robots=self.n_robots, action_mode=self.action_mode,
                       observation=self.observation, max_steps=self.max_steps, wheel_period=self.wheel_period,
                       patch_radius=self.patch_radius, perception=self.perception)
        check_backend(owner, self.backend, self.action_mode)

    def make_env(self, seed: int | None = None, **extra):
        """A fresh environment with these settings; ``extra`` (start_poses, motion) goes to ``make_env``."""
        return make_env(self.arena, self.n_robots, action_mode=self.action_mode or "discrete",
                        observation=self.observation or "local", reward=self.reward, max_steps=self.max_steps,
                        wheel_period=self.wheel_period, patch_radius=self.patch_radius, perception=self.perception,
                        features=self.features, seed=seed, backend=self.backend,
                        **{name: getattr(self, name) for name in FEATURES},
                        **extra)

    def replace(self, **changes) -> EnvSettings:
        """A copy with ``changes``; a change that is None keeps the current value."""
        return dataclasses.replace(self, **{k: v for k, v in changes.items() if v is not None})

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> EnvSettings:
        """Settings from a mapping; an unknown key is a ValueError naming it."""
        return from_mapping(cls, values, "settings", arena=ArenaSpec.from_dict, reward=RewardConfig.from_dict)

    def to_dict(self) -> dict[str, Any]:
        """The settings as plain data; ``from_dict`` reads them back."""
        return to_dict(self)
