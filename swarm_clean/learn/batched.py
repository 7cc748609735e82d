"""BatchArenas: a round's arenas played in lock-step on the batched tile backend (``make_batch_env``).

With ``backend: tiles`` and ``n_envs: B`` the trainer plays a round of B episodes as one batch:
every env step is one ``BatchEnv.step`` for all B arenas and one batched forward pass of every
robot's policy over the running arenas. It is ``loop.LockstepArenas`` with the B single-arena
envs replaced by one batch: arena k of a round plays episode ``episodes[k]`` from
``config.episode_seed(episode)`` (``BatchEnv.begin``), the running arenas act in index order from
numpy's global generator, an arena whose floor is clean waits (``autoreset="off"``) — so the
transitions, and therefore every update, are those of ``LockstepArenas`` over B tile envs, bit for
bit (``tests/test_batched_training.py``). Learners get them as trajectories robot * B + arena, as
from any other ``Arenas``. With ``ppo.critic: central`` each robot's vector is its observation
followed by its arena's global state (``state()``), which only the critic reads.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from swarm_clean.learn.acting import TeamActor
from swarm_clean.learn.config import TrainConfig
from swarm_clean.learn.rollout import Segment
from swarm_clean.task.batch_env import make_batch_env
from swarm_clean.task.features.registry import FEATURES
from swarm_clean.task.observations import flatten_batch


class BatchArenas:
    """The ``loop.Arenas`` of a tile run with ``n_envs`` > 1: one ``make_batch_env`` per round size."""

    processes = False

    def __init__(self, config: TrainConfig, actor: TeamActor):
        self.config = config
        self.actor = actor
        self.env = None
        self._observations = None  # (robots, arenas, obs)
        self._episode_start: list[bool] = []
        self._central = config.ppo.critic == "central"

    @property
    def round_size(self) -> int:
        return 0 if self.env is None else self.env.n_arenas

    def _batch(self, size: int):
        settings = self.config.env_settings()
        return make_batch_env(settings.arena, settings.n_robots, n_arenas=size, backend="tiles", autoreset="off",
                              private_maps=False, observation=settings.observation or "local",
                              reward=settings.reward, max_steps=settings.max_steps, patch_radius=settings.patch_radius,
                              perception=settings.perception, features=settings.features,
                              **{name: getattr(settings, name) for name in FEATURES})

    def start(self, episodes: list[int], overrides: list[dict]) -> None:
        """Opens a round: arena k plays ``episodes[k]``; the batch resets at the round's first step."""
        if any(overrides):
            raise ValueError("a batched tile run plays one floor per round: a curriculum's rooms need n_envs: 1 "
                             "or backend: physics")
        if self.env is None or self.env.n_arenas != len(episodes):
            self.env = self._batch(len(episodes))
        self._seeds = [self.config.episode_seed(episode) for episode in episodes]
        self._observations = None

    def play(self, arenas: list[int], n_steps: int | None, on_step: Callable[[], None] | None = None) -> list[Segment]:
        """The next segment of each of ``arenas``, played together; ``on_step()`` after each env step."""
        started = time.process_time()
        cpu = {"simulation": 0.0, "acting": 0.0}
        env, n_robots = self.env, self.config.robots
        if self._observations is None:
            self._observations = np.ascontiguousarray(self._vectors(env.begin(self._seeds)).transpose(1, 0, 2))
            self._episode_start = [True] * env.n_arenas
            cpu["simulation"] += time.process_time() - started
        # Full-width records, one per env step: an arena's transitions are the first rows of its column
        # (every arena of ``arenas`` plays from this call's first step until it is done).
        observations, actions_taken, values_given, log_probs_given, rewards_earned = [], [], [], [], []
        steps_played = np.zeros(env.n_arenas, np.int64)
        running = np.asarray(arenas)
        full = np.zeros((env.n_arenas, n_robots), np.int64)
        terminated, truncated = np.zeros(env.n_arenas, bool), np.zeros(env.n_arenas, bool)
        stats: dict[int, dict] = {}
        n = 0
        while running.size and (n_steps is None or n < n_steps):
            before = time.process_time()
            actions, values, log_probs = self.actor.act(self._observations[:, running])
            acted = time.process_time()
            cpu["acting"] += acted - before
            observations.append(self._observations.copy())
            for record, value in ((actions_taken, actions), (values_given, values), (log_probs_given, log_probs)):
                row = np.zeros((n_robots, env.n_arenas), dtype=np.asarray(value).dtype)
                row[:, running] = value
                record.append(row)
            full[running] = actions.T
            observation, reward, term, trunc = env.step(full)
            rewards_earned.append(reward.T.astype(np.float64))
            self._observations[:, running] = self._vectors(observation)[running].transpose(1, 0, 2)
            steps_played[running] += 1
            ended = running[(term | trunc)[running]]
            terminated[ended], truncated[ended] = term[ended], trunc[ended]
            for arena in ended.tolist():
                stats[arena] = env.stats(arena)
            running = running[~(term | trunc)[running]]
            cpu["simulation"] += time.process_time() - acted
            n += 1
            if on_step is not None:
                on_step()
        columns = [np.stack(record) for record in (observations, actions_taken, values_given, log_probs_given,
                                                   rewards_earned)]  # (T, robots, arenas[, obs])
        total = (time.process_time() - started) / len(arenas)
        shares = {key: value / len(arenas) for key, value in cpu.items()}
        segments = []
        for arena in arenas:
            t = int(steps_played[arena])
            obs, act, val, logp, rew = (c[:t, :, arena] for c in columns)
            done = bool(terminated[arena] or truncated[arena])
            episode_start, self._episode_start[arena] = self._episode_start[arena], False
            segments.append(Segment(obs, act, val, logp, rew, episode_start, self._observations[:, arena].copy(), done,
                                    bool(terminated[arena]), stats.get(arena), {**shares, "total": total}))
        return segments

    def _vectors(self, observation: dict) -> np.ndarray:
        """(arenas, robots, D) learner vectors: the flat observations, then (central critic) the arena's state."""
        flat = flatten_batch(observation)
        if not self._central:
            return flat
        state = self.env.state()
        return np.concatenate([flat, np.broadcast_to(state[:, None, :], flat.shape[:2] + state.shape[1:])], axis=2)

    def close(self) -> None:
        if self.env is not None and hasattr(self.env, "close"):
            self.env.close()
        self.env = None
