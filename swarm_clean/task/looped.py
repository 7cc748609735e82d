"""LoopedBatchEnv: the batch interface over B single-arena environments, stepped in turn.

``make_batch_env`` uses it where the vectorised ``BatchEnv`` has no rule of its own: with a
feature of your own (every built-in is vectorised: the compass, the egocentric patch, the blocked
sensor, the marks, the radio, the battery and the LiDAR), or on the physics backend. Each arena is
``make_env(floor, n_robots, seed=episode_seed(seed, b, k), backend=...)`` for its k-th episode, the
same seeds ``BatchEnv`` uses, so every feature works batched (at single-arena speed).
"""

from __future__ import annotations

import numpy as np

from swarm_clean.maps.arena import ArenaSpec
from swarm_clean.task.batch import episode_seed, floor_spec
from swarm_clean.task.observations import global_state


class LoopedBatchEnv:
    """``BatchEnv``'s interface (reset, step, stats, autoreset modes) over B ``make_env`` environments."""

    def __init__(self, arena: ArenaSpec, n_robots: int, n_arenas: int, *, seed: int | None = None,
                 new_floors: bool = False, autoreset: str = "next_step", env_options: dict | None = None):
        from swarm_clean.task.environment import make_env  # the environment module imports the batch's maker

        self._make_env = make_env
        self.arena, self.n_robots, self.n_arenas, self.seed = arena, n_robots, n_arenas, seed
        self.new_floors, self.autoreset = new_floors, autoreset
        self._options = dict(env_options or {})
        self.max_steps = int(self._options.get("max_steps", 1000))
        self.episodes = np.zeros(n_arenas, np.int64)
        self.done = np.ones(n_arenas, bool)
        self.first = np.ones(n_arenas, bool)
        self.envs: list = [None] * n_arenas
        self._started = False

    def _new_env(self, b: int):
        """Starts arena ``b``'s current episode; returns its first observation."""
        k = int(self.episodes[b])
        seed = episode_seed(self.seed, b, k)
        if self.envs[b] is not None and not self.new_floors:
            self.envs[b].task.reseed(seed)  # a fresh make_env(seed=seed) would draw the same
        else:
            if self.envs[b] is not None:
                self.envs[b].close()
            floor = floor_spec(self.arena, self.seed, b, k) if self.new_floors else self.arena
            self.envs[b] = self._make_env(floor, self.n_robots, seed=seed, **self._options)
        self.done[b] = False
        return self.envs[b].reset().observation

    def begin(self, seeds) -> dict:
        """``BatchEnv.begin``: arena b starts ``make_env(..., seed=seeds[b])``'s first episode."""
        if len(seeds) != self.n_arenas:
            raise ValueError(f"begin needs one seed per arena ({self.n_arenas}), got {len(seeds)}")
        self._last = []
        for b, seed in enumerate(seeds):
            if self.envs[b] is None:
                self.envs[b] = self._make_env(self.arena, self.n_robots, seed=seed, **self._options)
            else:
                self.envs[b].task.reseed(seed)
            self.done[b] = False
            self._last.append(self.envs[b].reset().observation)
        self._started = True
        return _stack(self._last)

    def reset(self, mask: np.ndarray | None = None) -> dict:
        """Starts a new episode in every arena (or where ``mask`` is True); returns the observation."""
        if not self._started:
            self._last = [self._new_env(b) for b in range(self.n_arenas)]
            self._started = True
            return _stack(self._last)
        for b in (range(self.n_arenas) if mask is None else np.flatnonzero(mask).tolist()):
            self.episodes[b] += 1
            self._last[b] = self._new_env(b)
        return _stack(self._last)

    def step(self, actions) -> tuple[dict, np.ndarray, np.ndarray, np.ndarray]:
        """``BatchEnv.step``: (B, n) primitives -> observation, (B, n) rewards, terminated, truncated."""
        actions = np.asarray(actions)
        if actions.shape[:2] != (self.n_arenas, self.n_robots):
            raise ValueError(f"actions must have shape ({self.n_arenas}, {self.n_robots}{', ...' if actions.ndim > 2 else ''}), "
                             f"got {actions.shape}")
        if not self._started:
            raise RuntimeError("call reset() before step()")
        B, n = self.n_arenas, self.n_robots
        rewards = np.zeros((B, n))
        terminated, truncated = np.zeros(B, bool), np.zeros(B, bool)
        restart = self.done.copy()
        final = {}
        for b in range(B):
            if restart[b]:
                if self.autoreset != "off":  # "off": an ended arena waits for reset()
                    self.episodes[b] += 1
                    self._last[b] = self._new_env(b)
                continue
            timestep = self.envs[b].step(actions[b])
            rewards[b] = timestep.reward
            self._last[b] = timestep.observation
            if timestep.last():
                terminated[b], truncated[b] = timestep.discount == 0.0, timestep.discount != 0.0
                self.done[b] = True
        self.first = restart if self.autoreset != "off" else np.zeros(B, bool)
        if self.autoreset == "off":
            self.done |= restart
        if self.autoreset == "same_step" and self.done.any():
            ended = np.flatnonzero(self.done)
            self.first = self.done.copy()  # before the restarts below clear ``done``
            final = _stack([self._last[b] for b in ended])
            self.final_stats = {b: self.stats(b) for b in ended.tolist()}
            for b in ended.tolist():
                self.episodes[b] += 1
                self._last[b] = self._new_env(b)
            self.final_observation = final
            self.done[:] = False
        return _stack(self._last), rewards, terminated, truncated

    def state(self) -> np.ndarray:
        """Every arena's ``observations.global_state``, (B, S) float32."""
        return np.stack([global_state(env) for env in self.envs])

    def stats(self, b: int) -> dict:
        """Arena ``b``'s episode so far (``task.stats()``)."""
        return self.envs[b].task.stats()

    def close(self) -> None:
        for env in self.envs:
            if env is not None:
                env.close()


def _stack(observations: list) -> dict:
    """Per-arena lists of per-robot dicts -> one dict of (B, n, ...) arrays."""
    keys = observations[0][0].keys()
    return {key: np.stack([np.stack([robot[key] for robot in arena]) for arena in observations]) for key in keys}

