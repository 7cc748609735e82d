"""One robot's learner (or the team's, shared): an SB3 PPO model plus the transitions gathered since its last update.

Each robot has its own actor, critic and optimiser and learns from its own observations and its
own reward; nothing is shared unless ``sharing: shared`` gives every robot one learner. The
model is stable-baselines3's ``PPO`` on a ``MixturePolicy``, so save/load stay SB3's; acting
(``swarm_clean.learn.acting``) and updating (``swarm_clean.learn.update``) skip its per-call
overhead.
"""

from __future__ import annotations

import io
import warnings
from pathlib import Path
from typing import NamedTuple

import gymnasium
import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.logger import Logger, make_output_format

from swarm_clean.learn import networks
from swarm_clean.learn.config import PPOConfig, TrainConfig
from swarm_clean.learn.legacy import old_module_names
from swarm_clean.learn.loss import Batch
from swarm_clean.learn.mixture import MixturePolicy
from swarm_clean.learn.update import gae, ppo_update
from swarm_clean.task.observations import flat_entries, flat_observation_space, robot_action_space, state_space


class SpacesEnv(gymnasium.Env):
    """Holds one robot's spaces: SB3's PPO needs an env to be built, never to run (step/reset are not defined)."""

    def __init__(self, observation_space: gymnasium.Space, action_space: gymnasium.Space):
        self.observation_space = observation_space
        self.action_space = action_space


def _silent_logger() -> Logger:
    return Logger(folder=None, output_formats=[])


class ReturnScaler:
    """``ppo.normalize_reward``: a learner's rewards divided by the running std of the discounted return.

    Stable-Baselines3's ``VecNormalize(norm_reward=True)`` maths (``RunningMeanStd`` of the return
    ``R = gamma * R + r``, reset where an episode starts; rewards / sqrt(var + 1e-8), clipped to
    [-10, 10]) applied when an update gathers its transitions: each trajectory's returns run on from
    the last update, and the statistics take in all of the update's returns at once, then scale them.
    It lives on the SB3 model (``model.reward_scaler``), so a checkpoint saves and loads it; the
    metrics keep the env's own rewards.
    """

    def __init__(self, gamma: float, epsilon: float = 1e-8, clip: float = 10.0):
        from stable_baselines3.common.running_mean_std import RunningMeanStd

        self.rms = RunningMeanStd(shape=())
        self.gamma, self.epsilon, self.clip = float(gamma), float(epsilon), float(clip)
        self.returns: dict[int, float] = {}

    def returns_of(self, trajectory: int, rewards: np.ndarray, episode_starts: np.ndarray) -> np.ndarray:
        """The running discounted returns along one trajectory's new rewards (kept for its next ones)."""
        running = self.returns.get(trajectory, 0.0)
        out = np.empty(len(rewards))
        for k, (reward, start) in enumerate(zip(rewards.tolist(), episode_starts.tolist())):
            running = (0.0 if start else running) * self.gamma + reward
            out[k] = running
        self.returns[trajectory] = running
        return out

    def scale(self, rewards: list[np.ndarray], returns: list[np.ndarray]) -> list[np.ndarray]:
        """Updates the statistics with every return, then scales every trajectory's rewards."""
        self.rms.update(np.concatenate(returns))
        std = np.sqrt(self.rms.var + self.epsilon)
        return [np.clip(r / std, -self.clip, self.clip).astype(np.float32) for r in rewards]


class _Transitions:
    """One trajectory's transitions since its learner's last update."""

    def __init__(self):
        self.observations, self.actions, self.rewards = [], [], []
        self.episode_starts, self.values, self.log_probs = [], [], []


class _Held(NamedTuple):
    """A trajectory ``RobotLearner.hold`` closed: its transitions and the bootstrap it was closed with."""

    trajectory: int
    transitions: _Transitions
    last_value: float
    terminated: bool


class RobotLearner:
    """One robot's PPO (or the team's, shared): an SB3 model plus the transitions gathered since its last update.

    Transitions are kept per trajectory: one robot's in one arena, numbered robot * n_arenas +
    arena by ``swarm_clean.learn.loop`` (an independent learner holds its own robot's, a shared
    one every robot's).

    Acting is done for the whole team by ``acting.TeamActor``; the learner stores what it
    produced (``store``, ``reward``, ``store_segment``) and updates with ``update.ppo_update``,
    SB3's ``PPO.train()`` maths on the model's own parameters and optimiser.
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
               ppo: PPOConfig, layout=None, actor_inputs: int | None = None) -> "RobotLearner":
        """A fresh learner (weights drawn from torch's global generator).

        ``layout``: the observation layout (``swarm_clean.task.observations.flat_entries`` of the env's spec), which
        every ``ppo.policy`` but "mlp" splits the flat observation with. ``actor_inputs``: a centralised
        critic's learner, whose ``observation_space`` is the observation then the global state.
        """
        policy_kwargs = networks.policy_kwargs(ppo, layout, actor_inputs)
        with warnings.catch_warnings():
            # n_steps only sizes SB3's own buffer, which is never used.
            warnings.filterwarnings("ignore", message=".*mini-batch size.*")
            model = PPO(MixturePolicy, SpacesEnv(observation_space, action_space), n_steps=ppo.batch_size,
                        learning_rate=ppo.learning_rate, gamma=ppo.gamma, clip_range=ppo.clip_range,
                        ent_coef=ppo.ent_coef, n_epochs=ppo.n_epochs, batch_size=ppo.batch_size,
                        gae_lambda=ppo.gae_lambda, vf_coef=ppo.vf_coef, max_grad_norm=ppo.max_grad_norm,
                        normalize_advantage=ppo.normalize_advantage, target_kl=ppo.target_kl,
                        policy_kwargs=policy_kwargs, device="cpu", verbose=0)
        if ppo.normalize_reward:
            model.reward_scaler = ReturnScaler(ppo.gamma)  # saved and loaded with the model's other attributes
        if ppo.update_gemm != "torch":
            model.update_gemm = ppo.update_gemm  # saved too: a resumed run updates as it did
        return cls(model)

    @classmethod
    def load(cls, path: str | Path) -> "RobotLearner":
        """A learner from an SB3 zip written by ``save`` (weights, optimiser state, held transitions)."""
        with old_module_names():
            model = PPO.load(path, device="cpu")
        held = model.__dict__.pop("held_transitions", None)
        learner = cls(model)
        learner._held = _unpack(held) if held is not None else []
        return learner

    def save(self, path: str | Path, held: bool = True) -> None:
        """Writes the SB3 zip (policy, critic, optimiser, and the transitions ``hold`` keeps for the next update).

        ``held=False`` leaves those out: a shared learner's copies for robots 1.. (only robot 0's is loaded).
        """
        if held and self._held:  # an attribute of the model only while it is saved: SB3 pickles it with the others
            self.model.held_transitions = _pack(self._held)
        try:
            self.model.save(path)
        finally:
            self.model.__dict__.pop("held_transitions", None)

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
        self._trajectories: dict[int, _Transitions] = {}
        self._held: list[_Held] = []  # closed trajectories kept for the next update (``hold``)

    def store(self, trajectory: int, observation: np.ndarray, action: int, value: float, log_prob: float,
              episode_start: bool) -> None:
        """Stores the start of a transition in ``trajectory``: what the robot saw, did, and its critic and policy said.

        ``reward`` completes it.
        """
        transitions = self._trajectory(trajectory)
        transitions.observations.append(observation)
        transitions.actions.append(action)
        transitions.values.append(value)
        transitions.log_probs.append(log_prob)
        transitions.episode_starts.append(episode_start)

    def reward(self, trajectory: int, reward: float) -> None:
        """Completes the last transition in ``trajectory`` with the reward it earned."""
        self._trajectories[trajectory].rewards.append(float(reward))

    def store_segment(self, trajectory: int, observations: np.ndarray, actions: np.ndarray, values: np.ndarray,
                      log_probs: np.ndarray, rewards: np.ndarray, episode_start: bool) -> None:
        """Stores T complete transitions in ``trajectory`` at once (``store`` then ``reward`` for each; arrays over T).

        ``episode_start``: the first of them opens an episode.
        """
        transitions = self._trajectory(trajectory)
        transitions.observations.extend(observations)
        transitions.actions.extend(int(action) for action in actions)
        transitions.values.extend(values.tolist())
        transitions.log_probs.extend(log_probs.tolist())
        transitions.rewards.extend(float(reward) for reward in rewards)
        transitions.episode_starts.extend([bool(episode_start)] + [False] * (len(actions) - 1))

    def _trajectory(self, trajectory: int) -> _Transitions:
        """The transitions of ``trajectory``, opened at its first one."""
        transitions = self._trajectories.get(trajectory)
        if transitions is None:
            transitions = self._trajectories[trajectory] = _Transitions()
        return transitions

    def pending(self) -> int:
        """Transitions gathered since the last update, all trajectories together (held ones included)."""
        return (sum(len(t.rewards) for t in self._trajectories.values())
                + sum(len(held.transitions.rewards) for held in self._held))

    def hold(self, last_values, terminated) -> None:
        """Closes the gathered trajectories without updating: the next update takes them in first.

        Each is kept with its bootstrap as ``batch`` would have used it now (``last_values[k]``,
        ``terminated[k]``), so its advantages are those of an update at this moment; only the
        update waits (``TrainConfig.update_min``). Held transitions are saved with the learner.
        """
        self._held += [_Held(k, t, float(last_values[k]), bool(terminated[k]))
                       for k, t in sorted(self._trajectories.items())]
        self._trajectories = {}

    def batch(self, last_values, terminated) -> Batch:
        """The gathered transitions with GAE advantages and returns, trajectory after trajectory (SB3's n_envs order).

        Trajectory ``k``'s last transition bootstraps from ``last_values[k]``, the critic's value of the
        observation after it, unless ``terminated[k]`` (the floor is clean): truncated episodes
        and chunk ends are not terminal.
        """
        model = self.model
        observations, actions, values, log_probs, advantages, returns = [], [], [], [], [], []
        # The held trajectories first (each with the bootstrap it was closed with), then today's by number.
        trajectories = [(held.trajectory, held.transitions) for held in self._held]
        bootstraps = [(held.last_value, held.terminated) for held in self._held]
        trajectories += sorted(self._trajectories.items())
        bootstraps += [(last_values[k], bool(terminated[k])) for k in sorted(self._trajectories)]
        rewards = [np.array(t.rewards, dtype=np.float32) for _, t in trajectories]
        scaler = getattr(model, "reward_scaler", None)
        if scaler is not None:
            rewards = scaler.scale(rewards, [scaler.returns_of(k, r, np.array(t.episode_starts))
                                             for (k, t), r in zip(trajectories, rewards)])
        for (_, t), trajectory_rewards, (last_value, ended) in zip(trajectories, rewards, bootstraps):
            trajectory_advantages, trajectory_returns = gae(
                trajectory_rewards, np.array(t.values, dtype=np.float32),
                np.array(t.episode_starts, dtype=np.float32), last_value, ended, model.gamma, model.gae_lambda)
            observations += t.observations
            actions += t.actions
            values += t.values
            log_probs += t.log_probs
            advantages.append(trajectory_advantages)
            returns.append(trajectory_returns)
        return Batch.from_arrays(np.stack(observations), actions, values, log_probs, np.concatenate(advantages),
                                 np.concatenate(returns))

    def update(self, last_values, terminated, permutations: list | None = None) -> None:
        """One PPO update (n_epochs of clipped-surrogate minibatch steps) on the gathered transitions; see ``batch``.

        ``permutations``: the epochs' minibatch orders, drawn beforehand (``update.draw_permutations``).
        """
        if not self.pending():
            return
        batch = self.batch(last_values, terminated)
        self.model.num_timesteps += len(batch.actions)
        options = {} if permutations is None else {"permutations": permutations}
        if getattr(self.model, "update_gemm", "torch") != "torch":  # the default is left out, as SB3's own call does
            options["gemm"] = self.model.update_gemm
        ppo_update(self.model, batch, **options)
        self._clear()

    def log_episode(self, episode: int, row: dict) -> None:
        """Writes an episode's figures (and the last update's) to this learner's logger."""
        logger = self.model.logger
        for key in ("total_reward", "tiles_cleaned", "collisions", "steps"):
            logger.record(f"episode/{key}", row[key])
        logger.record("episode/epsilon", self.epsilon)
        logger.dump(step=episode)


_HELD_LISTS = ("actions", "values", "log_probs", "rewards", "episode_starts")


def _pack(held: list[_Held]) -> bytes:
    """Held trajectories as one compressed npz: their transitions end to end, split by length on loading."""
    buffer = io.BytesIO()
    np.savez_compressed(buffer, lengths=[len(h.transitions.rewards) for h in held],
                        trajectory=[h.trajectory for h in held], last_value=[h.last_value for h in held],
                        terminated=[h.terminated for h in held],
                        observations=np.concatenate([np.stack(h.transitions.observations) for h in held]),
                        **{name: np.concatenate([getattr(h.transitions, name) for h in held]) for name in _HELD_LISTS})
    return buffer.getvalue()


def _unpack(data: bytes) -> list[_Held]:
    with np.load(io.BytesIO(data)) as stored:
        ends = np.cumsum(stored["lengths"])[:-1]
        observations = np.split(stored["observations"], ends)
        lists = {name: np.split(stored[name], ends) for name in _HELD_LISTS}
        held = []
        for k, (trajectory, value, terminated) in enumerate(zip(stored["trajectory"], stored["last_value"],
                                                                stored["terminated"])):
            t = _Transitions()
            t.observations = list(observations[k])
            for name in _HELD_LISTS:
                setattr(t, name, lists[name][k].tolist())
            held.append(_Held(int(trajectory), t, float(value), bool(terminated)))
        return held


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
    actor_inputs = None
    if config.ppo.critic == "central":  # the vector: the robot's observation, then its arena's global state
        actor_inputs, state = observation_space.shape[0], state_space(env)
        observation_space = gymnasium.spaces.Box(np.concatenate([observation_space.low, state.low]),
                                                 np.concatenate([observation_space.high, state.high]),
                                                 dtype=np.float32)
    if config.sharing == "shared":
        return [RobotLearner.create(observation_space, action_space, config.ppo, layout, actor_inputs)] * config.robots
    return [RobotLearner.create(observation_space, action_space, config.ppo, layout, actor_inputs)
            for _ in range(config.robots)]
