"""Lean PPO: SB3's acting and ``PPO.train()`` maths on the SB3 policy's own parameters, without its per-call overhead.

Each robot's network is a stable-baselines3 ``MixturePolicy`` (swarm_clean.learn.ippo) with its Adam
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
  ``target_kl``. It skips SB3's RolloutBuffer and its torch.distributions objects; for the plain
  MLP policy it also writes each minibatch's backward pass by hand (``_MlpGradients``, autograd's
  gradients bit for bit, without building a graph) and calls Adam's fused step directly.

Those last two lean on torch internals (``aten.*_backward``, ``torch._foreach_norm``, the
functional fused ``adam`` and ``optimizer._get_scalar_dtype``). ``PRIVATE_OPS`` says whether this
torch has them, checked once on tiny tensors at import; without them ``update`` takes the public
path SB3 itself takes (autograd, ``clip_grad_norm_``, ``optimizer.step()``), slower but the same maths.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.common.utils import explained_variance

try:
    from torch.optim.adam import adam  # the functional Adam the fast path calls
except ImportError:  # a torch without it: update takes the public path
    adam = None


def _private_ops_work() -> bool:
    """Whether this torch has the internals the fast update calls, tried once on tiny tensors."""
    if adam is None:
        return False
    try:
        from torch.optim.optimizer import _get_scalar_dtype

        x = torch.full((2,), 0.5)
        torch.ops.aten.threshold_backward(x, x, 0)
        torch.ops.aten.tanh_backward(x, x)
        torch.ops.aten._softmax_backward_data(x, x, -1, x.dtype)
        torch._foreach_mul_([x.clone()], torch.linalg.vector_norm(torch.stack(torch._foreach_norm([x], 2.0)), 2.0))
        step = torch.zeros((), dtype=_get_scalar_dtype(is_fused=True))
        adam([torch.zeros(2)], [x.clone()], [torch.zeros(2)], [torch.zeros(2)], [], [step], foreach=False,
             fused=True, amsgrad=False, beta1=0.9, beta2=0.999, lr=1e-3, weight_decay=0.0, eps=1e-8,
             maximize=False)
    except Exception:  # any torch that lacks or changed one of them: use the public path
        return False
    return True


PRIVATE_OPS = _private_ops_work()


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


_FLOAT32_MIN, _FLOAT32_TINY = torch.finfo(torch.float32).min, torch.finfo(torch.float32).tiny


class _Coefficients(NamedTuple):
    """The loss's constants for one update: PPO's clip range and SB3's entropy and value coefficients."""

    clip_range: float
    ent_coef: float
    vf_coef: float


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


class _Figures(NamedTuple):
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


def _autograd_step(policy, params: list[torch.Tensor], batch: Batch, coefficients: _Coefficients):
    """SB3's minibatch loss by autograd (advantages already normalised): the gradients (in ``params``' order)
    and the minibatch's ``_Figures``."""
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
    return grads, _Figures(*(t.detach() for t in (surrogate, values, batch.returns, entropy_terms,
                                                         ratio, log_ratio)))


class _MlpGradients:
    """SB3's minibatch loss and its gradients by hand for the plain MLP policy: no autograd graph.

    The policy's actor and critic are Linear layers with one activation (ReLU or tanh) between
    them, then its action and value heads; the forward pass is the modules' own (``F.linear``),
    the backward pass the chain rule of each op as autograd writes it (``minimum``'s ties split
    in half, ``clamp``'s bounds inclusive). A small network's backward is mostly autograd's
    bookkeeping, which this skips. ``of`` gives None for any other policy.
    """

    def __init__(self, actor: list, critic: list, activation: str, params: list[torch.Tensor]):
        self.actor, self.critic, self.activation = actor, critic, activation
        position = {id(p): i for i, p in enumerate(params)}
        self.slots = [position[id(p)] for layer in actor + critic for p in (layer.weight, layer.bias)]
        self.n_params = len(params)
        self._constants: dict[tuple, tuple] = {}

    @classmethod
    def of(cls, policy, params: list[torch.Tensor]) -> "_MlpGradients | None":
        extractors = (policy.features_extractor, policy.pi_features_extractor, policy.vf_features_extractor)
        if not all(isinstance(e, FlattenExtractor) for e in extractors):
            return None
        activations = {torch.nn.ReLU: "relu", torch.nn.Tanh: "tanh"}
        networks = (policy.mlp_extractor.policy_net, policy.mlp_extractor.value_net)
        if policy.activation_fn not in activations or not all(
                isinstance(m, (torch.nn.Linear, policy.activation_fn)) for net in networks for m in net):
            return None
        actor = _layers(networks[0]) + [policy.action_net]
        critic = _layers(networks[1]) + [policy.value_net]
        layers = actor + critic
        if sorted(id(p) for layer in layers for p in (layer.weight, layer.bias)) != sorted(id(p) for p in params):
            return None
        return cls(actor, critic, activations[policy.activation_fn], params)

    def _seeds(self, n: int, n_actions: int, dtype: torch.dtype, coefficients: _Coefficients) -> tuple:
        """The backward pass's constants for a minibatch of ``n``, as autograd derives them from the loss's 1.

        The policy loss's gradient per transition (-1 / n) and its half (``minimum``'s ties), the
        gradient of each entropy term, and the value loss's factor on (values - returns).
        """
        key = (n, n_actions, dtype)
        if key not in self._constants:
            one = torch.ones((), dtype=dtype)
            grad_min = (-one).expand(n) / n
            grad_entropy = (-(one * coefficients.ent_coef)).expand(n) / n
            self._constants[key] = (grad_min, grad_min / 2,
                                    (-grad_entropy)[:, None].expand(n, n_actions).contiguous(),
                                    2.0 * (one * coefficients.vf_coef) / n)
        return self._constants[key]

    def _forward(self, layers: list, x: torch.Tensor) -> list[torch.Tensor]:
        """Each layer's input and the network's output: [x, hidden..., out]."""
        outputs = [x]
        for layer in layers[:-1]:
            h = torch.nn.functional.linear(outputs[-1], layer.weight, layer.bias)
            outputs.append(torch.relu(h) if self.activation == "relu" else torch.tanh(h))
        outputs.append(torch.nn.functional.linear(outputs[-1], layers[-1].weight, layers[-1].bias))
        return outputs

    def _backward(self, layers: list, outputs: list[torch.Tensor], grad: torch.Tensor, grads: list) -> None:
        """Appends each layer's (weight, bias) gradients, first layer first, given the output's gradient."""
        layer_grads = []
        for k in range(len(layers) - 1, -1, -1):
            layer_grads.append((grad.t().mm(outputs[k]), grad.sum(0)))
            if k == 0:
                break
            grad = grad.mm(layers[k].weight)
            if self.activation == "relu":
                grad = torch.ops.aten.threshold_backward(grad, outputs[k], 0)
            else:
                grad = torch.ops.aten.tanh_backward(grad, outputs[k])
        for weight_grad, bias_grad in reversed(layer_grads):
            grads += [weight_grad, bias_grad]

    @torch.no_grad()
    def __call__(self, policy, params, batch: Batch, coefficients: _Coefficients):
        """As ``_autograd_step``: the gradients in ``params``' order and the minibatch's ``_Figures``."""
        n = batch.actions.shape[0]
        actor_outputs = self._forward(self.actor, batch.observations)
        critic_outputs = self._forward(self.critic, batch.observations)
        logits, values = actor_outputs[-1], critic_outputs[-1].flatten()
        epsilon = policy.epsilon
        n_actions = logits.shape[-1]

        # The forward pass of _autograd_step's loss, keeping what the backward pass needs.
        if epsilon > 0.0:
            softmax = torch.softmax(logits, dim=-1)
            mixture = (1.0 - epsilon) * softmax + epsilon / n_actions
            mixed_logits = torch.log(mixture)
        else:
            mixed_logits = logits
        log_sum_exp = mixed_logits.logsumexp(dim=-1, keepdim=True)
        log_probs_all = mixed_logits - log_sum_exp
        log_prob = log_probs_all.gather(-1, batch.actions[:, None])[:, 0]
        minimum = _FLOAT32_MIN
        # With a mixture every probability is at least epsilon / n_actions, so no log-probability is
        # -inf and the clamp (and its gradient's mask) change nothing.
        finite = epsilon > 0.0 and epsilon / n_actions > _FLOAT32_TINY
        log_probs_clamped = log_probs_all if finite else torch.clamp(log_probs_all, min=minimum)
        probs = log_probs_all.exp()

        advantages = batch.advantages
        clip_range = coefficients.clip_range
        log_ratio = log_prob - batch.old_log_probs
        ratio = torch.exp(log_ratio)
        policy_loss_1 = advantages * ratio
        clipped_ratio = torch.clamp(ratio, 1 - clip_range, 1 + clip_range)
        policy_loss_2 = advantages * clipped_ratio

        # Backward, op by op in reverse, from the loss's gradient 1.
        grad_min, half_grad_min, grad_terms, grad_value_scale = self._seeds(n, n_actions, logits.dtype, coefficients)
        tie = policy_loss_1 == policy_loss_2
        half = torch.where(tie, half_grad_min, grad_min)
        grad_loss_1 = half.masked_fill(policy_loss_1 > policy_loss_2, 0)
        grad_loss_2 = half.masked_fill(policy_loss_1 < policy_loss_2, 0)
        inside = (ratio >= 1 - clip_range) & (ratio <= 1 + clip_range)
        grad_ratio = grad_loss_1 * advantages + torch.where(inside, grad_loss_2 * advantages, 0)
        grad_log_prob = grad_ratio * ratio
        # log_probs_all feeds exp, clamp and gather; autograd sums their gradients in that order
        # (gather's is zero off the actions taken).
        grad_clamped = grad_terms * probs
        if not finite:
            grad_clamped = torch.where(log_probs_all >= minimum, grad_clamped, 0)
        grad_log_probs_all = (grad_terms * log_probs_clamped * probs + grad_clamped).scatter_add_(
            -1, batch.actions[:, None], grad_log_prob[:, None])
        # logsumexp's backward: exp(mixed_logits - log_sum_exp) is probs.
        grad_mixed = grad_log_probs_all - grad_log_probs_all.sum(-1, keepdim=True) * probs
        if epsilon > 0.0:
            grad_softmax = grad_mixed / mixture * (1.0 - epsilon)
            grad_logits = torch.ops.aten._softmax_backward_data(grad_softmax, softmax, -1, softmax.dtype)
        else:
            grad_logits = grad_mixed
        grad_values = grad_value_scale * (values - batch.returns)

        by_layer: list[torch.Tensor] = []
        self._backward(self.actor, actor_outputs, grad_logits, by_layer)
        self._backward(self.critic, critic_outputs, grad_values[:, None], by_layer)
        grads = [None] * self.n_params
        for slot, grad in zip(self.slots, by_layer):
            grads[slot] = grad
        return grads, _Figures(torch.min(policy_loss_1, policy_loss_2), values, batch.returns,
                               log_probs_clamped * probs, ratio, log_ratio)


def _adam_state(optimizer: torch.optim.Adam, params: list[torch.Tensor]) -> tuple[list, list, list]:
    """Adam's first and second moments and step counts for ``params``, created as ``Adam.step`` would (fused)."""
    for p in params:
        state = optimizer.state[p]
        if len(state) == 0:
            from torch.optim.optimizer import _get_scalar_dtype

            state["step"] = torch.zeros((), dtype=_get_scalar_dtype(is_fused=True), device=p.device)
            state["exp_avg"] = torch.zeros_like(p, memory_format=torch.preserve_format)
            state["exp_avg_sq"] = torch.zeros_like(p, memory_format=torch.preserve_format)
    return ([optimizer.state[p]["exp_avg"] for p in params], [optimizer.state[p]["exp_avg_sq"] for p in params],
            [optimizer.state[p]["step"] for p in params])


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
    optimizer = policy.optimizer
    if not isinstance(optimizer, torch.optim.Adam) or len(optimizer.param_groups) != 1 or any(
            optimizer.param_groups[0][key] for key in ("amsgrad", "weight_decay", "maximize")):
        raise ValueError("lean_ppo.update needs SB3's default optimiser: one Adam parameter group, "
                         "no amsgrad, weight_decay or maximize")
    group = optimizer.param_groups[0]
    params = list(group["params"])
    if PRIVATE_OPS:
        # Adam's fused step: the same maths in one kernel for all parameters, called as Adam.step
        # calls it (without the optimiser's per-call hooks and profiling).
        group["foreach"], group["fused"] = False, True
        exp_avgs, exp_avg_sqs, state_steps = _adam_state(optimizer, params)
        beta1, beta2 = group["betas"]
    else:
        group["foreach"], group["fused"] = None, None  # Adam's defaults, whatever a checkpoint carried
    step = (PRIVATE_OPS and _MlpGradients.of(policy, params)) or _autograd_step
    coefficients = _Coefficients(model.clip_range(model._current_progress_remaining), float(model.ent_coef),
                                 float(model.vf_coef))
    max_grad_norm = float(model.max_grad_norm)
    n = len(batch.actions)
    figures = []
    continue_training = True
    for epoch in range(model.n_epochs):
        approx_kl_divs = []
        # The epoch's minibatches are consecutive slices of the batch in permutation order.
        indices = torch.as_tensor(np.random.permutation(n))
        shuffled = Batch(*(tensor[indices] for tensor in batch))
        if model.normalize_advantage:
            shuffled = shuffled._replace(advantages=_normalized(shuffled.advantages, model.batch_size))
        for start in range(0, n, model.batch_size):
            minibatch = Batch(*(tensor[start:start + model.batch_size] for tensor in shuffled))
            grads, minibatch_figures = step(policy, params, minibatch, coefficients)
            figures.append(minibatch_figures)
            if model.target_kl is not None:
                approx_kl_divs.append(minibatch_figures.approx_kl().item())
                if approx_kl_divs[-1] > 1.5 * model.target_kl:
                    continue_training = False
                    break
            if not PRIVATE_OPS:  # SB3's own public calls
                for param, grad in zip(params, grads):
                    param.grad = grad
                torch.nn.utils.clip_grad_norm_(params, max_grad_norm)
                optimizer.step()
                continue
            with torch.no_grad():
                # clip_grad_norm_'s maths (foreach), on the gradients as they are.
                total_norm = torch.linalg.vector_norm(torch.stack(torch._foreach_norm(grads, 2.0)), 2.0)
                torch._foreach_mul_(grads, torch.clamp(max_grad_norm / (total_norm + 1e-6), max=1.0))
                adam(params, grads, exp_avgs, exp_avg_sqs, [], state_steps, foreach=False, fused=True,
                     amsgrad=False, beta1=beta1, beta2=beta2, lr=group["lr"], weight_decay=0.0,
                     eps=group["eps"], maximize=False)
        model._n_updates += 1
        if not continue_training:
            break
    if model.target_kl is None:
        approx_kl_divs = [f.approx_kl().item() for f in figures[len(figures) - len(range(0, n, model.batch_size)):]]
    _record(model, coefficients, figures, approx_kl_divs, batch)


def _record(model: PPO, coefficients: _Coefficients, figures: list[_Figures], approx_kl_divs: list[float],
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
        f = _Figures(*(torch.stack(tensors) for tensors in zip(*(figures[i] for i in rows))))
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
