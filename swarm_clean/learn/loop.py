"""The round loop: an episode in every arena of a round, every robot learning as the schedule says.

It reads like CleanRL's: every robot samples an action from its policy (all robots in one
batched forward pass, ``acting.TeamActor``), the env steps all robots at once, each learner
stores its transitions; when the schedule says so (episode end, every step, or every N steps)
each learner computes GAE returns bootstrapped from its critic's value of the last observation
(zero only when the floor is clean, i.e. a true terminal state; a truncated episode or a chunk
end bootstraps) and runs ``update.ppo_update``.

Where the arenas play is behind one interface, ``Arenas``: each arena plays a *segment*, the env
steps up to the next update, and hands it back. ``LockstepArenas`` steps them here together,
acting from numpy's global generator (K = 1 training); ``rollout.ArenaWorkers`` plays each in its
own worker process with its own generator (K > 1). ``play_round`` is the same for both.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import time
from collections.abc import Callable
from typing import Protocol

import numpy as np

from swarm_clean.learn.acting import TeamActor
from swarm_clean.learn.config import TrainConfig
from swarm_clean.learn.learner import RobotLearner, distinct
from swarm_clean.learn.rollout import Segment
from swarm_clean.learn.update import draw_permutations
from swarm_clean.task.observations import flatten_observation


class Timings:
    """CPU seconds of this process in simulation, acting (policy forward passes) and learner updates.

    ``total`` is the whole episode loop: those three plus the metrics and TensorBoard logging
    (checkpoints left out). CPU time, not wall time: the shares stay true on a machine shared
    with other work; with several arenas it counts the worker processes' too.
    """

    def __init__(self, seconds: dict | None = None):
        self.seconds = {"simulation": 0.0, "acting": 0.0, "updates": 0.0, "total": 0.0, **(seconds or {})}

    @contextlib.contextmanager
    def __call__(self, name: str):
        start = time.process_time()
        try:
            yield
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.process_time() - start


class Arenas(Protocol):
    """Where a round's episodes play: ``LockstepArenas`` in this process, or ``rollout.ArenaWorkers``."""

    round_size: int  # the arenas of the open round
    processes: bool  # whether segments play in other processes (whose CPU time this one's leaves out)

    def start(self, episodes: list[int], overrides: list[dict]) -> None:
        """Opens a round: arena k plays ``episodes[k]`` on ``config.make_env(seed, **overrides[k])``."""

    def play(self, arenas: list[int], n_steps: int | None, on_step: Callable[[], None] | None = None) -> list[Segment]:
        """The next segment of each of ``arenas`` (indices), up to ``n_steps`` env steps (None: to the episode's end).

        ``on_step()`` is called once per env step of the longest segment, as soon as it is played.
        """


class LockstepArenas:
    """Arenas stepped together in this process (K = 1 training).

    Every running arena's robots act in one batched forward pass per env step, drawing from
    numpy's global generator (seeded by the run, saved in its checkpoints). A segment's CPU time
    spent on several arenas at once is split evenly between them.
    """

    processes = False

    def __init__(self, config: TrainConfig, actor: TeamActor):
        self.config = config
        self.actor = actor
        self.envs: list = []
        self._observations = None  # (robots, arenas, obs): each robot's latest flat observation in each arena
        self._episode_start: list[bool] = []

    @property
    def round_size(self) -> int:
        return len(self.envs)

    def start(self, episodes: list[int], overrides: list[dict]) -> None:
        """Opens a round: builds arena k's env for ``episodes[k]`` (``overrides[k]`` go to ``config.make_env``).

        The envs reset at their first step.
        """
        self.envs = [self.config.make_env(seed=self.config.episode_seed(episode), **more)
                     for episode, more in zip(episodes, overrides, strict=True)]
        self._observations = None

    def step(self, arenas: list[int], actions: np.ndarray) -> list:
        """Steps arenas ``arenas`` (indices) with ``actions`` (one row of robot actions per arena); their TimeSteps."""
        return [self.envs[arena].step(action) for arena, action in zip(arenas, actions)]

    def _reset(self) -> None:
        timesteps = [env.reset() for env in self.envs]
        self._observations = np.stack([[flatten_observation(o) for o in timestep.observation]
                                       for timestep in timesteps], axis=1)
        self._episode_start = [True] * len(self.envs)

    def play(self, arenas: list[int], n_steps: int | None, on_step: Callable[[], None] | None = None) -> list[Segment]:
        """The next segment of each of ``arenas``, played together; ``on_step()`` after each env step."""
        started = time.process_time()
        shares = {arena: {"simulation": 0.0, "acting": 0.0} for arena in arenas}

        def spent(key: str, since: float, on: list[int]) -> float:
            now = time.process_time()
            for arena in on:
                shares[arena][key] += (now - since) / len(on)
            return now

        if self._observations is None:
            self._reset()
            spent("simulation", started, arenas)
        played = {arena: [] for arena in arenas}  # per step: observations, actions, values, log-probs, rewards
        last = {}
        running = list(arenas)
        n = 0
        while running and (n_steps is None or n < n_steps):
            before = time.process_time()
            actions, values, log_probs = self.actor.act(self._observations[:, running])
            acted = spent("acting", before, running)
            timesteps = self.step(running, actions.T)
            spent("simulation", acted, running)
            for j, (arena, timestep) in enumerate(zip(running, timesteps)):
                played[arena].append((self._observations[:, arena].copy(), actions[:, j], values[:, j],
                                      log_probs[:, j], np.asarray(timestep.reward, dtype=np.float64)))
                for robot, observation in enumerate(timestep.observation):
                    self._observations[robot, arena] = flatten_observation(observation)
                last[arena] = timestep
            running = [arena for arena, timestep in zip(running, timesteps) if not timestep.last()]
            n += 1
            if on_step is not None:
                on_step()
        segments = []
        for arena in arenas:
            done = last[arena].last()
            episode_start, self._episode_start[arena] = self._episode_start[arena], False
            cpu = {**shares[arena], "total": (time.process_time() - started) / len(arenas)}
            segments.append(Segment(*(np.stack(column) for column in zip(*played[arena])), episode_start,
                                    self._observations[:, arena].copy(), done, done and last[arena].discount == 0.0,
                                    self.envs[arena].task.stats() if done else None, cpu))
        return segments

    def close(self) -> None:
        self.envs = []


def update_learners(learners: list[RobotLearner], last_values, terminated, threads: int = 1) -> None:
    """Updates ``learners`` (distinct), in order; with ``threads`` > 1 that many at once, the same floats.

    Each learner's minibatch orders are drawn first, in learner order, from numpy's global generator
    (what the updates one after another would draw), so the threads draw nothing; torch's kernels
    release the GIL. Updates that may stop early (``target_kl``) run one after another.
    """
    if threads == 1 or len(learners) < 2 or any(learner.model.target_kl is not None for learner in learners):
        for learner in learners:
            learner.update(last_values, terminated)
        return
    orders = [draw_permutations(learner.model, learner.pending()) for learner in learners]
    with concurrent.futures.ThreadPoolExecutor(min(threads, len(learners))) as pool:
        for done in [pool.submit(learner.update, last_values, terminated, order)
                     for learner, order in zip(learners, orders)]:
            done.result()


def play_round(arenas: Arenas, learners: list[RobotLearner], actor: TeamActor, update_interval: int | None,
               timings: Timings, on_step: Callable[[int], None] | None = None, update_min: int = 0,
               update_threads: int = 1) -> list[dict]:
    """Plays the round ``arenas`` has open, every robot learning; returns each arena's ``task.stats()``.

    Each arena plays up to ``update_interval`` env steps (None: its whole episode) with the
    weights of the last update; one that finishes early (a clean floor) waits for the others. The
    transitions go to the learners as trajectories robot * n_arenas + arena (SB3's n_envs order),
    then every learner updates on all arenas' transitions since its last update (a partial chunk
    left at the end is always used). ``update_min``: a learner holding fewer transitions than this
    does not update yet; it gathers on, and at the round's end keeps them (``RobotLearner.hold``)
    for its next update, in the next round (``TrainConfig.update_min``; 0: every chunk updates).
    ``update_threads``: independent learners updated at once (``update_learners``).
    ``on_step(step)`` is called after each env step of the
    round, before the update that may follow it. The segments' CPU time is added to ``timings``
    (with worker processes also to ``total``, and on its own as ``workers``).
    """
    n_robots, n_arenas = len(learners), arenas.round_size
    last_observations = [None] * n_arenas
    terminated = [False] * n_arenas
    stats = [None] * n_arenas
    running = list(range(n_arenas))
    step = 0

    def stepped() -> None:
        nonlocal step
        step += 1
        if on_step is not None:
            on_step(step)

    while running:
        segments = arenas.play(running, update_interval, stepped)
        with timings("acting"):
            for arena, segment in zip(running, segments):
                for robot, learner in enumerate(learners):
                    learner.store_segment(robot * n_arenas + arena, segment.observations[:, robot],
                                          segment.actions[:, robot], segment.values[:, robot],
                                          segment.log_probs[:, robot], segment.rewards[:, robot], segment.episode_start)
                last_observations[arena] = segment.last_observations
                if segment.done:
                    terminated[arena], stats[arena] = segment.terminated, segment.stats
        for segment in segments:
            for key in ("simulation", "acting"):
                timings.seconds[key] += segment.cpu[key]
            if arenas.processes:
                timings.seconds["total"] += segment.cpu["total"]
                timings.seconds["workers"] = timings.seconds.get("workers", 0.0) + segment.cpu["total"]
        running = [arena for arena, segment in zip(running, segments) if not segment.done]
        with timings("updates"):
            last_values = actor.values(np.stack(last_observations, axis=1)).reshape(-1)
            ends = np.tile(terminated, n_robots)
            due = [learner for learner in distinct(learners) if learner.pending() >= update_min]
            for learner in distinct(learners):
                if learner not in due and not running:
                    learner.hold(last_values, ends)
            update_learners(due, last_values, ends, update_threads)
            for robot in range(n_robots):
                actor.sync(robot)
    return stats


def evaluation_episode(env, learners: list[RobotLearner], deterministic: bool = False) -> dict:
    """Runs one episode with every robot acting on its policy (its most likely action with
    ``deterministic``) and nothing learnt; returns ``env.task.stats()``."""
    timestep = env.reset()
    while not timestep.last():
        actions = [int(learner.model.predict(flatten_observation(obs), deterministic=deterministic)[0])
                   for learner, obs in zip(learners, timestep.observation)]
        timestep = env.step(np.array(actions))
    return env.task.stats()
