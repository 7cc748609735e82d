"""Independent PPO: one stable-baselines3 PPO learner per robot, driven in lock-step over one env.

Each robot has its own actor, critic and optimiser and learns from its own observations and its
own reward; nothing is shared. ``train(config, out_dir)`` runs a whole ``TrainConfig`` and writes
the run folder described in ``swarm_clean.runs.folder``.

The loop (``run_episodes``) reads like CleanRL's: every robot samples an action from its policy
(all robots in one batched forward pass, ``lean_ppo.TeamActor``), the env steps all robots at
once, each learner stores its transition; when the schedule says so (episode end, every step, or
every N steps) each learner computes GAE returns bootstrapped from its critic's value of the last
observation (zero only when the floor is clean, i.e. a true terminal state; a truncated episode
or a chunk end bootstraps) and runs ``lean_ppo.update``, SB3's ``PPO.train()`` maths on the SB3
model's own parameters and optimiser. With ``n_envs`` K > 1 the K arenas run in worker processes
(``swarm_clean.learn.rollout``), each playing the segment between two updates by itself with a copy of
the team's weights; the main process gathers the K segments, feeds them to the learners in the
order the lock-step loop would, and updates on all K arenas' transitions.

Epsilon-greedy exploration (the reference's 0.9 -> 0.05) would make PPO off-policy: an action
taken at random has a different probability than the policy's, and PPO's ratio
pi_new / pi_old assumes pi_old produced the data. Here epsilon is part of the policy instead:
``MixturePolicy`` acts from (1 - eps) * softmax(logits) + eps / n_actions and uses the same
mixture in ``evaluate_actions``, so the stored log-probabilities are those of the behaviour
policy and the ratio stays exact. The mixture is the policy PPO optimises, so a trained robot
(swarm_clean.learn.trained.load_run) samples from it at its last episode's epsilon.
"""

from __future__ import annotations

import contextlib
import io
import shutil
import signal
import threading
import time
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.distributions import Distribution
from stable_baselines3.common.logger import Logger, make_output_format
from stable_baselines3.common.policies import ActorCriticPolicy
from tqdm import tqdm

from swarm_clean.learn import imitation, lean_ppo, networks
from swarm_clean.learn.config import PPOConfig, TrainConfig
from swarm_clean.learn.curriculum import Curriculum
from swarm_clean.learn.legacy import old_module_names
from swarm_clean.learn.rollout import ArenaWorkers
from swarm_clean.runs.folder import RunDir
from swarm_clean.runs.report import episode_rows, plot_run, summarize
from swarm_clean.task.observations import flat_entries, flat_observation_space, flatten_observation, robot_action_space


class MixturePolicy(ActorCriticPolicy):
    """SB3's actor-critic (extractor: swarm_clean.learn.networks); actions from (1 - epsilon) * pi + epsilon * uniform."""

    epsilon: float = 0.0

    def _get_action_dist_from_latent(self, latent_pi: torch.Tensor) -> Distribution:
        """The (mixed) categorical distribution over the robot's discrete actions."""
        logits = self.action_net(latent_pi)
        if self.epsilon > 0.0:
            probs = (1.0 - self.epsilon) * torch.softmax(logits, dim=-1) + self.epsilon / logits.shape[-1]
            logits = torch.log(probs)
        return self.action_dist.proba_distribution(action_logits=logits)


class SpacesEnv(gymnasium.Env):
    """Holds one robot's spaces: SB3's PPO needs an env to be built, never to run (step/reset are not defined)."""

    def __init__(self, observation_space: gymnasium.Space, action_space: gymnasium.Space):
        self.observation_space = observation_space
        self.action_space = action_space


def _silent_logger() -> Logger:
    return Logger(folder=None, output_formats=[])


class _Transitions:
    """One arena's transitions of one robot since its learner's last update."""

    def __init__(self):
        self.observations, self.actions, self.rewards = [], [], []
        self.episode_starts, self.values, self.log_probs = [], [], []


class RobotLearner:
    """One robot's PPO (or the team's, shared): an SB3 model plus the transitions gathered since its last update.

    Transitions are kept per stream, one trajectory each: an arena, or with a shared learner a
    (robot, arena) pair (``run_episodes`` numbers them robot * n_arenas + arena).

    Acting is done for the whole team by ``lean_ppo.TeamActor``; the learner stores what it
    produced (``store``, ``reward``) and updates with ``lean_ppo.update``, SB3's ``PPO.train()``
    maths on the model's own parameters and optimiser.
    """

    def __init__(self, model: PPO):
        if not isinstance(model.action_space, gymnasium.spaces.Discrete):
            raise ValueError(f"RobotLearner needs a Discrete action space, got {model.action_space}")
        self.model = model
        model.set_logger(_silent_logger())
        model.policy.set_training_mode(False)
        self._clear()

    @classmethod
    def create(cls, observation_space: gymnasium.Space, action_space: gymnasium.Space,
               ppo: PPOConfig, layout=None) -> "RobotLearner":
        """A fresh learner (weights drawn from torch's global generator).

        ``layout``: the observation layout (``swarm_clean.task.observations.flat_entries`` of the env's spec), which
        every ``ppo.policy`` but "mlp" splits the flat observation with.
        """
        policy_kwargs = networks.policy_kwargs(ppo, layout)
        with warnings.catch_warnings():
            # n_steps only sizes SB3's own buffer, which is never used.
            warnings.filterwarnings("ignore", message=".*mini-batch size.*")
            model = PPO(MixturePolicy, SpacesEnv(observation_space, action_space), n_steps=ppo.batch_size,
                        learning_rate=ppo.learning_rate, gamma=ppo.gamma, clip_range=ppo.clip_range,
                        ent_coef=ppo.ent_coef, n_epochs=ppo.n_epochs, batch_size=ppo.batch_size,
                        gae_lambda=ppo.gae_lambda, vf_coef=ppo.vf_coef, max_grad_norm=ppo.max_grad_norm,
                        normalize_advantage=ppo.normalize_advantage, target_kl=ppo.target_kl,
                        policy_kwargs=policy_kwargs, device="cpu", verbose=0)
        return cls(model)

    @classmethod
    def load(cls, path: str | Path) -> "RobotLearner":
        """A learner from an SB3 zip written by ``save`` (weights and optimiser state)."""
        with old_module_names():
            return cls(PPO.load(path, device="cpu"))

    def save(self, path: str | Path) -> None:
        """Writes the SB3 zip (policy, critic, optimiser)."""
        self.model.save(path)

    @property
    def epsilon(self) -> float:
        """The exploration mixture weight used when acting and updating."""
        return self.model.policy.epsilon

    @epsilon.setter
    def epsilon(self, value: float) -> None:
        self.model.policy.epsilon = float(value)

    def set_tensorboard(self, folder: str | Path) -> None:
        """Logs SB3's training figures and the episode figures to TensorBoard in ``folder``."""
        self.model.set_logger(Logger(str(folder), [make_output_format("tensorboard", str(folder))]))

    def close(self) -> None:
        self.model.logger.close()

    def _clear(self) -> None:
        self._arenas: dict[int, _Transitions] = {}

    def store(self, stream: int, observation: np.ndarray, action: int, value: float, log_prob: float,
              episode_start: bool) -> None:
        """Stores the start of a transition in ``stream``: what the robot saw, did, and its critic and policy said."""
        transitions = self._arenas.get(stream)
        if transitions is None:
            transitions = self._arenas[stream] = _Transitions()
        transitions.observations.append(observation)
        transitions.actions.append(action)
        transitions.values.append(value)
        transitions.log_probs.append(log_prob)
        transitions.episode_starts.append(episode_start)

    def reward(self, stream: int, reward: float) -> None:
        """Completes the last transition in ``stream`` with the reward it earned."""
        self._arenas[stream].rewards.append(float(reward))

    def store_segment(self, stream: int, observations: np.ndarray, actions: np.ndarray, values: np.ndarray,
                      log_probs: np.ndarray, rewards: np.ndarray, episode_start: bool) -> None:
        """Stores T complete transitions in ``stream`` at once (``store`` then ``reward`` for each; arrays over T).

        ``episode_start``: the first of them opens an episode.
        """
        transitions = self._arenas.get(stream)
        if transitions is None:
            transitions = self._arenas[stream] = _Transitions()
        transitions.observations.extend(observations)
        transitions.actions.extend(int(action) for action in actions)
        transitions.values.extend(values.tolist())
        transitions.log_probs.extend(log_probs.tolist())
        transitions.rewards.extend(float(reward) for reward in rewards)
        transitions.episode_starts.extend([bool(episode_start)] + [False] * (len(actions) - 1))

    def pending(self) -> int:
        """Transitions gathered since the last update, all streams together."""
        return sum(len(t.rewards) for t in self._arenas.values())

    def batch(self, last_values, terminated) -> lean_ppo.Batch:
        """The gathered transitions with GAE advantages and returns, stream after stream (SB3's n_envs order).

        Stream ``k``'s last transition bootstraps from ``last_values[k]``, the critic's value of the
        observation after it, unless ``terminated[k]`` (the floor is clean): truncated episodes
        and chunk ends are not terminal.
        """
        model = self.model
        observations, actions, values, log_probs, advantages, returns = [], [], [], [], [], []
        for arena, t in sorted(self._arenas.items()):
            arena_advantages, arena_returns = lean_ppo.gae(
                np.array(t.rewards, dtype=np.float32), np.array(t.values, dtype=np.float32),
                np.array(t.episode_starts, dtype=np.float32), last_values[arena], bool(terminated[arena]),
                model.gamma, model.gae_lambda)
            observations += t.observations
            actions += t.actions
            values += t.values
            log_probs += t.log_probs
            advantages.append(arena_advantages)
            returns.append(arena_returns)
        return lean_ppo.Batch.from_arrays(np.stack(observations), actions, values, log_probs,
                                          np.concatenate(advantages), np.concatenate(returns))

    def update(self, last_values, terminated) -> None:
        """One PPO update (n_epochs of clipped-surrogate minibatch steps) on the gathered transitions; see ``batch``."""
        if not self.pending():
            return
        batch = self.batch(last_values, terminated)
        self.model.num_timesteps += len(batch.actions)
        lean_ppo.update(self.model, batch)
        self._clear()

    def log_episode(self, episode: int, row: dict) -> None:
        """Writes an episode's figures (and the last update's) to this learner's logger."""
        logger = self.model.logger
        for key in ("total_reward", "tiles_cleaned", "collisions", "steps"):
            logger.record(f"episode/{key}", row[key])
        logger.record("episode/epsilon", self.epsilon)
        logger.dump(step=episode)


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


class Arenas:
    """Arenas stepped in lock-step in this process: K = 1 training and the imitation rounds (the expert drives)."""

    def __init__(self):
        self.envs: list = []

    def build(self, make_env, episodes: list[int]) -> None:
        """Builds one env per episode number with ``make_env(episode)``."""
        self.envs = [make_env(episode) for episode in episodes]

    def reset(self) -> list:
        """Every arena's first TimeStep."""
        return [env.reset() for env in self.envs]

    def step(self, arenas: list[int], actions: np.ndarray) -> list:
        """Steps arenas ``arenas`` (indices) with ``actions`` (one row of robot actions per arena); their TimeSteps."""
        return [self.envs[arena].step(action) for arena, action in zip(arenas, actions)]

    def close(self) -> None:
        self.envs = []


def run_episodes(arenas: Arenas | ArenaWorkers, learners: list[RobotLearner], actor: lean_ppo.TeamActor,
                 update_interval: int | None, timings: Timings, on_step=None) -> list[dict]:
    """Runs one episode in every arena of ``arenas`` with every robot learning; returns each arena's ``task.stats()``.

    All arenas step together; one that finishes early (a clean floor) waits for the others.
    ``update_interval``: env steps between updates (None: only when every arena's episode has
    ended; a partial chunk left at the end is always used). An update uses every arena's
    transitions since the last one. ``on_step(step)`` is called after each env step.

    ``arenas``: built ``Arenas``, stepped here one env step at a time, acting from numpy's global
    generator; or ``ArenaWorkers`` after ``start``, where each arena plays the steps up to the
    next update by itself (see ``run_segments``).
    """
    if isinstance(arenas, ArenaWorkers):
        return run_segments(arenas, learners, actor, update_interval, timings, on_step)
    with timings("simulation"):
        timesteps = arenas.reset()
    # observations[robot, arena]: each robot's latest flat observation in each arena.
    observations = np.stack([[flatten_observation(o) for o in timestep.observation] for timestep in timesteps],
                            axis=1)
    terminated = [False] * len(timesteps)
    running = list(range(len(timesteps)))

    def observe(arena: int, timestep) -> None:
        for robot, observation in enumerate(timestep.observation):
            observations[robot, arena] = flatten_observation(observation)

    # Each (robot, arena) is one trajectory, stream robot * n_arenas + arena; a shared learner holds
    # every robot's streams, an independent one its own robot's.
    n_robots, n_arenas = observations.shape[:2]
    episode_start = True
    step = steps_since_update = 0
    while running:
        with timings("acting"):
            actions, values, log_probs = actor.act(observations[:, running])
            for robot, learner in enumerate(learners):
                for j, arena in enumerate(running):
                    learner.store(robot * n_arenas + arena, observations[robot, arena].copy(), int(actions[robot, j]),
                                  float(values[robot, j]), float(log_probs[robot, j]), episode_start)
        with timings("simulation"):
            timesteps = arenas.step(running, actions.T)
        for arena, timestep in zip(running, timesteps):
            observe(arena, timestep)
            for robot, (learner, reward) in enumerate(zip(learners, timestep.reward)):
                learner.reward(robot * n_arenas + arena, reward)
            if timestep.last():
                terminated[arena] = timestep.discount == 0.0
        running = [arena for arena, timestep in zip(running, timesteps) if not timestep.last()]
        episode_start = False
        step += 1
        steps_since_update += 1
        if not running or steps_since_update == update_interval:
            with timings("updates"):
                last_values = actor.values(observations).reshape(-1)
                for learner in distinct(learners):
                    learner.update(last_values, np.tile(terminated, n_robots))
                for robot in range(n_robots):
                    actor.sync(robot)
            steps_since_update = 0
        if on_step is not None:
            on_step(step)
    return [env.task.stats() for env in arenas.envs]


def run_segments(arenas: ArenaWorkers, learners: list[RobotLearner], actor: lean_ppo.TeamActor,
                 update_interval: int | None, timings: Timings, on_step=None) -> list[dict]:
    """``run_episodes`` for arenas that play in worker processes: one segment per arena between updates.

    Each arena plays up to ``update_interval`` env steps (None: its whole episode) with the
    weights of the last update and its own acting generator (``rollout.acting_state``); their
    transitions go to the learners in the streams the lock-step loop uses (robot * n_arenas +
    arena), so an update sees the same batch layout. ``on_step(step)`` is called for every env
    step of a segment once all arenas' segments are back and the update is done. The workers'
    CPU time is added to ``timings`` (simulation, acting, total, and on its own as ``workers``).
    """
    n_robots, n_arenas = len(learners), arenas.round_size
    last_observations = [None] * n_arenas
    terminated = [False] * n_arenas
    stats = [None] * n_arenas
    running = list(range(n_arenas))
    step = 0
    while running:
        segments = arenas.play(running, update_interval)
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
            for learner in distinct(learners):
                learner.update(last_values, np.tile(terminated, n_robots))
            for robot in range(n_robots):
                actor.sync(robot)
        played = max(len(segment.actions) for segment in segments)
        if on_step is not None:
            for done in range(step + 1, step + played + 1):
                on_step(done)
        step += played
    return stats


def imitation_round(arenas: Arenas, learners: list[RobotLearner], memories: list, config: TrainConfig):
    """An imitation round: the expert drives every arena's episode, then each network clones it.

    Each distinct learner (``memories`` in the same order) is trained on its robots' pairs from
    every arena. Returns each arena's ``task.stats()`` and, per robot, its network's
    ``imitation.clone`` figures.
    """
    settings = config.imitation
    pairs = [([], []) for _ in learners]
    round_stats = []
    for env in arenas.envs:
        stats, observations, actions = imitation.expert_episode(env, imitation.make_experts(settings.expert,
                                                                                            config.robots))
        round_stats.append(stats)
        for robot in range(config.robots):
            pairs[robot][0].append(observations[robot])
            pairs[robot][1].append(actions[robot])
    results = {}
    for learner, memory in zip(distinct(learners), memories):
        robots = [robot for robot, owner in enumerate(learners) if owner is learner]
        observations = np.concatenate([o for robot in robots for o in pairs[robot][0]])
        actions = np.concatenate([a for robot in robots for a in pairs[robot][1]])
        results[id(learner)] = imitation.clone(learner.model.policy, memory, observations, actions,
                                               epochs=settings.epochs, batch_size=config.ppo.batch_size,
                                               max_grad_norm=config.ppo.max_grad_norm)
    return round_stats, [results[id(learner)] for learner in learners]


def evaluation_episode(env, learners: list[RobotLearner], deterministic: bool = False) -> dict:
    """Runs one episode with every robot acting on its policy (its most likely action with
    ``deterministic``) and nothing learnt; returns ``env.task.stats()``."""
    timestep = env.reset()
    while not timestep.last():
        actions = [int(learner.model.predict(flatten_observation(obs), deterministic=deterministic)[0])
                   for learner, obs in zip(learners, timestep.observation)]
        timestep = env.step(np.array(actions))
    return env.task.stats()


def distinct(learners: list[RobotLearner]) -> list[RobotLearner]:
    """Each learner once, in robot order (a shared learner appears for every robot)."""
    return list({id(learner): learner for learner in learners}.values())


def create_learners(config: TrainConfig) -> list[RobotLearner]:
    """The robots' learners, one entry per robot, for the spaces of the env ``config`` describes.

    ``sharing: independent``: a fresh learner per robot; ``shared``: one learner, the same
    object for every robot.
    """
    env = config.make_env(seed=0)
    observation_space, action_space = flat_observation_space(env), robot_action_space(env)
    layout = flat_entries(env.observation_spec()[0])
    if config.sharing == "shared":
        return [RobotLearner.create(observation_space, action_space, config.ppo, layout)] * config.robots
    return [RobotLearner.create(observation_space, action_space, config.ppo, layout) for _ in range(config.robots)]


def _rng_state() -> dict:
    return {"torch_rng": torch.get_rng_state(), "numpy_rng": np.random.get_state()}


def _save_checkpoint(run: RunDir, learners: list[RobotLearner], state: dict) -> Path:
    def write(folder: Path) -> None:
        for i, learner in enumerate(learners):
            learner.save(folder / f"robot_{i}.zip")
        torch.save({**state, **_rng_state()}, folder / "state.pt")

    return run.write_checkpoint(state["episodes_done"], write)


class EpisodeEnd:
    """The run as the last finished episode left it: what a checkpoint written on Ctrl-C must hold.

    The random generators' states and the run state are copied; the learners' zips only when
    they may change inside an episode (step / every:N updates). With episodic updates the live
    learners are still those of the episode's end unless an update has begun since (seen in
    ``num_timesteps``); then no exact checkpoint can be written and the last one stands.
    """

    def __init__(self, learners: list[RobotLearner], state: dict, *, copy_weights: bool):
        self.state = {**state, "timings": dict(state["timings"]), **_rng_state()}
        self.timesteps = [learner.model.num_timesteps for learner in learners]
        self.zips = None
        if copy_weights:
            self.zips = []
            for learner in learners:
                buffer = io.BytesIO()
                learner.save(buffer)
                self.zips.append(buffer.getvalue())

    def save(self, run: RunDir, learners: list[RobotLearner]) -> Path | None:
        """Writes this episode end as a checkpoint (unless it is one already); None when it cannot be exact."""
        episodes_done = self.state["episodes_done"]
        if not episodes_done or run.latest_checkpoint() == run.checkpoint_path(episodes_done):
            return None
        if self.zips is None and [learner.model.num_timesteps for learner in learners] != self.timesteps:
            return None

        def write(folder: Path) -> None:
            for i, learner in enumerate(learners):
                path = folder / f"robot_{i}.zip"
                if self.zips is None:
                    learner.save(path)
                else:
                    path.write_bytes(self.zips[i])
            torch.save(self.state, folder / "state.pt")

        return run.write_checkpoint(episodes_done, write)


@contextlib.contextmanager
def _signal_handlers(signums, handler):
    """``handler`` for the signals ``signums`` while the block runs (in the main thread; elsewhere
    Python cannot set handlers, and the block runs as it is), the previous handlers after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {signum: signal.signal(signum, handler) for signum in signums}
    try:
        yield
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def _sigterm_as_interrupt():
    """SIGTERM raises KeyboardInterrupt (as Ctrl-C does) while training."""
    return _signal_handlers((signal.SIGTERM,), _raise_interrupt)


def _signals_deferred():
    """Ctrl-C and SIGTERM do nothing while the block runs, so a second signal cannot cut short the
    checkpoint that the first one asked for; the run stops right after it.

    The handlers are swapped rather than the signals masked: a process-directed signal reaches
    whichever thread does not mask it (torch's, TensorBoard's), and Python then runs the handler
    in the main thread all the same.
    """
    return _signal_handlers((signal.SIGINT, signal.SIGTERM), lambda signum, frame: None)


def load_checkpoint(run: RunDir, checkpoint: Path, n_robots: int, *,
                    shared: bool = False) -> tuple[list[RobotLearner], dict]:
    """The learners (one entry per robot; ``shared``: robot 0's for all) and run state in ``checkpoint``.

    A ValueError says what is wrong with the checkpoint.
    """
    problem = run.checkpoint_problem(checkpoint, n_robots)
    if problem is None:
        try:
            state = torch.load(checkpoint / "state.pt", weights_only=False)
            if shared:
                return [RobotLearner.load(run.robot_checkpoint(0, checkpoint))] * n_robots, state
            return [RobotLearner.load(run.robot_checkpoint(i, checkpoint)) for i in range(n_robots)], state
        except Exception as error:  # SB3 and torch raise many types for a damaged or foreign file
            problem = f"it does not load ({type(error).__name__}: {error})"
    raise ValueError(f"checkpoint {checkpoint.name}: {problem}")


def _start(config: TrainConfig, run: RunDir, resume: bool):
    """Learners and run state (episodes done, env steps, wall time, timings) to continue from.

    Resuming uses the newest checkpoint that loads, with a warning for each one skipped; a run
    that stopped before its first checkpoint starts again from episode 1. Reads only: nothing in
    the run folder changes here.
    """
    checkpoints = run.checkpoints() if resume else []
    for checkpoint in reversed(checkpoints):
        try:
            learners, state = load_checkpoint(run, checkpoint, config.robots, shared=config.sharing == "shared")
        except ValueError as error:
            warnings.warn(f"{run.path}: skipping {error}", stacklevel=3)
            continue
        torch.set_rng_state(state["torch_rng"])
        np.random.set_state(state["numpy_rng"])
        return learners, state
    if checkpoints:
        raise ValueError(f"{run.path}: no checkpoint loads ({', '.join(c.name for c in checkpoints)}); "
                         "start the run again with --overwrite")
    # SB3 draws initial weights and action samples from torch's global generator, and minibatch
    # order from numpy's: seeding both makes a run repeatable.
    torch.manual_seed(config.seed)
    np.random.seed(config.seed)
    state = dict(episodes_done=0, env_steps=0, wall_time=0.0, timings={})
    return create_learners(config), state


def _check_resumable(config: TrainConfig, stored: TrainConfig, path: Path) -> None:
    changed = [key for key, value in config.to_dict().items()
               if key != "episodes" and stored.to_dict()[key] != value]
    if changed:
        raise ValueError(f"--resume: {changed} differ from {path / 'config.yaml'}; a resumed run may only "
                         "change 'episodes' (its total)")


def train(config: TrainConfig, out_dir: str | Path, *, resume: bool = False, overwrite: bool = False,
          progress: bool = True) -> dict:
    """Trains one PPO learner per robot as ``config`` says, writing the run folder ``out_dir``.

    ``resume`` continues ``out_dir`` from its newest intact checkpoint up to ``config.episodes``
    in all, replaying no finished episode and skipping none; ``overwrite`` clears another run's
    files from ``out_dir`` first (without it such a folder is refused). Everything is checked
    before anything is written, a start that fails leaves the folder as it was, and the folder
    is locked while the run goes. Ctrl-C (KeyboardInterrupt) or SIGTERM saves a checkpoint of
    the finished episodes and the summary, then re-raises (a second signal while the checkpoint is
    written is ignored, so it cannot lose it). Uses one torch thread (the networks
    are small; runs go in parallel processes instead).

    Returns:
      The summary written to ``summary.json`` (see ``swarm_clean.runs.report.summarize``), plus
      ``run_dir`` and ``interrupted``.
    """
    run = RunDir(out_dir)
    created = not run.path.exists()
    try:
        with run.lock(), _sigterm_as_interrupt():
            return _train(config, run, resume=resume, overwrite=overwrite, progress=progress)
    except BaseException:
        if created and not run.run_files():  # a start that failed: leave nothing behind
            shutil.rmtree(run.path, ignore_errors=True)
        raise


def _train(config: TrainConfig, run: RunDir, *, resume: bool, overwrite: bool, progress: bool) -> dict:
    if resume and overwrite:
        raise ValueError("--resume continues the run in the folder and --overwrite clears it; give one of them")
    if resume:
        stored = TrainConfig.from_run(run)
        _check_resumable(config, stored, run.path)
    torch.set_num_threads(1)
    learners, state = _start(config, run, resume)
    if config.episodes < state["episodes_done"]:
        raise ValueError(f"episodes={config.episodes} is fewer than the {state['episodes_done']} episodes "
                         f"{run.path} has done; episodes is the run's total, so give at least that")
    if not resume:
        run.claim(overwrite=overwrite)
    if not resume or stored != config:
        run.write_config(config)
    run.truncate_metrics(state["episodes_done"])
    curriculum = None
    if config.curriculum is not None:
        curriculum = Curriculum(config.curriculum, config.robots, config.seed, config.arena.tile_size)
        if state.get("curriculum"):
            curriculum.restore(state["curriculum"])
    timings = Timings(state["timings"])
    for i, learner in enumerate(distinct(learners)):  # a shared learner logs to robot 0's folder
        learner.set_tensorboard(run.tensorboard_dir(i))
    metrics = run.open_metrics()
    bar = tqdm(total=config.episodes, initial=state["episodes_done"], unit="ep", disable=not progress,
               dynamic_ncols=True)

    def show_step(step: int) -> None:
        if step % 200 == 0:
            bar.set_postfix_str(f"step {step}/{config.steps}")

    actor = lean_ppo.TeamActor([learner.model.policy for learner in learners])
    memories = []
    if config.imitation is not None:
        memories = [imitation.ExpertMemory(**saved) for saved in state.get("imitation_memory", [])] or [
            imitation.ExpertMemory(config.imitation.memory) for _ in distinct(learners)]

    def room(episode: int) -> dict:
        return {} if curriculum is None else {"arena": curriculum.arena(episode)}

    def make_env(episode: int):
        return config.make_env(seed=config.episode_seed(episode), **room(episode))

    # K = 1 and the expert's imitation rounds step here; with K > 1 the PPO rounds play in workers.
    arenas = Arenas()
    workers = None
    interrupted = False
    episode_end = None
    try:
        if config.n_envs > 1:
            workers = ArenaWorkers(config, config.n_envs, actor)
        started = time.perf_counter() - state["wall_time"]  # the workers' start-up (a few seconds, once) left out
        while state["episodes_done"] < config.episodes:
            with timings("total"):
                # One round: an episode in each of the n_envs arenas, all at the epsilon of the first.
                first = state["episodes_done"] + 1
                episodes = list(range(first, min(first + config.n_envs, config.episodes + 1)))
                imitating = config.imitation is not None and config.imitation.is_imitation_episode(first, config.seed)
                if workers is None or imitating:
                    with timings("simulation"):
                        arenas.build(make_env, episodes)
                else:
                    workers.start(episodes, [room(episode) for episode in episodes])
                for learner in learners:
                    learner.epsilon = 0.0 if config.epsilon is None else config.epsilon.value(first)
                cloned = None
                if imitating:
                    with timings("imitation"):
                        round_stats, cloned = imitation_round(arenas, learners, memories, config)
                    for robot in range(config.robots):
                        actor.sync(robot)
                    state["imitation_memory"] = [memory.state() for memory in memories]
                else:
                    round_stats = run_episodes(arenas if workers is None else workers, learners, actor,
                                               config.update_interval, timings,
                                               on_step=show_step if config.steps >= 2000 else None)
                wall_time = time.perf_counter() - started
                state.update(episodes_done=episodes[-1],
                             env_steps=state["env_steps"] + sum(stats["steps"] for stats in round_stats),
                             wall_time=wall_time, timings=timings.seconds)
            progress = None if curriculum is None else {"curriculum_level": curriculum.level}
            if curriculum is not None and any(curriculum.due(e) for e in episodes):
                with timings("evaluation"):
                    rate = curriculum.evaluate(
                        lambda arena: evaluation_episode(config.make_env(seed=0, arena=arena), learners,
                                                         curriculum.config.deterministic))
                unlocked = curriculum.record(episodes[-1], rate)
                state["curriculum"] = curriculum.state()
                evaluated = {**progress, "success_rate": round(rate, 6), "unlocked": int(unlocked)}
            else:
                evaluated = progress
            with timings("total"):
                for episode, stats in zip(episodes, round_stats):  # the evaluation goes with the round's last
                    rows = episode_rows(episode, stats, wall_time, cloned,
                                        evaluated if episode == episodes[-1] else progress)
                    metrics.write_episode(rows)
                    for learner, row in zip(distinct(learners), rows):  # shared: robot 0's row
                        learner.log_episode(episode, row)
            checkpoint_due = (any(e % config.checkpoint_every == 0 for e in episodes)
                              or episodes[-1] == config.episodes)
            if checkpoint_due:
                _save_checkpoint(run, learners, state)
            episode_end = EpisodeEnd(learners, state, copy_weights=not checkpoint_due
                                     and config.update_interval is not None)
            stats = round_stats[-1]
            bar.set_postfix(reward=f"{np.mean(stats['reward_per_robot']):.1f}",
                            tiles=sum(stats["cleaned_per_robot"]),
                            steps_s=f"{state['env_steps'] / max(wall_time, 1e-9):.0f}", refresh=False)
            bar.update(len(episodes))
    except KeyboardInterrupt:
        interrupted = True
        # The checkpoint holds the run as the last finished episode left it, never a part of the
        # episode in flight, so a resume replays that episode exactly as an uninterrupted run would.
        if episode_end is not None:
            with _signals_deferred():  # a second signal is ignored until the checkpoint is written
                episode_end.save(run, learners)
        raise
    finally:
        if workers is not None:
            workers.close()
        arenas.close()
        bar.close()
        metrics.close()
        for learner in distinct(learners):
            learner.close()
        summary = summarize(run.read_metrics(), config.robots, wall_time=state["wall_time"],
                            timings=timings.seconds)
        summary.update(name=config.name, interrupted=interrupted)
        if curriculum is not None:
            summary["curriculum"] = {"level": curriculum.level, "unlock_episodes": curriculum.unlock_episodes(),
                                     "evaluations": len(curriculum.history),
                                     "last_success_rate": (curriculum.history[-1]["success_rate"]
                                                           if curriculum.history else None)}
        run.write_summary(summary)
        plot_run(run, config.robots)
        if curriculum is not None:
            curriculum.write(run.path)
    summary["run_dir"] = str(run.path)
    return summary
