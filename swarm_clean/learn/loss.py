"""PPO's minibatch loss as SB3 2.x's ``PPO.train()`` computes it, and its gradients by autograd.

The loss is the clipped surrogate, the value loss (MSE to the returns, no value clipping) and the
entropy bonus, on the epsilon mixture (``swarm_clean.learn.mixture``) the robots act from.
``autograd_gradients`` takes the public path SB3 itself takes, for every policy; the plain MLP
policy's gradients can also be written by hand (``swarm_clean.learn.fast_update``), the same
numbers without building a graph. Both give the minibatch's ``Figures``, what SB3 logs of it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch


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


class Coefficients(NamedTuple):
    """The loss's constants for one update: PPO's clip range and SB3's entropy and value coefficients."""

    clip_range: float
    ent_coef: float
    vf_coef: float


class Figures(NamedTuple):
    """What SB3 logs of one minibatch, kept as tensors until the update ends: the clipped surrogate's
    terms, the values and returns, the entropy's terms (N, n_actions), the ratios and log-ratios."""

    surrogate: torch.Tensor
    values: torch.Tensor
    returns: torch.Tensor
    entropy_terms: torch.Tensor
    ratio: torch.Tensor
    log_ratio: torch.Tensor

    def approx_kl(self) -> torch.Tensor:
        """SB3's approximate KL divergence of the minibatch (its early stop on ``target_kl``)."""
        return torch.mean((self.ratio - 1) - self.log_ratio)


def autograd_gradients(policy, params: list[torch.Tensor], batch: Batch, coefficients: Coefficients):
    """SB3's minibatch loss by autograd (advantages already normalised): the gradients (in ``params``' order)
    and the minibatch's ``Figures``."""
    # The ops in SB3's order (the value head last): autograd sums gradients in the order it made them.
    features = policy.extract_features(batch.observations)
    latent_pi, latent_vf = policy.mlp_extractor(features)
    logits = policy.action_net(latent_pi)
    if policy.epsilon > 0.0:
        logits = torch.log((1.0 - policy.epsilon) * torch.softmax(logits, dim=-1) + policy.epsilon / logits.shape[-1])
    log_probs_all = logits - logits.logsumexp(dim=-1, keepdim=True)
    log_prob = log_probs_all.gather(-1, batch.actions[:, None])[:, 0]
    entropy_terms = torch.clamp(log_probs_all, min=torch.finfo(log_probs_all.dtype).min) * log_probs_all.exp()
    entropy = -entropy_terms.sum(-1)
    values = policy.value_net(latent_vf).flatten()
    advantages = batch.advantages
    clip_range = coefficients.clip_range
    log_ratio = log_prob - batch.old_log_probs
    ratio = torch.exp(log_ratio)
    policy_loss_1 = advantages * ratio
    policy_loss_2 = advantages * torch.clamp(ratio, 1 - clip_range, 1 + clip_range)
    surrogate = torch.min(policy_loss_1, policy_loss_2)
    policy_loss = -surrogate.mean()
    value_loss = torch.nn.functional.mse_loss(batch.returns, values)
    entropy_loss = -torch.mean(entropy)
    loss = policy_loss + coefficients.ent_coef * entropy_loss + coefficients.vf_coef * value_loss
    # backward() would store each gradient in its parameter's memory layout (autograd.grad may give
    # a convolution's in another), and the fused Adam step reads both as laid out.
    grads = [grad if grad.stride() == param.stride() else torch.empty_like(param).copy_(grad)
             for grad, param in zip(torch.autograd.grad(loss, params), params)]
    return grads, Figures(*(t.detach() for t in (surrogate, values, batch.returns, entropy_terms, ratio, log_ratio)))
