"""Independent PPO: one stable-baselines3 PPO learner per robot, driven in lock-step over one env.

Each robot has its own actor, critic and optimiser and learns from its own observations and its
own reward; nothing is shared. ``train(config, out_dir)`` runs a whole ``TrainConfig`` and writes
the run folder described in ``swarm_clean.runs``.

The loop (``run_episode``) reads like CleanRL's: every robot samples an action from its policy,
the env steps all robots at once, each learner stores its transition; when the schedule says so
(episode end, every step, or every N steps) each learner builds an SB3 ``RolloutBuffer`` sized
to exactly the transitions it holds, computes GAE returns bootstrapped from its critic's value of
the last observation (zero only when the floor is clean, i.e. a true terminal state; a truncated
episode or a chunk end bootstraps), and runs SB3's ``PPO.train()`` on it.

Epsilon-greedy exploration (the reference's 0.9 -> 0.05) would make PPO off-policy: an action
taken at random has a different probability than the policy's, and PPO's ratio
pi_new / pi_old assumes pi_old produced the data. Here epsilon is part of the policy instead:
``MixturePolicy`` acts from (1 - eps) * softmax(logits) + eps / n_actions and uses the same
mixture in ``evaluate_actions``, so the stored log-probabilities are those of the behaviour
policy and the ratio stays exact. The mixture is the policy PPO optimises, so a trained robot
(swarm_clean.policies.ppo.load_run) samples from it at its last episode's epsilon.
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
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.distributions import Distribution
from stable_baselines3.common.logger import Logger, make_output_format
from stable_baselines3.common.policies import ActorCriticPolicy
from tqdm import tqdm

from swarm_clean import encoders
from swarm_clean.adapters import flat_observation_space, flatten_observation, robot_action_space
from swarm_clean.config import PPOConfig, TrainConfig
from swarm_clean.curriculum import Curriculum
from swarm_clean.runs import RunDir, episode_rows, plot_run, summarize


class MixturePolicy(ActorCriticPolicy):
    """SB3's MLP actor-critic whose action distribution is (1 - epsilon) * pi + epsilon * uniform."""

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


class RobotLearner:
    """One robot's PPO: an SB3 model plus the transitions gathered since its last update."""

    def __init__(self, model: PPO):
        if not isinstance(model.action_space, gymnasium.spaces.Discrete):
            raise ValueError(f"RobotLearner needs a Discrete action space, got {model.action_space}")
        self.model = model
        model.set_logger(_silent_logger())
        self._clear()

    @classmethod
    def create(cls, observation_space: gymnasium.Space, action_space: gymnasium.Space,
               ppo: PPOConfig, segments=None) -> "RobotLearner":
        """A fresh learner (weights drawn from torch's global generator).

        ``segments`` (``encoders.flat_segments`` of the env's spec) lays out the flat observation
        for ``ppo.policy: multi_encoder``.
        """
        policy_kwargs = dict(net_arch=dict(pi=list(ppo.net_arch), vf=list(ppo.critic_layers)),
                             activation_fn=torch.nn.ReLU, **encoders.policy_kwargs(ppo.policy, segments))
        with warnings.catch_warnings():
            # n_steps only sizes SB3's own buffer, which is replaced by one per update.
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
        self.observations, self.actions, self.rewards = [], [], []
        self.episode_starts, self.values, self.log_probs = [], [], []

    def act(self, observation: np.ndarray, episode_start: bool) -> int:
        """Samples an action for ``observation`` and stores it as the start of a transition."""
        with torch.no_grad():
            action, value, log_prob = self.model.policy(torch.as_tensor(observation[None]))
        self.observations.append(observation)
        self.actions.append(int(action.item()))
        self.episode_starts.append(episode_start)
        self.values.append(value.flatten())
        self.log_probs.append(log_prob.flatten())
        return self.actions[-1]

    def reward(self, reward: float) -> None:
        """Completes the last transition with the reward it earned."""
        self.rewards.append(float(reward))

    def pending(self) -> int:
        """Transitions gathered since the last update."""
        return len(self.rewards)

    def rollout_buffer(self, last_observation: np.ndarray, terminated: bool) -> RolloutBuffer:
        """The gathered transitions in an SB3 RolloutBuffer with GAE advantages and returns.

        The last transition bootstraps from the critic's value of ``last_observation`` unless
        ``terminated`` (the floor is clean): truncated episodes and chunk ends are not terminal.
        """
        model = self.model
        buffer = RolloutBuffer(self.pending(), model.observation_space, model.action_space, device="cpu",
                               gae_lambda=model.gae_lambda, gamma=model.gamma, n_envs=1)
        for obs, action, reward, start, value, log_prob in zip(self.observations, self.actions, self.rewards,
                                                               self.episode_starts, self.values, self.log_probs):
            buffer.add(obs[None], np.array([action]), np.array([reward]), np.array([start]), value, log_prob)
        with torch.no_grad():
            last_value = model.policy.predict_values(torch.as_tensor(last_observation[None]))
        buffer.compute_returns_and_advantage(last_value, np.array([terminated]))
        return buffer

    def update(self, last_observation: np.ndarray, terminated: bool) -> None:
        """One PPO update (SB3's ``train()``: n_epochs of clipped-surrogate minibatch steps) on the gathered transitions."""
        if not self.pending():
            return
        self.model.rollout_buffer = self.rollout_buffer(last_observation, terminated)
        self.model.num_timesteps += self.pending()
        self.model.train()
        self.model.policy.set_training_mode(False)
        self.model.rollout_buffer = None
        self._clear()

    def log_episode(self, episode: int, row: dict) -> None:
        """Writes an episode's figures (and the last update's) to this learner's logger."""
        logger = self.model.logger
        for key in ("total_reward", "tiles_cleaned", "collisions", "steps"):
            logger.record(f"episode/{key}", row[key])
        logger.record("episode/epsilon", self.epsilon)
        logger.dump(step=episode)


class Timings:
    """Wall seconds spent in simulation, in acting (policy forward passes) and in learner updates."""

    def __init__(self, seconds: dict | None = None):
        self.seconds = {"simulation": 0.0, "acting": 0.0, "updates": 0.0, **(seconds or {})}

    @contextlib.contextmanager
    def __call__(self, name: str):
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - start


def run_episode(env, learners: list[RobotLearner], update_interval: int | None, timings: Timings,
                on_step=None) -> dict:
    """Runs one episode with every robot learning; returns ``env.task.stats()`` at its end.

    ``update_interval``: env steps between updates (None: only at the episode's end; a partial
    chunk left at the end is always used). ``on_step(step)`` is called after each env step.
    """
    with timings("simulation"):
        timestep = env.reset()
    observations = [flatten_observation(o) for o in timestep.observation]
    episode_start = True
    step = 0
    while True:
        with timings("acting"):
            actions = np.array([learner.act(obs, episode_start) for learner, obs in zip(learners, observations)])
        with timings("simulation"):
            timestep = env.step(actions)
        observations = [flatten_observation(o) for o in timestep.observation]
        for learner, reward in zip(learners, timestep.reward):
            learner.reward(reward)
        episode_start = False
        step += 1
        if timestep.last() or learners[0].pending() == update_interval:
            terminated = timestep.last() and timestep.discount == 0.0
            with timings("updates"):
                for learner, obs in zip(learners, observations):
                    learner.update(obs, terminated)
        if on_step is not None:
            on_step(step)
        if timestep.last():
            return env.task.stats()


def evaluation_episode(env, learners: list[RobotLearner]) -> dict:
    """Runs one episode with every robot acting on its policy and nothing learnt; returns ``env.task.stats()``."""
    timestep = env.reset()
    while not timestep.last():
        actions = [int(learner.model.predict(flatten_observation(obs), deterministic=False)[0])
                   for learner, obs in zip(learners, timestep.observation)]
        timestep = env.step(np.array(actions))
    return env.task.stats()


def create_learners(config: TrainConfig) -> list[RobotLearner]:
    """One fresh learner per robot, for the spaces of the env ``config`` describes."""
    env = config.make_env(seed=0)
    observation_space, action_space = flat_observation_space(env), robot_action_space(env)
    segments = encoders.flat_segments(env.observation_spec()[0])
    return [RobotLearner.create(observation_space, action_space, config.ppo, segments) for _ in range(config.robots)]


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
def _sigterm_as_interrupt():
    """SIGTERM raises KeyboardInterrupt (as Ctrl-C does) while training, in the main thread."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def load_checkpoint(run: RunDir, checkpoint: Path, n_robots: int) -> tuple[list[RobotLearner], dict]:
    """The learners and run state in ``checkpoint``; a ValueError says what is wrong with it."""
    problem = run.checkpoint_problem(checkpoint, n_robots)
    if problem is None:
        try:
            state = torch.load(checkpoint / "state.pt", weights_only=False)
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
            learners, state = load_checkpoint(run, checkpoint, config.robots)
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
    the finished episodes and the summary, then re-raises. Uses one torch thread (the networks
    are small; runs go in parallel processes instead).

    Returns:
      The summary written to ``summary.json`` (see ``swarm_clean.runs.summarize``), plus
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
        stored = run.load_config()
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
    for i, learner in enumerate(learners):
        learner.set_tensorboard(run.tensorboard_dir(i))
    metrics = run.open_metrics()
    bar = tqdm(total=config.episodes, initial=state["episodes_done"], unit="ep", disable=not progress,
               dynamic_ncols=True)
    started = time.perf_counter() - state["wall_time"]
    interrupted = False

    def show_step(step: int) -> None:
        if step % 200 == 0:
            bar.set_postfix_str(f"step {step}/{config.steps}")

    episode_end = None
    try:
        for episode in range(state["episodes_done"] + 1, config.episodes + 1):
            with timings("simulation"):
                room = {} if curriculum is None else {"arena": curriculum.arena(episode)}
                env = config.make_env(seed=config.episode_seed(episode), **room)
            for learner in learners:
                learner.epsilon = 0.0 if config.epsilon is None else config.epsilon.value(episode)
            stats = run_episode(env, learners, config.update_interval, timings,
                                on_step=show_step if config.steps >= 2000 else None)
            wall_time = time.perf_counter() - started
            rows = episode_rows(episode, stats, wall_time)
            metrics.write_episode(rows)
            for learner, row in zip(learners, rows):
                learner.log_episode(episode, row)
            state.update(episodes_done=episode, env_steps=state["env_steps"] + stats["steps"],
                         wall_time=wall_time, timings=timings.seconds)
            if curriculum is not None and curriculum.due(episode):
                with timings("evaluation"):
                    rate = curriculum.evaluate(
                        lambda arena: evaluation_episode(config.make_env(seed=0, arena=arena), learners))
                curriculum.record(episode, rate)
                state["curriculum"] = curriculum.state()
            checkpoint_due = episode % config.checkpoint_every == 0 or episode == config.episodes
            if checkpoint_due:
                _save_checkpoint(run, learners, state)
            episode_end = EpisodeEnd(learners, state, copy_weights=not checkpoint_due
                                     and config.update_interval is not None)
            bar.set_postfix(reward=f"{np.mean(stats['reward_per_robot']):.1f}",
                            tiles=sum(stats["cleaned_per_robot"]),
                            steps_s=f"{state['env_steps'] / max(wall_time, 1e-9):.0f}", refresh=False)
            bar.update(1)
    except KeyboardInterrupt:
        interrupted = True
        # The checkpoint holds the run as the last finished episode left it, never a part of the
        # episode in flight, so a resume replays that episode exactly as an uninterrupted run would.
        if episode_end is not None:
            episode_end.save(run, learners)
        raise
    finally:
        bar.close()
        metrics.close()
        for learner in learners:
            learner.close()
        summary = summarize(run.read_metrics(), config.robots, wall_time=state["wall_time"],
                            timings=timings.seconds)
        summary.update(name=config.name, interrupted=interrupted)
        run.write_summary(summary)
        plot_run(run, config.robots)
        if curriculum is not None:
            curriculum.write(run.path)
    summary["run_dir"] = str(run.path)
    return summary
