"""The PPO update: SB3 2.x's ``PPO.train()`` maths on the SB3 policy's own parameters and optimiser.

A minibatch loop as in CleanRL's ppo.py, line for line the maths of SB3's ``PPO.train()``:
GAE(lambda) returns, per-minibatch advantage normalisation, the clipped surrogate, the value
loss (MSE to the returns, no value clipping), the entropy bonus (``swarm_clean.learn.loss``),
gradient-norm clipping, ``n_epochs`` passes in ``np.random.permutation`` order, early stop on
``target_kl``. It skips SB3's RolloutBuffer and its torch.distributions objects, and where this
torch has the internals for it (``fast_update.internals()``) it takes the fast path: the plain
MLP policy's gradients by hand, clipping and Adam fused. Elsewhere it takes the public path SB3
itself takes (autograd, ``clip_grad_norm_``, ``optimizer.step()``): slower, the same maths.
``gemm="onednn"`` runs the fast path's GEMMs on oneDNN instead (``fast_update.MlpGradients``):
faster on AMD CPUs, other floats in the last bits.
"""

from __future__ import annotations

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.utils import explained_variance

from swarm_clean.learn import fast_update
from swarm_clean.learn.loss import Batch, Coefficients, Figures, autograd_gradients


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


def _normalized(advantages: torch.Tensor, batch_size: int) -> torch.Tensor:
    """Advantages normalised within each minibatch of ``batch_size`` consecutive ones, as SB3 does
    per minibatch (a minibatch of one is left as it is).

    The full minibatches go as the rows of one tensor: the same per-row mean and std as one
    minibatch at a time, in a tenth of the calls.
    """
    full = len(advantages) // batch_size * batch_size if batch_size > 1 else 0
    parts = []
    if full:
        rows = advantages[:full].view(-1, batch_size)
        parts.append(((rows - rows.mean(-1, keepdim=True)) / (rows.std(-1, keepdim=True) + 1e-8)).view(-1))
    rest = advantages[full:]
    parts.append((rest - rest.mean()) / (rest.std() + 1e-8) if len(rest) > 1 else rest)
    return torch.cat(parts) if len(parts) > 1 else parts[0]


GEMMS = ("torch", "onednn")


def ppo_update(model: PPO, batch: Batch, gemm: str = "torch", permutations: list | None = None) -> None:
    """One PPO update of ``model``'s policy on ``batch``: SB3's ``PPO.train()``, step for step.

    Records SB3's ``train/*`` figures in ``model.logger`` and counts ``model._n_updates`` as SB3 does.
    ``gemm``: whose matrix products the fast path calls, "torch" (autograd's floats) or "onednn".
    ``permutations``: each epoch's minibatch order, drawn beforehand (``draw_permutations``); None
    draws them here from numpy's global generator, as SB3 does.
    """
    if gemm not in GEMMS:
        raise ValueError(f"gemm must be one of {', '.join(GEMMS)}, got {gemm!r}")
    policy = model.policy
    if model.clip_range_vf is not None:
        raise ValueError("ppo_update does not clip the value function; create the PPO with clip_range_vf=None")
    # SB3 switches to train mode here; an MLP without dropout or batch norm computes the same in
    # either mode, and the switch costs a tenth of a one-transition update, so the policy stays in eval mode.
    model._update_learning_rate(policy.optimizer)
    optimizer = policy.optimizer
    if not isinstance(optimizer, torch.optim.Adam) or len(optimizer.param_groups) != 1 or any(
            optimizer.param_groups[0][key] for key in ("amsgrad", "weight_decay", "maximize")):
        raise ValueError("ppo_update needs SB3's default optimiser: one Adam parameter group, "
                         "no amsgrad, weight_decay or maximize")
    group = optimizer.param_groups[0]
    params = list(group["params"])
    ops = fast_update.internals()
    if ops is None:
        group["foreach"], group["fused"] = None, None  # Adam's defaults, whatever a checkpoint carried
        fused, gradients = None, autograd_gradients
    else:
        fused = fast_update.FusedAdam(optimizer, params, ops)
        gradients = fast_update.MlpGradients.of(policy, params, gemm) or autograd_gradients
    if gemm == "onednn" and (gradients is autograd_gradients or not fast_update.onednn_available()):
        raise ValueError("gemm 'onednn' needs the plain MLP policy (ppo.policy: mlp) and a torch with oneDNN's "
                         "linear kernel; use 'torch'")
    coefficients = Coefficients(model.clip_range(model._current_progress_remaining), float(model.ent_coef),
                                float(model.vf_coef))
    max_grad_norm = float(model.max_grad_norm)
    n = len(batch.actions)
    figures = []
    continue_training = True
    for epoch in range(model.n_epochs):
        approx_kl_divs = []
        # The epoch's minibatches are consecutive slices of the batch in permutation order, gathered
        # once per epoch (index_select: the same rows as tensor[indices], in a tenth of the time).
        indices = torch.as_tensor(np.random.permutation(n) if permutations is None else permutations[epoch])
        shuffled = Batch(*(tensor.index_select(0, indices) for tensor in batch))
        if model.normalize_advantage:
            shuffled = shuffled._replace(advantages=_normalized(shuffled.advantages, model.batch_size))
        for start in range(0, n, model.batch_size):
            minibatch = Batch(*(tensor[start:start + model.batch_size] for tensor in shuffled))
            grads, minibatch_figures = gradients(policy, params, minibatch, coefficients)
            figures.append(minibatch_figures)
            if model.target_kl is not None:
                approx_kl_divs.append(minibatch_figures.approx_kl().item())
                if approx_kl_divs[-1] > 1.5 * model.target_kl:
                    continue_training = False
                    break
            if fused is None:  # SB3's own public calls
                for param, grad in zip(params, grads):
                    param.grad = grad
                torch.nn.utils.clip_grad_norm_(params, max_grad_norm)
                optimizer.step()
            else:
                fused.step(grads, max_grad_norm)
        model._n_updates += 1
        if not continue_training:
            break
    if model.target_kl is None:
        approx_kl_divs = [f.approx_kl().item() for f in figures[len(figures) - len(range(0, n, model.batch_size)):]]
    _record(model, coefficients, figures, approx_kl_divs, batch)


def draw_permutations(model: PPO, n: int) -> list:
    """The minibatch orders ``ppo_update`` would draw for ``n`` transitions, drawn now: every epoch's (with
    ``target_kl`` an update may stop early and draw fewer, so such updates draw their own)."""
    return [np.random.permutation(n) for _ in range(model.n_epochs)]


def _record(model: PPO, coefficients: Coefficients, figures: list[Figures], approx_kl_divs: list[float],
            batch: Batch) -> None:
    """Records SB3's ``train/*`` figures of an update in ``model.logger``: per minibatch as SB3 computes them, then averaged.

    Minibatches of one size are reduced together, one row each (a few ops per update instead of
    a dozen per minibatch).
    """
    policy_losses, value_losses, entropy_losses, clip_fractions = (np.zeros(len(figures)) for _ in range(4))
    sizes: dict[int, list[int]] = {}
    for i, f in enumerate(figures):
        sizes.setdefault(len(f.ratio), []).append(i)
    for rows in sizes.values():
        f = Figures(*(torch.stack(tensors) for tensors in zip(*(figures[i] for i in rows))))
        policy_losses[rows] = (-f.surrogate.mean(-1)).tolist()
        value_losses[rows] = torch.nn.functional.mse_loss(f.returns, f.values, reduction="none").mean(-1).tolist()
        entropy_losses[rows] = (-torch.mean(-f.entropy_terms.sum(-1), -1)).tolist()
        clip_fractions[rows] = torch.mean((torch.abs(f.ratio - 1) > coefficients.clip_range).float(), -1).tolist()
    last = torch.tensor([policy_losses[-1], entropy_losses[-1], value_losses[-1]], dtype=torch.float32)
    loss = last[0] + coefficients.ent_coef * last[1] + coefficients.vf_coef * last[2]
    logger = model.logger
    logger.record("train/entropy_loss", np.mean(entropy_losses))
    logger.record("train/policy_gradient_loss", np.mean(policy_losses))
    logger.record("train/value_loss", np.mean(value_losses))
    logger.record("train/approx_kl", np.mean(approx_kl_divs))
    logger.record("train/clip_fraction", np.mean(clip_fractions))
    logger.record("train/loss", loss.item())
    logger.record("train/explained_variance",
                  explained_variance(batch.old_values.numpy(), batch.returns.numpy()))
    logger.record("train/n_updates", model._n_updates, exclude="tensorboard")
    logger.record("train/clip_range", coefficients.clip_range)
