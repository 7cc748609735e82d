"""Imitation from a planner (PRIMAL's imitation episodes): the expert drives, the actors clone its actions.

In an imitation episode the expert (grassfire, boustrophedon, or with a battery their ``+return``
versions that also go home to charge, ``swarm_clean.policies``) drives
every robot from the same observations the learners see; ``expert_episode`` records each robot's
flat observations and the expert's actions. ``clone`` then trains an actor on them: cross-entropy
of pi's logits (not the epsilon mixture: exploration is not part of what is imitated) with the
policy's own optimiser, minibatches drawn from numpy's global generator (seeded by the run, as
SB3's). Only the actor's path (features extractor, actor layers, action head) gets gradients.
Each network keeps an ``ExpertMemory`` of the latest pairs it was shown and trains on all of it
after each imitation episode: cloning only the last short episode overfits it and forgets the rest.
``imitation_round`` is the trainer's round of imitation episodes, one per arena.
"""

from __future__ import annotations

import numpy as np
import torch
from stable_baselines3.common.policies import ActorCriticPolicy

from swarm_clean.core.memory import require_memory
from swarm_clean.learn.config import TrainConfig
from swarm_clean.learn.learner import RobotLearner, distinct
from swarm_clean.policies.base import EnvSpec
from swarm_clean.policies.baselines import BoustrophedonPolicy, GrassfirePolicy
from swarm_clean.policies.homing import BoustrophedonReturnPolicy, GrassfireReturnPolicy
from swarm_clean.task.observations import flatten_observation

# The +return experts need a battery (make_env(battery=...)): they clean, then dock on their base.
EXPERTS = {"grassfire": GrassfirePolicy, "boustrophedon": BoustrophedonPolicy,
           "grassfire+return": GrassfireReturnPolicy, "boustrophedon+return": BoustrophedonReturnPolicy}


def make_experts(name: str, n_robots: int) -> list:
    """One fresh expert controller per robot."""
    if name not in EXPERTS:
        raise ValueError(f"imitation.expert={name!r} is not one of {list(EXPERTS)}")
    return [EXPERTS[name]() for _ in range(n_robots)]


def expert_episode(env, experts: list) -> tuple[dict, list[np.ndarray], list[np.ndarray]]:
    """Plays one episode of ``env`` with ``experts`` driving.

    Returns:
      ``env.task.stats()`` at its end, and per robot its flat observations (steps, D) float32 and
      the expert's actions (steps,) int64, one pair per step it acted.
    """
    timestep = env.reset()
    spec = EnvSpec.from_env(env)
    for robot, expert in enumerate(experts):
        expert.reset(robot, spec)
    observations = [[] for _ in experts]
    actions = [[] for _ in experts]
    while not timestep.last():
        chosen = []
        for robot, (expert, observation) in enumerate(zip(experts, timestep.observation)):
            chosen.append(int(expert.act(observation)))
            observations[robot].append(flatten_observation(observation))
            actions[robot].append(chosen[-1])
        timestep = env.step(np.array(chosen, dtype=np.int64))
    return (env.task.stats(), [np.stack(o).astype(np.float32) for o in observations],
            [np.array(a, dtype=np.int64) for a in actions])


class ExpertMemory:
    """The latest ``capacity`` (observation, expert action) pairs one network has been shown, oldest dropped first."""

    def __init__(self, capacity: int, observations: np.ndarray | None = None, actions: np.ndarray | None = None):
        self.capacity = int(capacity)
        self.observations = observations
        self.actions = actions

    def __len__(self) -> int:
        return 0 if self.actions is None else len(self.actions)

    def add(self, observations: np.ndarray, actions: np.ndarray) -> None:
        """Appends pairs, keeping the newest ``capacity``."""
        if self.actions is not None:
            observations = np.concatenate([self.observations, observations])
            actions = np.concatenate([self.actions, actions])
        self.observations, self.actions = observations[-self.capacity:], actions[-self.capacity:]

    def state(self) -> dict:
        """Plain data for a checkpoint; ``ExpertMemory(**state)`` restores it."""
        return {"capacity": self.capacity, "observations": self.observations, "actions": self.actions}


def check_memory(config: TrainConfig, learners: list[RobotLearner]) -> None:
    """Refuses, in one line and before the run starts, an ``imitation.memory`` larger than the machine's free memory."""
    networks = len(distinct(learners))
    values = int(np.prod(learners[0].model.observation_space.shape))
    # A pair is float32 observation values and an int64 action; ``ExpertMemory.add`` holds the old and new arrays at once.
    need = 2 * networks * config.imitation.memory * (4 * values + 8)
    require_memory(f"imitation.memory={config.imitation.memory} pairs of {values} values for {networks} network(s)",
                   need, "lower imitation.memory")


def actor_logits(policy: ActorCriticPolicy, observations: torch.Tensor) -> torch.Tensor:
    """pi's action logits (B, n_actions) for flat observations (B, D), before any epsilon mixture."""
    features = policy.extract_features(observations, policy.pi_features_extractor)
    latent = policy.mlp_extractor.forward_actor(features)
    return policy.action_net(latent)


def agreement(policy: ActorCriticPolicy, observations: np.ndarray, actions: np.ndarray) -> float:
    """Share of ``observations`` on which pi's most likely action is the expert's ``actions``."""
    with torch.no_grad():
        chosen = actor_logits(policy, torch.as_tensor(observations)).argmax(dim=1).numpy()
    return float(np.mean(chosen == actions))


def clone(policy: ActorCriticPolicy, memory: ExpertMemory, observations: np.ndarray, actions: np.ndarray, *,
          epochs: int, batch_size: int, max_grad_norm: float) -> dict[str, float]:
    """Behaviour cloning of ``policy``'s actor: adds the new pairs to ``memory``, then trains on all of it.

    Returns ``expert_agreement`` (before the update, on the new pairs: states the actor has not
    been trained on yet) and ``imitation_loss`` (mean cross-entropy of the last epoch).
    """
    before = agreement(policy, observations, actions)
    memory.add(observations, actions)
    policy.set_training_mode(True)
    observations_t, actions_t = torch.as_tensor(memory.observations), torch.as_tensor(memory.actions)
    losses = []
    for _ in range(epochs):
        losses = []
        order = np.random.permutation(len(actions_t))
        for start in range(0, len(order), batch_size):
            batch = torch.as_tensor(order[start:start + batch_size])
            loss = torch.nn.functional.cross_entropy(actor_logits(policy, observations_t[batch]), actions_t[batch])
            policy.optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(policy.parameters(), max_grad_norm)
            policy.optimizer.step()
            losses.append(loss.item())
    policy.set_training_mode(False)
    return {"expert_agreement": before, "imitation_loss": float(np.mean(losses))}


def imitation_round(envs: list, learners: list[RobotLearner], memories: list[ExpertMemory],
                    config: TrainConfig) -> tuple[list[dict], list[dict[str, float]]]:
    """An imitation round: the expert drives an episode in each of ``envs``, then each network clones it.

    Each distinct learner (``memories`` in the same order) is trained on its robots' pairs from
    every env. Returns each env's ``task.stats()`` and, per robot, its network's ``clone`` figures.
    """
    settings = config.imitation
    pairs = [([], []) for _ in learners]
    round_stats = []
    for env in envs:
        stats, observations, actions = expert_episode(env, make_experts(settings.expert, config.robots))
        round_stats.append(stats)
        for robot in range(config.robots):
            pairs[robot][0].append(observations[robot])
            pairs[robot][1].append(actions[robot])
    results = {}
    for learner, memory in zip(distinct(learners), memories):
        robots = [robot for robot, owner in enumerate(learners) if owner is learner]
        observations = np.concatenate([o for robot in robots for o in pairs[robot][0]])
        actions = np.concatenate([a for robot in robots for a in pairs[robot][1]])
        results[id(learner)] = clone(learner.model.policy, memory, observations, actions, epochs=settings.epochs,
                                     batch_size=config.ppo.batch_size, max_grad_norm=config.ppo.max_grad_norm)
    return round_stats, [results[id(learner)] for learner in learners]
