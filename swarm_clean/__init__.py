"""swarm_clean: e-puck swarms that learn to clean tiled floors, in MuJoCo."""

from swarm_clean import _gl  # noqa: F401  (chooses MUJOCO_GL before mujoco is imported)
from swarm_clean.adapters import gym_env, parallel_env
from swarm_clean.arena import ArenaSpec
from swarm_clean.comm import CommConfig
from swarm_clean.environment import make_env
from swarm_clean.features import Feature
from swarm_clean.marks import MarkConfig
from swarm_clean.motion import FORWARD, TURN_LEFT, TURN_RIGHT, MotionConfig
from swarm_clean.policies import EnvSpec, Policy, load_policy
from swarm_clean.rewards import RewardConfig
from swarm_clean.tilemaps import TileState

__all__ = ["ArenaSpec", "make_env", "gym_env", "parallel_env", "RewardConfig", "MotionConfig", "CommConfig", "MarkConfig",
           "TileState", "Feature", "FORWARD", "TURN_LEFT", "TURN_RIGHT", "Policy", "EnvSpec", "load_policy"]
