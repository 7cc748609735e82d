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
from stable_baselines3.common.torch_layers import MlpExtractor


class SplitMlpExtractor(MlpExtractor):
    """SB3's MlpExtractor whose actor reads only the first ``actor_inputs`` features and whose critic reads
    them all: a centralised critic (the observation, then the global state) beside a decentralised actor."""

    def __init__(self, feature_dim: int, actor_inputs: int, net_arch, activation_fn, device="auto"):
        super().__init__(feature_dim, net_arch, activation_fn, device)
        self.actor_inputs = int(actor_inputs)
        self.policy_net = MlpExtractor(self.actor_inputs, net_arch, activation_fn, device).policy_net

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.forward_actor(features), self.forward_critic(features)

    def forward_actor(self, features: torch.Tensor) -> torch.Tensor:
        return self.policy_net(features[..., :self.actor_inputs])


class MixturePolicy(ActorCriticPolicy):
    """SB3's actor-critic (extractor: swarm_clean.learn.networks); actions from (1 - epsilon) * pi + epsilon * uniform.

    ``actor_inputs`` (``ppo.critic: central``): the actor reads the first ``actor_inputs`` entries of the
    vector (the robot's observation) and the critic all of it (``SplitMlpExtractor``); None: both read all.
    """

    epsilon: float = 0.0

    def __init__(self, *args, actor_inputs: int | None = None, **kwargs):
        object.__setattr__(self, "actor_inputs", actor_inputs)  # read by _build_mlp_extractor, inside __init__
        super().__init__(*args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        if self.actor_inputs is None:
            return super()._build_mlp_extractor()
        self.mlp_extractor = SplitMlpExtractor(self.features_dim, self.actor_inputs, self.net_arch,
                                               self.activation_fn, self.device)

    def _get_constructor_parameters(self) -> dict:
        return dict(super()._get_constructor_parameters(), actor_inputs=self.actor_inputs)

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
