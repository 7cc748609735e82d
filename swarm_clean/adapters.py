"""Adapters: one robot as a Gymnasium env, the team as a PettingZoo ParallelEnv.

Both wrap ``make_env`` unchanged. Observations are flattened to float32 vectors by
``flatten_observation``: position (m), heading, IR and the local map patch, scaled to about
[-1, 1]. The integer tile repeats the position and the private map grows with the arena, so both
are left out; the patch carries what the robot knows around it. With marks on the floor their
strength patch (``marks``, in [0, strength]) follows; who wrote a mark and the tile it names
(``mark_writers``, ``mark_tiles``) are left out.
"""

from __future__ import annotations

import functools

import gymnasium
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from swarm_clean import epuck
from swarm_clean.environment import make_env

FLAT_KEYS = ("grid_position", "position", "heading", "proximity", "local_map", "marks")
_SCALE = {"proximity": 1.0 / epuck.IR_MAX_RAW, "local_map": 1.0 / 3.0}


def flatten_observation(observation: dict) -> np.ndarray:
    """One robot's observation dict as a float32 vector (IR and map values scaled to [0, 1])."""
    parts = [np.asarray(observation[k], dtype=np.float32).ravel() * _SCALE.get(k, 1.0)
             for k in FLAT_KEYS if k in observation]
    return np.concatenate(parts)


def flat_observation_space(env) -> spaces.Box:
    """The Box space of ``flatten_observation`` vectors for one robot of ``env``."""
    spec = env.observation_spec()[0]
    low, high = [], []
    for key in FLAT_KEYS:
        if key not in spec:
            continue
        s = spec[key]
        scale = _SCALE.get(key, 1.0)
        size = int(np.prod(s.shape))
        low.append(np.full(size, np.min(s.minimum) * scale, dtype=np.float32))
        high.append(np.full(size, np.max(s.maximum) * scale, dtype=np.float32))
    return spaces.Box(np.concatenate(low), np.concatenate(high), dtype=np.float32)


def robot_action_space(env) -> spaces.Space:
    """One robot's action space: Discrete(3) or a Box of two wheel speeds (rad/s)."""
    if env.task.action_mode == "discrete":
        return spaces.Discrete(3)
    limit = np.float32(epuck.MAX_WHEEL_SPEED)
    return spaces.Box(-limit, limit, shape=(2,), dtype=np.float32)


def _team_action(env, actions: list) -> np.ndarray:
    if env.task.action_mode == "discrete":
        return np.array([int(np.asarray(a).item()) for a in actions], dtype=np.int64)
    return np.array([np.asarray(a, dtype=np.float64).reshape(2) for a in actions])


class CleaningGymEnv(gymnasium.Env):
    """A single e-puck as a Gymnasium env (``make_env`` with n_robots=1)."""

    metadata = {"render_modes": []}

    def __init__(self, **make_env_kwargs):
        make_env_kwargs.setdefault("n_robots", 1)
        if make_env_kwargs["n_robots"] != 1:
            raise ValueError("gym_env drives one robot; use parallel_env for a team "
                             f"(got n_robots={make_env_kwargs['n_robots']})")
        self.env = make_env(**make_env_kwargs)
        self.observation_space = flat_observation_space(self.env)
        self.action_space = robot_action_space(self.env)

    def reset(self, *, seed=None, options=None):
        """Starts an episode; a seed rebuilds the env's random stream from that seed."""
        super().reset(seed=seed)
        if seed is not None:
            self.env.task.random.seed(seed)
        timestep = self.env.reset()
        return flatten_observation(timestep.observation[0]), {}

    def step(self, action):
        """One motion primitive; ``terminated`` when the floor is clean, ``truncated`` at max_steps."""
        timestep = self.env.step(_team_action(self.env, [action]))
        terminated = timestep.last() and timestep.discount == 0.0
        truncated = timestep.last() and not terminated
        info = {"stats": self.env.task.stats()} if timestep.last() else {}
        return (flatten_observation(timestep.observation[0]), float(timestep.reward[0]),
                terminated, truncated, info)


class CleaningParallelEnv(ParallelEnv):
    """The team as a PettingZoo ParallelEnv; agents are "robot_0", "robot_1", ..."""

    metadata = {"render_modes": [], "name": "swarm_clean_v0"}

    def __init__(self, **make_env_kwargs):
        self.env = make_env(**make_env_kwargs)
        self.possible_agents = [f"robot_{i}" for i in range(self.env.n_robots)]
        self.agents = []
        self._observation_space = flat_observation_space(self.env)
        self._action_space = robot_action_space(self.env)

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        return self._observation_space

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        return self._action_space

    def reset(self, seed=None, options=None):
        """Starts an episode for every robot."""
        if seed is not None:
            self.env.task.random.seed(seed)
        timestep = self.env.reset()
        self.agents = list(self.possible_agents)
        observations = {a: flatten_observation(o) for a, o in zip(self.agents, timestep.observation)}
        return observations, {a: {} for a in self.agents}

    def step(self, actions):
        """Every robot acts at once; all agents finish together when the episode ends."""
        ordered = [actions[a] for a in self.possible_agents]
        timestep = self.env.step(_team_action(self.env, ordered))
        done = timestep.last()
        terminated = done and timestep.discount == 0.0
        observations = {a: flatten_observation(o) for a, o in zip(self.possible_agents, timestep.observation)}
        rewards = {a: float(r) for a, r in zip(self.possible_agents, timestep.reward)}
        terminations = {a: terminated for a in self.possible_agents}
        truncations = {a: done and not terminated for a in self.possible_agents}
        infos = {a: {} for a in self.possible_agents}
        if done:
            self.agents = []
        return observations, rewards, terminations, truncations, infos


def gym_env(**make_env_kwargs) -> CleaningGymEnv:
    """One robot as a Gymnasium env; keyword arguments as for ``make_env``."""
    return CleaningGymEnv(**make_env_kwargs)


def parallel_env(**make_env_kwargs) -> CleaningParallelEnv:
    """The team as a PettingZoo ParallelEnv; keyword arguments as for ``make_env``."""
    return CleaningParallelEnv(**make_env_kwargs)
