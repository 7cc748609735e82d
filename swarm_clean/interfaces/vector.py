"""Views of a batch of arenas (``make_batch_env``) for the RL ecosystem: every (arena, robot) one env.

- ``sb3_vec_env(...)``: a Stable-Baselines3 ``VecEnv`` of B x n envs (the parameter-sharing recipe:
  one policy acts for every robot of every arena). Env ``k`` is robot ``k % n`` of arena ``k // n``.
  Observations are ``flatten_observation``'s float32 vectors, actions ``Discrete(3)``; an arena's
  robots end their episode together and are reset at once, as SB3 expects, with each robot's last
  observation in ``infos[k]["terminal_observation"]``, ``"TimeLimit.truncated"`` at the step limit,
  and the arena's ``stats()`` in ``infos[k]["episode_stats"]``.
- ``gym_vector_env(...)``: a Gymnasium ``VectorEnv`` of the same B x n envs, with Gymnasium's default
  next-step autoreset (``metadata["autoreset_mode"]``): after a step that ends an arena, the next
  step resets its robots and ignores their actions.

Rewards stay individual: env k's reward is its robot's.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from swarm_clean.task.batch_env import make_batch_env
from swarm_clean.task.environment import make_env
from swarm_clean.task.observations import flat_observation_space, flatten_batch


def _robot_space(arena, n_robots, options: dict) -> spaces.Box:
    """One robot's flat observation space, from a tile env with the same settings (cheap: no MuJoCo)."""
    keep = {k: v for k, v in options.items()
            if k not in ("n_arenas", "device", "new_floors", "autoreset", "seed", "private_maps")}
    keep["backend"] = "tiles"
    return flat_observation_space(make_env(arena, n_robots, **keep))


class BatchVecEnv(VecEnv):
    """SB3's ``VecEnv`` over ``make_batch_env(..., autoreset="same_step")``: B x n envs, one per robot."""

    def __init__(self, arena=None, n_robots: int = 1, n_arenas: int = 1, **options):
        options = dict(options, autoreset="same_step", private_maps=False)
        self.batch = make_batch_env(arena, n_robots, n_arenas=n_arenas, **options)
        self.n_arenas, self.n_robots = n_arenas, n_robots
        super().__init__(n_arenas * n_robots, _robot_space(self.batch.arena, n_robots, options), spaces.Discrete(3))
        self._actions = None
        self._seed = options.get("seed")

    def reset(self) -> np.ndarray:
        """Starts every arena (from the seed given to ``seed()``, if any); (B*n, D) observations."""
        if self._seeds and self._seeds[0] is not None:
            self.batch.seed, self.batch._started = int(self._seeds[0]) % 2 ** 32, False
            self.batch.episodes[:] = 0
        self._reset_seeds()
        return self._flat(self.batch.reset())

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions).reshape(self.n_arenas, self.n_robots).astype(np.int64)

    def step_wait(self):
        batch = self.batch
        observation, reward, terminated, truncated = batch.step(self._actions)
        done = terminated | truncated
        infos = [{} for _ in range(self.num_envs)]
        if done.any():
            final = flatten_batch(batch.final_observation)  # (ended, n, D)
            for row, b in enumerate(np.flatnonzero(done).tolist()):
                for i in range(self.n_robots):
                    info = infos[b * self.n_robots + i]
                    info["terminal_observation"] = final[row, i]
                    info["TimeLimit.truncated"] = bool(truncated[b])
                    info["episode_stats"] = batch.final_stats[b]
        return (self._flat(observation), reward.reshape(-1).astype(np.float32),
                np.repeat(done, self.n_robots), infos)

    def _flat(self, observation: dict) -> np.ndarray:
        return flatten_batch(observation).reshape(self.num_envs, -1)

    def close(self) -> None:
        getattr(self.batch, "close", lambda: None)()

    def get_attr(self, attr_name, indices=None):
        return [getattr(self, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name, value, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        return [getattr(self, method_name)(*method_args, **method_kwargs)] * len(self._get_indices(indices))

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * len(self._get_indices(indices))


class BatchVectorEnv(VectorEnv):
    """Gymnasium's ``VectorEnv`` over ``make_batch_env``: B x n envs, next-step autoreset."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, arena=None, n_robots: int = 1, n_arenas: int = 1, **options):
        options = dict(options, autoreset="next_step", private_maps=False)
        self.batch = make_batch_env(arena, n_robots, n_arenas=n_arenas, **options)
        self.n_arenas, self.n_robots = n_arenas, n_robots
        self.num_envs = n_arenas * n_robots
        self.single_observation_space = _robot_space(self.batch.arena, n_robots, options)
        self.single_action_space = spaces.Discrete(3)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Starts every arena; ``seed`` (an int) restarts the batch's seeds from it."""
        if seed is not None:
            if not isinstance(seed, (int, np.integer)):
                raise ValueError(f"seed must be one int for the whole batch, got {seed!r}")
            self.batch.seed, self.batch._started = int(seed), False
            self.batch.episodes[:] = 0
            self._np_random_seed = int(seed)
        return self._flat(self.batch.reset()), {}

    def step(self, actions):
        actions = np.asarray(actions).reshape(self.n_arenas, self.n_robots).astype(np.int64)
        observation, reward, terminated, truncated = self.batch.step(actions)
        n = self.n_robots
        return (self._flat(observation), reward.reshape(-1), np.repeat(terminated, n), np.repeat(truncated, n), {})

    def _flat(self, observation: dict) -> np.ndarray:
        return flatten_batch(observation).reshape(self.num_envs, -1)

    def close_extras(self, **kwargs) -> None:
        getattr(self.batch, "close", lambda: None)()


def sb3_vec_env(arena=None, n_robots: int = 1, n_arenas: int = 1, **options) -> BatchVecEnv:
    """A Stable-Baselines3 ``VecEnv`` of ``n_arenas`` x ``n_robots`` envs (see the module docstring);
    ``options`` are ``make_batch_env``'s."""
    return BatchVecEnv(arena, n_robots, n_arenas, **options)


def gym_vector_env(arena=None, n_robots: int = 1, n_arenas: int = 1, **options) -> BatchVectorEnv:
    """A Gymnasium ``VectorEnv`` of ``n_arenas`` x ``n_robots`` envs (see the module docstring)."""
    return BatchVectorEnv(arena, n_robots, n_arenas, **options)
