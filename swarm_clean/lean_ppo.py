"""Lean PPO: SB3's acting and ``PPO.train()`` maths on the SB3 policy's own parameters, without its per-call overhead.

Each robot's network is a stable-baselines3 ``MixturePolicy`` (swarm_clean.ippo) with its Adam
optimiser, so save/load stay SB3's. What is lean here:

* **acting** (``TeamActor``): every robot's actor and critic are mirrored as numpy arrays after
  each update and stacked, so one batched matmul chain per layer gives all robots' (and all
  arenas') action distributions and values at once. The distribution is the policy's own:
  (1 - epsilon) * softmax(logits) + epsilon / n_actions. Actions are drawn by inverse CDF from
  numpy's global generator (seeded by the run, saved in its checkpoints).
* **updating** (``update``): a minibatch loop as in CleanRL's ppo.py, line for line the maths of
  SB3 2.x's ``PPO.train()``: GAE(lambda) returns, per-minibatch advantage normalisation, the
  clipped surrogate, the value loss (MSE to the returns, no value clipping), the entropy bonus,
  gradient-norm clipping, ``n_epochs`` passes in ``np.random.permutation`` order, early stop on
  ``target_kl``. It skips SB3's RolloutBuffer and its torch.distributions objects.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.common.utils import explained_variance


def gae(rewards: np.ndarray, values: np.ndarray, episode_starts: np.ndarray, last_value: float,
        terminated: bool, gamma: float, gae_lambda: float) -> tuple[np.ndarray, np.ndarray]:
    """GAE(lambda) advantages and TD(lambda) returns of one arena's transitions (float32, as SB3's buffer).

    ``last_value`` is the critic's value of the observation after the last transition; it is
    ignored when ``terminated`` (a true terminal state).
    """
    n = len(rewards)
    advantages = np.zeros(n, dtype=np.float32)
    last_gae_lam = np.float32(0.0)
    for step in reversed(range(n)):
        if step == n - 1:
            next_non_terminal = np.float32(1.0 - float(terminated))
            next_value = np.float32(last_value)
        else:
            next_non_terminal = np.float32(1.0) - episode_starts[step + 1]
            next_value = values[step + 1]
        delta = rewards[step] + gamma * next_value * next_non_terminal - values[step]
        last_gae_lam = delta + gamma * gae_lambda * next_non_terminal * last_gae_lam
        advantages[step] = last_gae_lam
    return advantages, advantages + values


class Batch(NamedTuple):
    """One learner's transitions for an update: observations (N, obs) and (N,) actions, old values, old log-probs, advantages, returns."""

    observations: torch.Tensor
    actions: torch.Tensor
    old_values: torch.Tensor
    old_log_probs: torch.Tensor
    advantages: torch.Tensor
    returns: torch.Tensor

    @classmethod
    def from_arrays(cls, observations, actions, old_values, old_log_probs, advantages, returns) -> "Batch":
        """A batch from numpy arrays (float32; actions as int64)."""
        def f32(a):
            return torch.as_tensor(np.asarray(a, dtype=np.float32))

        return cls(f32(observations), torch.as_tensor(np.asarray(actions, dtype=np.int64)), f32(old_values),
                   f32(old_log_probs), f32(advantages), f32(returns))


def evaluate_actions(policy, observations: torch.Tensor, actions: torch.Tensor):
    """Values (N,), log-probabilities (N,) of ``actions`` and entropies (N,) under ``policy``'s (mixed) distribution.

    The maths of SB3's ``evaluate_actions`` with a Categorical over the mixture, without building
    a torch.distributions object.
    """
    features = policy.extract_features(observations)
    latent_pi, latent_vf = policy.mlp_extractor(features)
    logits = policy.action_net(latent_pi)
    if policy.epsilon > 0.0:
        logits = torch.log((1.0 - policy.epsilon) * torch.softmax(logits, dim=-1) + policy.epsilon / logits.shape[-1])
    log_probs_all = logits - logits.logsumexp(dim=-1, keepdim=True)
    log_prob = log_probs_all.gather(-1, actions[:, None])[:, 0]
    log_probs_clamped = torch.clamp(log_probs_all, min=torch.finfo(log_probs_all.dtype).min)
    entropy = -(log_probs_clamped * log_probs_all.exp()).sum(-1)
    return policy.value_net(latent_vf).flatten(), log_prob, entropy


def update(model: PPO, batch: Batch) -> None:
    """One PPO update of ``model``'s policy on ``batch``: SB3's ``PPO.train()``, step for step.

    Records SB3's ``train/*`` figures in ``model.logger`` and counts ``model._n_updates`` as SB3 does.
    """
    policy = model.policy
    if model.clip_range_vf is not None:
        raise ValueError("lean_ppo.update does not clip the value function; create the PPO with clip_range_vf=None")
    # SB3 switches to train mode here; an MLP without dropout or batch norm computes the same in
    # either mode, and the switch costs a tenth of a one-transition update, so the policy stays in eval mode.
    model._update_learning_rate(policy.optimizer)
    for group in policy.optimizer.param_groups:
        # Adam's fused step: the same maths in one kernel for all parameters (a third of the cost).
        group["foreach"], group["fused"] = False, True
    clip_range = model.clip_range(model._current_progress_remaining)
    n = len(batch.actions)
    entropy_losses, pg_losses, value_losses, clip_fractions = [], [], [], []
    continue_training = True
    for epoch in range(model.n_epochs):
        approx_kl_divs = []
        indices = np.random.permutation(n)
        for start in range(0, n, model.batch_size):
            mb = torch.as_tensor(indices[start:start + model.batch_size])
            values, log_prob, entropy = evaluate_actions(policy, batch.observations[mb], batch.actions[mb])
            advantages = batch.advantages[mb]
            if model.normalize_advantage and len(advantages) > 1:
                advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)

            log_ratio = log_prob - batch.old_log_probs[mb]
            ratio = torch.exp(log_ratio)
            policy_loss_1 = advantages * ratio
            policy_loss_2 = advantages * torch.clamp(ratio, 1 - clip_range, 1 + clip_range)
            policy_loss = -torch.min(policy_loss_1, policy_loss_2).mean()
            value_loss = torch.nn.functional.mse_loss(batch.returns[mb], values)
            entropy_loss = -torch.mean(entropy)
            loss = policy_loss + model.ent_coef * entropy_loss + model.vf_coef * value_loss

            with torch.no_grad():
                approx_kl_div = torch.mean((ratio - 1) - log_ratio).item()
                clip_fractions.append(torch.mean((torch.abs(ratio - 1) > clip_range).float()).item())
            pg_losses.append(policy_loss.item())
            value_losses.append(value_loss.item())
            entropy_losses.append(entropy_loss.item())
            approx_kl_divs.append(approx_kl_div)
            if model.target_kl is not None and approx_kl_div > 1.5 * model.target_kl:
                continue_training = False
                break

            policy.optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(policy.parameters(), model.max_grad_norm)
            policy.optimizer.step()
        model._n_updates += 1
        if not continue_training:
            break

    logger = model.logger
    logger.record("train/entropy_loss", np.mean(entropy_losses))
    logger.record("train/policy_gradient_loss", np.mean(pg_losses))
    logger.record("train/value_loss", np.mean(value_losses))
    logger.record("train/approx_kl", np.mean(approx_kl_divs))
    logger.record("train/clip_fraction", np.mean(clip_fractions))
    logger.record("train/loss", loss.item())
    logger.record("train/explained_variance",
                  explained_variance(batch.old_values.numpy(), batch.returns.numpy()))
    logger.record("train/n_updates", model._n_updates, exclude="tensorboard")
    logger.record("train/clip_range", clip_range)


def _layers(sequential: torch.nn.Module) -> list[torch.nn.Linear]:
    return [m for m in sequential if isinstance(m, torch.nn.Linear)]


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
            widths = [[layer.out_features for layer in _layers(net)]
                      for net in (policy.mlp_extractor.policy_net, policy.mlp_extractor.value_net)]
            if len(widths[0]) != len(widths[1]):
                raise ValueError(f"TeamActor needs actor and critic of the same depth; robot {i} has {widths}")
        shapes = {tuple(tuple(p.shape) for p in policy.parameters()) for policy in policies}
        if len(shapes) != 1:
            raise ValueError("TeamActor needs every robot's network to have the same shape")
        self.policies = policies
        n = len(policies)
        pairs = self._pairs(policies[0])
        self._layers = [(np.zeros((n, pi.in_features + (0 if k == 0 else vf.in_features),
                                   pi.out_features + vf.out_features), dtype=np.float32),
                         np.zeros((n, 1, pi.out_features + vf.out_features), dtype=np.float32))
                        for k, (pi, vf) in enumerate(pairs)]
        self.n_actions = pairs[-1][0].out_features
        for robot in range(n):
            self.sync(robot)

    @staticmethod
    def _pairs(policy) -> list[tuple[torch.nn.Linear, torch.nn.Linear]]:
        """(actor layer, critic layer) for each depth, the heads last."""
        actor = _layers(policy.mlp_extractor.policy_net) + [policy.action_net]
        critic = _layers(policy.mlp_extractor.value_net) + [policy.value_net]
        return list(zip(actor, critic))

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
