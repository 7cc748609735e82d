"""Trained PPO robots (from ``swarm-clean train``) as Policy-protocol controllers.

    from swarm_clean.learn.trained import load_run
    run = load_run("runs/reference_run1", deterministic=True)   # TrainedRun(config, policies, checkpoint)
    env = run.config.make_env(seed=123)                          # the arena and settings it trained on
    timestep = env.reset()
    for i, policy in enumerate(run.policies):
        policy.reset(i, EnvSpec.from_env(env))
    actions = [p.act(o) for p, o in zip(run.policies, timestep.observation)]

A ``PPOPolicy``'s only per-episode state is its sampling generator, seeded at ``reset`` from the
episode's seed and the robot id; robots that share one network get one instance each
(``for_robot``), so every episode replays exactly. Sampling,
it acts from the policy PPO optimised: with epsilon exploration on, that is the mixture
(1 - eps) * pi + eps * uniform at the epsilon of the run's last trained episode (see
swarm_clean.learn.mixture); ``deterministic`` takes pi's most likely action (the mixture's too).
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch
from stable_baselines3 import PPO

from swarm_clean.learn.config import TrainConfig
from swarm_clean.learn.legacy import old_module_names
from swarm_clean.policies.base import EnvSpec
from swarm_clean.runs.folder import RunDir
from swarm_clean.task.observations import flat_entries, flatten_observation


@contextlib.contextmanager
def one_thread():
    """Runs the block on one intra-op torch thread, then restores the caller's setting.

    A robot's forward pass is a few small matmuls: more threads only wait for each other, and on a
    busy 2-core machine that made one pass cost ~540 µs of CPU instead of ~20 (an evaluation 4x
    the CPU). Training sets one thread for the whole process; acting here leaves the caller's
    setting as it found it.
    """
    threads = torch.get_num_threads()
    if threads == 1:
        yield
        return
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


class PPOPolicy:
    """One trained robot: observation dict -> action (0 FORWARD, 1 TURN_LEFT, 2 TURN_RIGHT).

    ``deterministic`` takes the most likely action instead of sampling one; sampling is seeded
    per episode at ``reset`` (see there).
    """

    action_mode = "discrete"
    _generator: torch.Generator | None = None

    def __init__(self, model: PPO, *, observation: str, deterministic: bool = False, epsilon: float = 0.0):
        if not 0.0 <= epsilon <= 1.0:
            raise ValueError(f"PPOPolicy epsilon must lie in [0, 1], got {epsilon!r}")
        self.model = model
        self.observation = observation
        self.deterministic = deterministic
        self.model.policy.epsilon = float(epsilon)
        self.model.policy.set_training_mode(False)

    @property
    def epsilon(self) -> float:
        """The uniform share of the action distribution when sampling."""
        return self.model.policy.epsilon

    @classmethod
    def from_checkpoint(cls, path: str | Path, *, observation: str, deterministic: bool = False,
                        epsilon: float = 0.0) -> "PPOPolicy":
        """Loads one robot's SB3 zip; ``observation`` is the preset it was trained on ('local', 'portable' or 'paper')."""
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"PPO checkpoint {path} not found")
        with old_module_names():
            model = PPO.load(path, device="cpu")
        return cls(model, observation=observation, deterministic=deterministic, epsilon=epsilon)

    def for_robot(self) -> "PPOPolicy":
        """Another policy acting from the same trained network, with its own sampling generator."""
        return PPOPolicy(self.model, observation=self.observation, deterministic=self.deterministic,
                         epsilon=self.epsilon)

    def reset(self, robot_id: int, env_spec: EnvSpec) -> None:
        """Checks that the env gives the observation and actions this robot was trained on; seeds sampling.

        Sampling draws from a generator seeded by (``env_spec.seed``, ``robot_id``), so an episode
        replays exactly; with no seed it draws from torch's global generator.
        """
        self._generator = None
        if env_spec.seed is not None:
            seed = int(np.random.SeedSequence([int(env_spec.seed) % 2 ** 63, robot_id]).generate_state(1)[0])
            self._generator = torch.Generator().manual_seed(seed)
        if env_spec.action_mode != "discrete":
            raise ValueError(f"PPO robot {robot_id} was trained on discrete actions, the env uses "
                             f"action_mode={env_spec.action_mode!r}")
        if env_spec.observation != self.observation:
            raise ValueError(f"PPO robot {robot_id} was trained on observation={self.observation!r}, the env "
                             f"gives {env_spec.observation!r}; make the env with observation={self.observation!r}")
        size = sum(int(np.prod(shape)) for _, shape, _ in flat_entries(env_spec.observation_spec))
        # A centralised critic's vector holds the global state after the observation; the actor reads the observation.
        expected = getattr(self.model.policy, "actor_inputs", None) or self.model.observation_space.shape[0]
        if size != expected:
            raise ValueError(f"PPO robot {robot_id} expects {expected} observation values, the env gives {size} "
                             "(a different patch_radius?)")

    def act(self, observation: dict) -> int:
        """The robot's action for its observation dict."""
        policy = self.model.policy
        with torch.no_grad(), one_thread():
            features = torch.as_tensor(flatten_observation(observation)[None])
            probs = policy.get_distribution(features).distribution.probs[0]
        if self.deterministic:
            return int(torch.argmax(probs))
        return int(torch.multinomial(probs, 1, generator=self._generator))


class TrainedRun(NamedTuple):
    """A training run loaded for use: its config, one policy per robot, and the checkpoint used."""

    config: TrainConfig
    policies: list[PPOPolicy]
    checkpoint: Path


def load_run(run_dir: str | Path, *, deterministic: bool = False, checkpoint: str | Path | None = None) -> TrainedRun:
    """Loads every robot of the run in ``run_dir`` from its newest intact checkpoint (or ``checkpoint``, a folder).

    Each policy samples from the mixture it was trained as, at its last trained episode's epsilon.
    """
    run = RunDir(run_dir)
    config = TrainConfig.from_run(run)
    folder = Path(checkpoint) if checkpoint is not None else run.intact_checkpoint(config.robots)
    if folder is None:
        raise ValueError(f"{run.path} has no checkpoint yet; train it (swarm-clean train --out {run.path})")
    episodes_done = RunDir.checkpoint_episodes(folder)
    epsilon = 0.0 if config.epsilon is None else config.epsilon.value(episodes_done)
    policies = [PPOPolicy.from_checkpoint(run.robot_checkpoint(i, folder), observation=config.observation,
                                          deterministic=deterministic, epsilon=epsilon)
                for i in range(config.robots)]
    return TrainedRun(config, policies, folder)
