"""Acting for the whole team at once: every robot's actor and critic in one batched forward pass per env step.

Each robot's network is a stable-baselines3 ``MixturePolicy`` (swarm_clean.learn.mixture), whose
per-call overhead would dominate a small network's forward pass. ``TeamActor`` mirrors every
robot's actor and critic as numpy arrays after each update and stacks them, so one batched
matmul chain per layer gives all robots' (and all arenas') action distributions and values at
once. The distribution is the policy's own: (1 - epsilon) * softmax(logits) + epsilon / n_actions.
Actions are drawn by inverse CDF from numpy's global generator (seeded by the run, saved in its
checkpoints; a worker arena sets it to its own, ``swarm_clean.learn.rollout``).
"""

from __future__ import annotations

import numpy as np
import torch
from stable_baselines3.common.torch_layers import FlattenExtractor


class TeamActor:
    """All robots' actors and critics as stacked numpy weights: one batched forward pass per env step.

    ``policies``: the robots' SB3 MixturePolicy objects (same architecture, ReLU hidden layers,
    actor and critic of the same depth; their widths may differ, e.g. a 2 x 256 critic beside a
    2 x 128 actor). Actor and critic run side by side as one network as wide as both (first
    layers concatenated, deeper layers block-diagonal, one head giving the logits and the value),
    so a forward pass is one matmul per layer for every robot and arena.
    Call ``sync(robot)`` after that robot's parameters change (an update or a load).

    Policies with their own features extractor (``ppo.policy`` other than ``mlp``) are run with
    torch instead, one call per distinct policy for all its robots and arenas (robots that share a
    network, ``sharing: shared``, are batched together); sampling is the same numpy draw either way.
    """

    def __init__(self, policies: list):
        self.policies = policies
        self._torch = any(not isinstance(p.features_extractor, FlattenExtractor) for p in policies)
        if self._torch:
            self.n_actions = policies[0].action_net.out_features
            return
        for i, policy in enumerate(policies):
            if policy.activation_fn is not torch.nn.ReLU:
                raise ValueError(f"TeamActor needs ReLU hidden layers; robot {i} uses {policy.activation_fn.__name__}")
            widths = [[layer.out_features for layer in layers[:-1]]
                      for layers in (policy.actor_layers(), policy.critic_layers())]
            if len(widths[0]) != len(widths[1]):
                raise ValueError(f"TeamActor needs actor and critic of the same depth; robot {i} has {widths}")
        shapes = {tuple(tuple(p.shape) for p in policy.parameters()) for policy in policies}
        if len(shapes) != 1:
            raise ValueError("TeamActor needs every robot's network to have the same shape")
        n = len(policies)
        pairs = self._pairs(policies[0])
        # The first layer reads one input for both (a centralised critic reads more of it: the actor's
        # rows past its own inputs stay 0); deeper layers are block-diagonal.
        rows = [max(pi.in_features, vf.in_features) if k == 0 else pi.in_features + vf.in_features
                for k, (pi, vf) in enumerate(pairs)]
        self._layers = [(np.zeros((n, rows[k], pi.out_features + vf.out_features), dtype=np.float32),
                         np.zeros((n, 1, pi.out_features + vf.out_features), dtype=np.float32))
                        for k, (pi, vf) in enumerate(pairs)]
        self.n_actions = pairs[-1][0].out_features
        for robot in range(n):
            self.sync(robot)

    @staticmethod
    def _pairs(policy) -> list[tuple[torch.nn.Linear, torch.nn.Linear]]:
        """(actor layer, critic layer) for each depth, the heads last."""
        return list(zip(policy.actor_layers(), policy.critic_layers()))

    def sync(self, robot: int) -> None:
        """Copies robot ``robot``'s current actor and critic weights into the stacked arrays."""
        if self._torch:  # the torch path reads the live parameters
            return
        with torch.no_grad():
            for k, ((pi, vf), (weight, bias)) in enumerate(zip(self._pairs(self.policies[robot]), self._layers)):
                split = pi.out_features
                rows = 0 if k == 0 else pi.in_features  # the critic's input: the second half, past the first layer
                weight[robot, :pi.in_features, :split] = pi.weight.numpy().T
                weight[robot, rows:rows + vf.in_features, split:] = vf.weight.numpy().T
                bias[robot, 0, :split] = pi.bias.numpy()
                bias[robot, 0, split:] = vf.bias.numpy()

    def _forward(self, observations: np.ndarray) -> np.ndarray:
        """Logits and value side by side, (robots, arenas, n_actions + 1)."""
        if self._torch:
            return self._forward_torch(observations)
        x = observations
        for weight, bias in self._layers[:-1]:
            x = np.maximum(np.matmul(x, weight) + bias, 0.0)
        weight, bias = self._layers[-1]
        return np.matmul(x, weight) + bias

    def _forward_torch(self, observations: np.ndarray) -> np.ndarray:
        """One torch call per distinct policy: robots that share one (``sharing: shared``) go together."""
        robots, arenas = observations.shape[:2]
        out = [None] * robots
        groups: dict[int, list[int]] = {}
        for robot, policy in enumerate(self.policies):
            groups.setdefault(id(policy), []).append(robot)
        with torch.no_grad():
            for group in groups.values():
                policy = self.policies[group[0]]
                batch = torch.as_tensor(observations[group].reshape(len(group) * arenas, -1), dtype=torch.float32)
                features = policy.extract_features(batch)
                if isinstance(features, tuple):  # separate actor and critic extractors
                    latent_pi = policy.mlp_extractor.forward_actor(features[0])
                    latent_vf = policy.mlp_extractor.forward_critic(features[1])
                else:
                    latent_pi, latent_vf = policy.mlp_extractor(features)
                both = torch.cat([policy.action_net(latent_pi), policy.value_net(latent_vf)], dim=-1).numpy()
                for robot, robot_out in zip(group, both.reshape(len(group), arenas, -1)):
                    out[robot] = robot_out
        return np.stack(out)

    def _probabilities(self, logits: np.ndarray) -> np.ndarray:
        logits = logits - logits.max(axis=-1, keepdims=True)
        probs = np.exp(logits)
        probs /= probs.sum(axis=-1, keepdims=True)
        epsilon = np.array([p.epsilon for p in self.policies], dtype=np.float32)[:, None, None]
        return (1.0 - epsilon) * probs + epsilon / self.n_actions

    def probabilities(self, observations: np.ndarray) -> np.ndarray:
        """Action probabilities (robots, arenas, n_actions) for observations (robots, arenas, obs), epsilon mixture included."""
        return self._probabilities(self._forward(observations)[..., :self.n_actions])

    def values(self, observations: np.ndarray) -> np.ndarray:
        """The critics' values (robots, arenas) of observations (robots, arenas, obs)."""
        return self._forward(observations)[..., self.n_actions]

    def act(self, observations: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sampled actions, values and log-probabilities, each (robots, arenas), for observations (robots, arenas, obs)."""
        out = self._forward(observations)
        probs = self._probabilities(out[..., :self.n_actions])
        cdf = np.cumsum(probs, axis=-1)
        draws = np.random.random_sample(probs.shape[:-1]).astype(np.float32)
        actions = np.minimum((draws[..., None] >= cdf).sum(axis=-1), self.n_actions - 1)
        log_probs = np.log(np.take_along_axis(probs, actions[..., None], axis=-1)[..., 0])
        return actions, out[..., self.n_actions], log_probs
