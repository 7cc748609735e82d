"""Several arenas per learner: each arena plays whole rollout segments by itself, in its own worker process.

Stepping K arenas in lock-step cannot use a second core on this kind of machine: a pipe round
trip to a worker costs ~0.4 ms of wake-up latency per env step (against ~2 ms of work), and
threads also take turns on the GIL for the task's Python. So with ``n_envs`` K > 1 the
parallelism is coarser: each arena plays a *segment* of its episode alone -- the whole episode
(``update: episode``), N env steps (``every:N``) or one step (``update: step``: correct, but a
round trip and a weight transfer per step) -- acting from its own copy of the team's actor
weights, sent with every segment, and drawing its actions from its own generator, seeded from
(the run's seed, the episode number), never from timing. The main process gathers every
arena's segment, feeds the learners and updates them (``loop.play_round``), then sends the
new weights out with the next segments.

``ArenaWorkers(..., processes=False)`` plays the same segments one after another in this
process, with the same generators: the same transitions, for platforms without worker
processes and as the reference the worker path is tested against.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import pickle
import signal
import threading
import time
import traceback
from collections.abc import Callable
from multiprocessing.util import Finalize
from typing import NamedTuple

import numpy as np
import threadpoolctl
import torch

from swarm_clean.learn.acting import TeamActor
from swarm_clean.task.observations import flatten_observation

_ACTING_STREAM = 1  # the acting generator's key beside (seed, episode); the env seed uses (seed, episode)


class Segment(NamedTuple):
    """One arena's transitions since its last segment, and where its episode stands after them.

    ``observations`` (T, robots, obs) are what each robot saw before acting; ``actions``,
    ``values``, ``log_probs`` and ``rewards`` are (T, robots). ``episode_start``: the first
    transition opens the episode. ``last_observations`` (robots, obs) follow the last transition
    (for bootstrapping); ``terminated``: the floor is clean (a true terminal state); ``stats``:
    ``task.stats()`` once the episode has ended (``done``), else None. ``cpu``: CPU seconds of
    the process that played it in simulation (env build, reset, physics), acting and in all.
    """

    observations: np.ndarray
    actions: np.ndarray
    values: np.ndarray
    log_probs: np.ndarray
    rewards: np.ndarray
    episode_start: bool
    last_observations: np.ndarray
    done: bool
    terminated: bool
    stats: dict | None
    cpu: dict


def acting_state(seed: int, episode: int) -> dict:
    """The numpy generator state an arena acts from in ``episode`` of a run seeded ``seed``."""
    key = np.random.SeedSequence([seed, episode, _ACTING_STREAM]).generate_state(4)
    return np.random.RandomState(key).get_state(legacy=False)


@contextlib.contextmanager
def _global_generator(state: dict):
    """numpy's global generator set to ``state`` inside (TeamActor draws from it); ``state`` is updated in place."""
    outside = np.random.get_state(legacy=False)
    np.random.set_state(state)
    try:
        yield
    finally:
        state.update(np.random.get_state(legacy=False))
        np.random.set_state(outside)


class ArenaRollout:
    """One arena playing its episodes segment by segment with ``actor``."""

    def __init__(self, config, actor: TeamActor):
        self.config = config
        self.actor = actor
        self.env = None
        self._build_cpu = 0.0

    def start(self, episode: int, overrides: dict) -> None:
        """Builds and resets ``episode``'s env (``overrides`` go to ``config.make_env``) and seeds its acting."""
        start = time.process_time()
        self.env = None  # the last episode's env goes before the next is built
        self.env = self.config.make_env(seed=self.config.episode_seed(episode), **overrides)
        timestep = self.env.reset()
        self._build_cpu += time.process_time() - start
        self.observations = np.stack([flatten_observation(o) for o in timestep.observation])
        self.generator = acting_state(self.config.seed, episode)
        self.episode_start = True

    def play(self, n_steps: int | None) -> Segment:
        """Plays up to ``n_steps`` env steps (None: to the episode's end) and returns them as a Segment."""
        started = time.process_time()
        cpu = {"simulation": self._build_cpu, "acting": 0.0}
        observations, actions, values, log_probs, rewards = [], [], [], [], []
        timestep = None
        with _global_generator(self.generator):
            while n_steps is None or len(actions) < n_steps:
                before = time.process_time()
                action, value, log_prob = self.actor.act(self.observations[:, None])
                acted = time.process_time()
                timestep = self.env.step(action[:, 0])
                cpu["simulation"] += time.process_time() - acted
                cpu["acting"] += acted - before
                observations.append(self.observations)
                actions.append(action[:, 0])
                values.append(value[:, 0])
                log_probs.append(log_prob[:, 0])
                rewards.append(np.asarray(timestep.reward, dtype=np.float64))
                self.observations = np.stack([flatten_observation(o) for o in timestep.observation])
                if timestep.last():
                    break
        cpu["total"] = self._build_cpu + time.process_time() - started
        self._build_cpu = 0.0
        episode_start, self.episode_start = self.episode_start, False
        done = timestep.last()
        return Segment(np.stack(observations), np.stack(actions), np.stack(values), np.stack(log_probs),
                       np.stack(rewards), episode_start, self.observations, done,
                       done and timestep.discount == 0.0, self.env.task.stats() if done else None, cpu)


def team_weights(actor) -> list[tuple[dict, float]]:
    """Each distinct network of ``actor``'s robots as (state dict of numpy arrays, epsilon), in robot order."""
    policies = list({id(policy): policy for policy in actor.policies}.values())
    return [({name: tensor.numpy() for name, tensor in policy.state_dict().items()}, policy.epsilon)
            for policy in policies]


def load_team_weights(actor, weights: list[tuple[dict, float]]) -> None:
    """Loads ``team_weights`` of another process's actor into ``actor``'s networks of the same config."""
    policies = list({id(policy): policy for policy in actor.policies}.values())
    for policy, (state, epsilon) in zip(policies, weights, strict=True):
        policy.load_state_dict({name: torch.from_numpy(array) for name, array in state.items()})
        policy.epsilon = epsilon
    for robot in range(len(actor.policies)):
        actor.sync(robot)


def _serve(connection, config, team: bytes) -> None:
    """A worker process: plays its arena's segments as the main process asks, until told to stop or orphaned.

    It ignores SIGINT and SIGTERM (a Ctrl-C or a stop sent to the whole process group): the main
    process handles those and then stops or kills its workers; if the main process dies, the
    pipe's end is the worker's end too.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    torch.set_num_threads(1)
    threadpoolctl.threadpool_limits(1, user_api="blas")  # the acting matmuls are small (see learn.train)
    actor = TeamActor(pickle.loads(team))
    arena = ArenaRollout(config, actor)
    connection.send("ready")
    while True:
        try:
            message = connection.recv()
        except (EOFError, OSError):
            return
        if message is None:
            return
        start, weights, n_steps = message
        try:
            cpu = time.process_time()
            load_team_weights(actor, weights)
            if start is not None:
                arena.start(*start)
            segment = arena.play(n_steps)
            segment.cpu["total"] = time.process_time() - cpu  # the weights' loading included
            reply = ("segment", segment)
        except Exception as error:
            reply = ("error", f"{traceback.format_exception_only(error)[-1].strip()}\n\n{traceback.format_exc()}")
        try:
            connection.send(reply)
        except (BrokenPipeError, OSError):
            return
        if reply[0] == "error":
            return


@contextlib.contextmanager
def held_signals():
    """Ctrl-C and SIGTERM wait for the block to finish, then raise KeyboardInterrupt.

    A worker's ``start()`` sends the forkserver what the new process needs; a signal in the middle
    left a half-started worker that printed an ``UnpicklingError`` traceback after the run's
    one-line message. (Outside the main thread, where no handler can be set, the block just runs.)
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    previous = {s: signal.signal(s, lambda signum, frame: caught.append(signum)) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
    if caught:
        raise KeyboardInterrupt


def _context():
    """forkserver where there is one (workers fork from a server that has imported the package once), else spawn.

    Plain fork is avoided: it would copy the training process's torch and threads.
    """
    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(["swarm_clean.learn.train"])
        return context
    return multiprocessing.get_context("spawn")


def _kill(processes: list) -> None:
    for process in processes:
        if process.is_alive():
            process.kill()
        process.join()


class ArenaWorkers:
    """K arenas, each in its own worker process, playing rollout segments for ``actor``'s team.

    ``start(episodes, overrides)`` opens a round (one episode per arena, the first arenas when
    there are fewer episodes than K); ``play(arenas, n_steps)`` has those arenas play their next
    segment at once, each with ``actor``'s current weights, and returns the segments in order
    (the ``loop.Arenas`` interface).
    ``processes=False`` plays them one after another in this process instead (the same results).
    ``close()`` stops the workers; one still playing (an exception or Ctrl-C cut the round) is
    killed, which loses nothing: a round is only ever kept whole.
    """

    def __init__(self, config, n_arenas: int, actor: TeamActor, *, processes: bool = True):
        self.n_arenas = n_arenas
        self.actor = actor
        self.processes = processes
        self.round_size = 0
        self._starts: dict[int, tuple[int, dict]] = {}
        self._in_flight: set[int] = set()
        self._connections, self._workers = [], []
        if not processes:
            self._local = [ArenaRollout(config, actor) for _ in range(n_arenas)]
            return
        context = _context()
        # The robots' networks, pickled once (plain pickle copies the tensors; the workers' own
        # weights are replaced with every segment): much cheaper than building the SB3 models there.
        team = pickle.dumps(actor.policies)
        self._finalizer = Finalize(self, _kill, args=(self._workers,), exitpriority=10)
        try:
            for arena in range(n_arenas):
                parent, child = context.Pipe()
                worker = context.Process(target=_serve, args=(child, config, team), name=f"arena-{arena}", daemon=True)
                with held_signals():  # never half-started: a stop waits for start() to return
                    worker.start()
                child.close()  # the worker holds the only other end: its death reads as EOF here, and ours there
                self._connections.append(parent)
                self._workers.append(worker)
            for arena, connection in enumerate(self._connections):  # start-up errors surface here, not mid-run
                try:
                    connection.recv()
                except (EOFError, OSError):
                    raise self._lost(arena) from None
        except BaseException:
            self.close()
            raise

    @property
    def pids(self) -> list[int]:
        """The worker processes' ids (none with ``processes=False``)."""
        return [worker.pid for worker in self._workers]

    def start(self, episodes: list[int], overrides: list[dict]) -> None:
        """Opens a round: arena k plays ``episodes[k]`` on ``config.make_env(seed, **overrides[k])`` from its next segment."""
        if len(episodes) > self.n_arenas or len(overrides) != len(episodes):
            raise ValueError(f"start needs one overrides mapping per episode and at most {self.n_arenas} episodes, "
                             f"got {len(episodes)} episodes and {len(overrides)} overrides")
        self._starts = {arena: (episode, dict(more)) for arena, (episode, more) in enumerate(zip(episodes, overrides))}
        self.round_size = len(episodes)

    def play(self, arenas: list[int], n_steps: int | None, on_step: Callable[[], None] | None = None) -> list[Segment]:
        """The next segment of each of ``arenas``: up to ``n_steps`` env steps each (None: to the episode's end).

        ``on_step()`` is called once per env step of the longest segment, once all are back.
        """
        segments = self._play_here(arenas, n_steps) if not self.processes else self._play_in_workers(arenas, n_steps)
        if on_step is not None:
            for _ in range(max(len(segment.actions) for segment in segments)):
                on_step()
        return segments

    def _play_here(self, arenas: list[int], n_steps: int | None) -> list[Segment]:
        segments = []
        for arena in arenas:
            if arena in self._starts:
                self._local[arena].start(*self._starts.pop(arena))
            segments.append(self._local[arena].play(n_steps))
        return segments

    def _play_in_workers(self, arenas: list[int], n_steps: int | None) -> list[Segment]:
        weights = team_weights(self.actor)
        for arena in arenas:
            try:
                self._connections[arena].send((self._starts.pop(arena, None), weights, n_steps))
            except OSError:  # a broken pipe: the worker is gone
                raise self._lost(arena) from None
            self._in_flight.add(arena)
        segments = []
        for arena in arenas:
            try:
                kind, value = self._connections[arena].recv()
            except (EOFError, OSError):
                raise self._lost(arena) from None
            self._in_flight.discard(arena)
            if kind == "error":
                raise RuntimeError(f"arena worker {arena} failed: {value}")
            segments.append(value)
        return segments

    def _lost(self, arena: int) -> RuntimeError:
        worker = self._workers[arena]
        worker.join(timeout=1.0)
        return RuntimeError(f"arena worker {arena} (pid {worker.pid}) stopped unexpectedly (exit code {worker.exitcode})")

    def close(self) -> None:
        """Stops every worker (an idle one when told, one still playing at once) and waits for them to end."""
        for arena, (connection, worker) in enumerate(zip(self._connections, self._workers)):
            if arena in self._in_flight:
                worker.kill()
            else:
                with contextlib.suppress(OSError):
                    connection.send(None)
        for worker in self._workers:
            worker.join(timeout=10.0)
        if self._workers:
            self._finalizer()  # kills any worker that did not stop, and reaps them all
        for connection in self._connections:
            connection.close()
        self._in_flight.clear()

    def __enter__(self) -> "ArenaWorkers":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
