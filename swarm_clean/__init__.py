"""swarm_clean: e-puck swarms that learn to clean tiled floors, in MuJoCo.

The public API. Every name below loads on first use, so ``import swarm_clean`` (and the CLI's
start) stays light; ``_HOMES`` says where each one lives. The package is layered, bottom to top:
``core`` < ``maps`` < ``sim`` < ``task`` < ``policies`` < ``runs`` < ``learn`` < ``analysis`` <
``interfaces``; a layer imports only the layers below it (the import-linter contract in
``pyproject.toml``).
"""

import importlib

from swarm_clean.sim import _gl  # noqa: F401  (chooses MUJOCO_GL before mujoco is imported)
from swarm_clean.interfaces import gym_ids  # noqa: F401  (registers the Gymnasium ids: gym.make works after import)

_HOMES = {
    # the world and the task
    "ArenaSpec": "maps.arena", "rooms": "maps", "make_env": "task.environment",
    "make_batch_env": "task.batch_env", "EnvSettings": "task.settings",
    "RewardConfig": "task.rewards", "TileState": "task.tilemaps", "Feature": "task.feature",
    "ObservationEntry": "task.entries", "FeatureSpec": "task.features.registry",
    "MotionConfig": "sim.motion", "FORWARD": "sim.motion", "TURN_LEFT": "sim.motion", "TURN_RIGHT": "sim.motion",
    # the built-in features' configs
    "CommConfig": "task.features.radio", "MarkConfig": "task.features.marks", "BatteryConfig": "task.features.battery",
    "LidarConfig": "task.features.lidar",
    # controllers and the policy specs behind --policy
    "Policy": "policies.base", "EnvSpec": "policies.base", "load_policy": "analysis.registry",
    "load_team": "analysis.registry", "register_policy": "analysis.registry",
    # training, evaluation and statistics
    "TrainConfig": "learn.config", "PPOConfig": "learn.config", "train": "learn.train", "run_episode": "analysis.evaluate",
    "spread": "analysis",
    # adapters to other libraries
    "gym_env": "interfaces.adapters", "parallel_env": "interfaces.adapters", "env": "interfaces.adapters",
    "sb3_vec_env": "interfaces.vector", "gym_vector_env": "interfaces.vector",
}

__all__ = list(_HOMES)


def __getattr__(name: str):
    if name not in _HOMES:
        raise AttributeError(f"module 'swarm_clean' has no attribute {name!r}")
    home = importlib.import_module(f"swarm_clean.{_HOMES[name]}")
    value = getattr(home, name) if hasattr(home, name) else importlib.import_module(f"swarm_clean.{_HOMES[name]}.{name}")
    globals()[name] = value
    return value


def __dir__():
    return sorted(list(globals()) + __all__)
