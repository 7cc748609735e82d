"""The policy PPO optimises: SB3's actor-critic acting from (1 - epsilon) * pi + epsilon * uniform.

Epsilon-greedy exploration (the reference's 0.9 -> 0.05) would make PPO off-policy: an action
taken at random has a different probability than the policy's, and PPO's ratio
pi_new / pi_old assumes pi_old produced the data. Here epsilon is part of the policy instead:
``MixturePolicy`` acts from (1 - eps) * softmax(logits) + eps / n_actions and uses the same
mixture in ``evaluate_actions``, so the stored log-probabilities are those of the behaviour
policy and the ratio stays exact. The mixture is the policy PPO optimises, so a trained robot
(swarm_clean.learn.trained.load_run) samples from it at its last episode's epsilon.
"""

from __future__ import annotations

import torch
from stable_baselines3.common.distributions import Distribution
from stable_baselines3.common.policies import ActorCriticPolicy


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

    def actor_layers(self) -> list[torch.nn.Linear]:
        """The actor's Linear layers after the features extractor, the action head last."""
        return _linear(self.mlp_extractor.policy_net) + [self.action_net]

    def critic_layers(self) -> list[torch.nn.Linear]:
        """The critic's Linear layers after the features extractor, the value head last."""
        return _linear(self.mlp_extractor.value_net) + [self.value_net]


def _linear(sequential: torch.nn.Module) -> list[torch.nn.Linear]:
    return [module for module in sequential if isinstance(module, torch.nn.Linear)]
