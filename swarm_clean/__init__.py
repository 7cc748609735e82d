"""swarm_clean: e-puck swarms that learn to clean tiled floors, in MuJoCo.

The names below load on first use, so ``import swarm_clean`` (and the CLI's start) stays light.
"""

import importlib

from swarm_clean import _gl  # noqa: F401  (chooses MUJOCO_GL before mujoco is imported)

_HOMES = {
    "env": "adapters", "gym_env": "adapters", "parallel_env": "adapters", "ArenaSpec": "arena",
    "CommConfig": "comm", "EnvSettings": "config", "make_env": "environment", "Feature": "features",
    "FORWARD": "motion", "TURN_LEFT": "motion", "TURN_RIGHT": "motion", "MotionConfig": "motion",
    "EnvSpec": "policies", "Policy": "policies", "load_policy": "policies", "RewardConfig": "rewards",
    "TileState": "tilemaps", "BatteryConfig": "battery", "LidarConfig": "lidar", "MarkConfig": "marks",
}

__all__ = ["ArenaSpec", "make_env", "gym_env", "parallel_env", "env", "RewardConfig", "MotionConfig", "CommConfig",
           "EnvSettings", "TileState", "Feature", "BatteryConfig", "LidarConfig", "MarkConfig", "FORWARD", "TURN_LEFT",
           "TURN_RIGHT", "Policy", "EnvSpec", "load_policy"]


def __getattr__(name: str):
    if name not in _HOMES:
        raise AttributeError(f"module 'swarm_clean' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"swarm_clean.{_HOMES[name]}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(list(globals()) + __all__)
