"""The PPO update's fast path on torch internals: the MLP policy's gradients by hand, clipping and Adam fused.

A small network's update is mostly overhead: autograd's graph bookkeeping, the optimiser's
per-call hooks and profiling. For the plain MLP policy ``MlpGradients`` writes each minibatch's
backward pass by hand (``loss.autograd_gradients``' gradients bit for bit, without building a
graph), and for every policy ``FusedAdam`` clips the gradients with ``clip_grad_norm_``'s foreach
maths and calls Adam's fused step directly.

Both lean on torch internals (``aten.*_backward``, ``torch._foreach_norm``, the functional fused
``adam`` and ``optimizer._get_scalar_dtype``). ``internals()`` says whether this torch has them,
tried on tiny tensors at its first call (not at import) and remembered; where it gives None,
``swarm_clean.learn.update`` takes the public path SB3 itself takes (autograd,
``clip_grad_norm_``, ``optimizer.step()``), slower but the same maths.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import NamedTuple

import torch
from stable_baselines3.common.torch_layers import FlattenExtractor

from swarm_clean.learn.loss import Batch, Coefficients, Figures

_FLOAT32_MIN, _FLOAT32_TINY = torch.finfo(torch.float32).min, torch.finfo(torch.float32).tiny


class Internals(NamedTuple):
    """The private torch functions the fast path calls, as ``internals()`` found them."""

    adam: Callable  # torch.optim.adam.adam, the functional Adam that Adam.step calls
    step_dtype: torch.dtype  # the dtype of a fused Adam's step counts


@functools.cache
def internals() -> Internals | None:
    """This torch's internals the fast path calls, or None where one is missing or behaves otherwise.

    Tried once, on tiny tensors, at the first call; the answer is kept for the process.
    """
    try:
        # Imported here, not at the top: they are part of what is tried, and a torch without them
        # must still import this module.
        from torch.optim.adam import adam
        from torch.optim.optimizer import _get_scalar_dtype

        x = torch.full((2,), 0.5)
        torch.ops.aten.threshold_backward.grad_input(x, x, 0, grad_input=x.clone())
        torch.ops.aten.tanh_backward.grad_input(x, x, grad_input=x.clone())
        torch.ops.aten._softmax_backward_data(x, x, -1, x.dtype)
        torch._foreach_mul_([x.clone()], torch.linalg.vector_norm(torch.stack(torch._foreach_norm([x], 2.0)), 2.0))
        step_dtype = _get_scalar_dtype(is_fused=True)
        adam([torch.zeros(2)], [x.clone()], [torch.zeros(2)], [torch.zeros(2)], [], [torch.zeros((), dtype=step_dtype)],
             foreach=False, fused=True, amsgrad=False, beta1=0.9, beta2=0.999, lr=1e-3, weight_decay=0.0, eps=1e-8,
             maximize=False)
    except Exception:  # any torch that lacks or changed one of them: the public path
        return None
    return Internals(adam, step_dtype)


class FusedAdam:
    """Global-norm gradient clipping and Adam's fused step for ``params`` (one Adam parameter group), on ``ops``.

    The same maths as ``clip_grad_norm_`` (foreach) and ``Adam.step`` (fused) in one kernel for
    all parameters, called as ``Adam.step`` calls it, without the optimiser's per-call hooks and
    profiling. The moments live in the optimiser's own state, so save/load stay SB3's.
    """

    def __init__(self, optimizer: torch.optim.Adam, params: list[torch.Tensor], ops: Internals):
        self.group = optimizer.param_groups[0]
        self.group["foreach"], self.group["fused"] = False, True
        self.params = params
        self.adam = ops.adam
        for p in params:  # the state Adam.step (fused) creates on its first step
            state = optimizer.state[p]
            if len(state) == 0:
                state["step"] = torch.zeros((), dtype=ops.step_dtype, device=p.device)
                state["exp_avg"] = torch.zeros_like(p, memory_format=torch.preserve_format)
                state["exp_avg_sq"] = torch.zeros_like(p, memory_format=torch.preserve_format)
        self.exp_avgs = [optimizer.state[p]["exp_avg"] for p in params]
        self.exp_avg_sqs = [optimizer.state[p]["exp_avg_sq"] for p in params]
        self.state_steps = [optimizer.state[p]["step"] for p in params]

    @torch.no_grad()
    def step(self, grads: list[torch.Tensor], max_grad_norm: float) -> None:
        """Clips ``grads`` (in ``params``' order, in place) to a global L2 norm of ``max_grad_norm``, then steps."""
        # clip_grad_norm_'s maths (foreach), on the gradients as they are.
        total_norm = torch.linalg.vector_norm(torch.stack(torch._foreach_norm(grads, 2.0)), 2.0)
        torch._foreach_mul_(grads, torch.clamp(max_grad_norm / (total_norm + 1e-6), max=1.0))
        beta1, beta2 = self.group["betas"]
        self.adam(self.params, grads, self.exp_avgs, self.exp_avg_sqs, [], self.state_steps, foreach=False,
                  fused=True, amsgrad=False, beta1=beta1, beta2=beta2, lr=self.group["lr"], weight_decay=0.0,
                  eps=self.group["eps"], maximize=False)


@functools.cache
def onednn_available() -> bool:
    """Whether this torch has oneDNN's linear kernel (``gemm="onednn"``), tried once on tiny tensors."""
    try:
        _onednn_linear(torch.ones((2, 3)), torch.ones((4, 3)), torch.ones(4))
    except Exception:  # a torch built without oneDNN, or with another signature
        return False
    return True


def _onednn_linear(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None) -> torch.Tensor:
    """x @ weight.T + bias on oneDNN's kernels (its own order of summation)."""
    return torch.ops.mkldnn._linear_pointwise(x, weight, bias, "none", [], "")


class MlpGradients:
    """SB3's minibatch loss and its gradients by hand for the plain MLP policy: no autograd graph.

    The policy's actor and critic are Linear layers with one activation (ReLU or tanh) between
    them, then its action and value heads; the forward pass is the modules' own (``F.linear``'s
    ``addmm``), the backward pass the chain rule of each op as autograd writes it (``minimum``'s
    ties split in half, ``clamp``'s bounds inclusive). A small network's backward is mostly
    autograd's bookkeeping, which this skips. ``of`` gives None for any other policy.

    A minibatch of thousands is then mostly GEMMs and a few passes over (n, width) activations,
    so those are written into buffers kept from one minibatch to the next (``out=``, activations
    in place) instead of fresh tensors, which cost the allocator page faults and the caches a
    cold write. Same ops, same operands, so the same floats (the tests check them against
    autograd bit for bit). The gradients returned are these buffers: valid until the next call.
    (Running actor and critic's first layers as one GEMM, weights stacked, gained nothing
    measurable and changes the floats at some widths: MKL's kernels depend on the strides.)

    ``gemm``: "torch" (torch's own matmul, MKL here: autograd's floats) or "onednn": the forward
    and input-gradient GEMMs on oneDNN's kernels (``torch.ops.mkldnn._linear_pointwise``), which
    on AMD CPUs run at about twice MKL's FLOP/s in isolation (a fifth off the whole update here);
    they sum in another order, so the floats differ from autograd's in the last bits (the tests
    bound them). The weight gradients stay torch's (oneDNN would copy both operands transposed).
    """

    def __init__(self, actor: list, critic: list, activation: str, params: list[torch.Tensor], gemm: str = "torch"):
        self.actor, self.critic, self.activation = actor, critic, activation
        self.onednn = gemm == "onednn"
        position = {id(p): i for i, p in enumerate(params)}
        self.slots = [position[id(p)] for layer in actor + critic for p in (layer.weight, layer.bias)]
        self.n_params = len(params)
        self.actor_inputs = actor[0].in_features  # a centralised critic's actor reads the observation part only
        self._constants: dict[tuple, tuple] = {}
        self._buffers: dict[str, torch.Tensor] = {}

    @classmethod
    def of(cls, policy, params: list[torch.Tensor], gemm: str = "torch") -> "MlpGradients | None":
        extractors = (policy.features_extractor, policy.pi_features_extractor, policy.vf_features_extractor)
        if not all(isinstance(e, FlattenExtractor) for e in extractors):
            return None
        activations = {torch.nn.ReLU: "relu", torch.nn.Tanh: "tanh"}
        networks = (policy.mlp_extractor.policy_net, policy.mlp_extractor.value_net)
        if policy.activation_fn not in activations or not all(
                isinstance(m, (torch.nn.Linear, policy.activation_fn)) for net in networks for m in net):
            return None
        actor, critic = policy.actor_layers(), policy.critic_layers()
        layers = actor + critic
        if sorted(id(p) for layer in layers for p in (layer.weight, layer.bias)) != sorted(id(p) for p in params):
            return None
        return cls(actor, critic, activations[policy.activation_fn], params, gemm)

    def _buffer(self, name: str, rows: int, *shape: int) -> torch.Tensor:
        """A float32 (rows, *shape) tensor kept under ``name``: the first rows of the largest asked for so far
        (an update's last, shorter minibatch reuses its full ones')."""
        buffer = self._buffers.get(name)
        if buffer is None or buffer.shape[0] < rows or buffer.shape[1:] != shape:
            buffer = self._buffers[name] = torch.empty((rows, *shape))
        return buffer[:rows]

    def _seeds(self, n: int, n_actions: int, dtype: torch.dtype, coefficients: Coefficients) -> tuple:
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

    def _activate(self, h: torch.Tensor) -> torch.Tensor:
        return torch.relu_(h) if self.activation == "relu" else torch.tanh_(h)

    def _activation_backward(self, grad: torch.Tensor, output: torch.Tensor) -> None:
        """The activation's backward, from its ``output``, in place on ``grad``."""
        if self.activation == "relu":
            torch.ops.aten.threshold_backward.grad_input(grad, output, 0, grad_input=grad)
        else:
            torch.ops.aten.tanh_backward.grad_input(grad, output, grad_input=grad)

    def _forward(self, name: str, layers: list, x: torch.Tensor) -> list[torch.Tensor]:
        """Each layer's input and the network's output: [x, hidden..., out] (the hidden ones in ``name``'s buffers)."""
        outputs = [x]
        for k, layer in enumerate(layers[:-1]):
            if self.onednn:
                h = _onednn_linear(outputs[-1], layer.weight, layer.bias)
            else:
                h = torch.addmm(layer.bias, outputs[-1], layer.weight.t(),
                                out=self._buffer(f"{name}.h{k}", x.shape[0], layer.out_features))
            outputs.append(self._activate(h))
        head = _onednn_linear if self.onednn else torch.nn.functional.linear
        outputs.append(head(outputs[-1], layers[-1].weight, layers[-1].bias))
        return outputs

    def _backward(self, name: str, layers: list, outputs: list[torch.Tensor], grad: torch.Tensor) -> list[torch.Tensor]:
        """Each layer's weight and bias gradients, first layer first, given the output's gradient."""
        layer_grads = []
        for k in range(len(layers) - 1, -1, -1):
            weight_grad = self._buffer(f"{name}.weight{k}", *layers[k].weight.shape)
            bias_grad = self._buffer(f"{name}.bias{k}", *layers[k].bias.shape)
            layer_grads += [torch.sum(grad, 0, out=bias_grad), torch.mm(grad.t(), outputs[k], out=weight_grad)]
            if k == 0:
                break
            if self.onednn:
                grad = _onednn_linear(grad, layers[k].weight.t(), None)
            else:
                grad = torch.mm(grad, layers[k].weight, out=self._buffer(f"{name}.grad{k}", *outputs[k].shape))
            self._activation_backward(grad, outputs[k])
        return layer_grads[::-1]

    @torch.no_grad()
    def __call__(self, policy, params, batch: Batch, coefficients: Coefficients):
        """As ``loss.autograd_gradients``: the gradients in ``params``' order and the minibatch's ``Figures``."""
        n = batch.actions.shape[0]
        x = batch.observations
        actor_outputs = self._forward("actor", self.actor, x[:, :self.actor_inputs])
        critic_outputs = self._forward("critic", self.critic, x)
        logits, values = actor_outputs[-1], critic_outputs[-1].flatten()
        epsilon = policy.epsilon
        n_actions = logits.shape[-1]

        # The forward pass of autograd_gradients' loss, keeping what the backward pass needs.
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

        actor_grads = self._backward("actor", self.actor, actor_outputs, grad_logits)
        critic_grads = self._backward("critic", self.critic, critic_outputs, grad_values[:, None])
        grads = [None] * self.n_params
        for slot, grad in zip(self.slots, actor_grads + critic_grads):
            grads[slot] = grad
        return grads, Figures(torch.min(policy_loss_1, policy_loss_2), values, batch.returns,
                               log_probs_clamped * probs, ratio, log_ratio)
