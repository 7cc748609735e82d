"""The PPO update: it equals SB3's PPO.train(), by the fast path (hand-written gradients, fused Adam) and by the
public one a torch without the fast path's internals takes."""

import io
import subprocess
import sys

import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer

from swarm_clean.learn import fast_update, networks
from swarm_clean.learn.acting import TeamActor
from swarm_clean.learn.config import PPOConfig, TrainConfig
from swarm_clean.learn.learner import RobotLearner, SpacesEnv, create_learners
from swarm_clean.learn.loss import Batch, Coefficients, autograd_gradients
from swarm_clean.learn.mixture import MixturePolicy
from swarm_clean.learn.update import ppo_update
from swarm_clean.maps.arena import ArenaSpec

OBS_SPACE = spaces.Box(-1.0, 1.0, shape=(5,), dtype=np.float32)
ACT_SPACE = spaces.Discrete(3)


def learner(seed=0, **ppo):
    torch.manual_seed(seed)
    return RobotLearner.create(OBS_SPACE, ACT_SPACE, PPOConfig(**ppo))


def twin(robot):
    """A second learner with the same weights and optimiser state, through SB3's own save/load."""
    data = io.BytesIO()
    robot.save(data)
    data.seek(0)
    copy = RobotLearner(PPO.load(data, device="cpu"))
    copy.epsilon = robot.epsilon
    return copy


def gather(robot, n, rng):
    """n transitions in one arena, acted by the lean actor, with random rewards; returns the observations."""
    actor = TeamActor([robot.model.policy])
    observations = rng.uniform(-1, 1, (n + 1, 1, 1, robot.model.observation_space.shape[0])).astype(np.float32)
    for t in range(n):
        actions, values, log_probs = actor.act(observations[t])
        robot.store(0, observations[t, 0, 0], int(actions[0, 0]), float(values[0, 0]), float(log_probs[0, 0]),
                    episode_start=(t == 0))
        robot.reward(0, float(rng.normal()))
    return observations


def sb3_buffer(robot, terminated):
    """The same transitions in SB3's RolloutBuffer, returns and advantages by SB3."""
    model, t = robot.model, robot._trajectories[0]
    buffer = RolloutBuffer(len(t.rewards), model.observation_space, model.action_space, device="cpu",
                           gae_lambda=model.gae_lambda, gamma=model.gamma, n_envs=1)
    for obs, action, reward, start, value, log_prob in zip(t.observations, t.actions, t.rewards, t.episode_starts,
                                                           t.values, t.log_probs):
        buffer.add(obs[None], np.array([action]), np.array([reward]), np.array([start]), torch.tensor([value]),
                   torch.tensor([log_prob]))
    return buffer


@pytest.fixture(autouse=True)
def probe_afresh():
    """Each test finds out for itself whether torch has the fast path's internals (a test may take one away)."""
    fast_update.internals.cache_clear()
    yield
    fast_update.internals.cache_clear()


def without_private_ops(monkeypatch):
    """From here on, a torch that lacks one of the private ops the fast path calls: the probe, run afresh, fails."""
    def missing(*args, **kwargs):
        raise RuntimeError("aten::tanh_backward is not in this torch")

    monkeypatch.setattr(torch.ops.aten, "tanh_backward", missing)
    fast_update.internals.cache_clear()
    assert fast_update.internals() is None



def test_the_torch_this_project_pins_has_the_internals_of_the_fast_update():
    assert fast_update.internals() is not None, "ppo_update fell back to the public (slower) path on this torch"


@pytest.mark.parametrize("ppo, epsilon, terminated, path", [
    (dict(n_epochs=3, batch_size=8), 0.0, False, "by hand"),
    (dict(n_epochs=4, batch_size=7, ent_coef=0.05, target_kl=0.002), 0.4, True, "by hand"),
    (dict(n_epochs=1, batch_size=64), 0.1, False, "by hand"),  # one transition: run 4's per-step update
    # the autograd path, which policies with their own features extractor take
    (dict(n_epochs=4, batch_size=7, ent_coef=0.05, target_kl=0.002), 0.4, True, "autograd"),
    # a torch without the internals the fast path calls (the probe fails): SB3's public calls
    (dict(n_epochs=4, batch_size=7, ent_coef=0.05, target_kl=0.002), 0.4, True, "public"),
    (dict(n_epochs=1, batch_size=64), 0.1, False, "public"),
])
def test_the_lean_update_gives_the_parameters_of_sb3_train(ppo, epsilon, terminated, path, monkeypatch):
    if path == "autograd":
        monkeypatch.setattr(fast_update.MlpGradients, "of", classmethod(lambda cls, policy, params, gemm="torch": None))
    if path == "public":
        without_private_ops(monkeypatch)
    n = 1 if ppo["batch_size"] == 64 else 20
    lean = learner(seed=3, **ppo)
    lean.epsilon = epsilon
    rng = np.random.default_rng(4)
    observations = gather(lean, n, rng)
    reference = twin(lean)
    last_value = float(TeamActor([lean.model.policy]).values(observations[n])[0, 0])

    buffer = sb3_buffer(lean, terminated)
    buffer.compute_returns_and_advantage(torch.tensor([last_value]), np.array([terminated]))
    reference.model.rollout_buffer = buffer
    np.random.seed(11)  # the minibatch order: SB3 draws it from numpy's global generator, as the lean path does
    reference.model.train()

    batch = lean.batch([last_value], [terminated])
    assert np.allclose(batch.advantages.numpy(), buffer.advantages[:, 0], atol=1e-6)
    assert np.allclose(batch.returns.numpy(), buffer.returns[:, 0], atol=1e-6)
    np.random.seed(11)
    lean.update([last_value], [terminated])

    assert lean.model._n_updates == reference.model._n_updates
    after, expected = lean.model.policy.state_dict(), reference.model.policy.state_dict()
    changed = [k for k in after if not torch.equal(after[k], learner(seed=3, **ppo).model.policy.state_dict()[k])]
    assert changed  # the update moved the weights
    for key in after:
        assert torch.allclose(after[key], expected[key], atol=1e-6, rtol=1e-5), key
    lean_adam, sb3_adam = lean.model.policy.optimizer.state_dict(), reference.model.policy.optimizer.state_dict()
    for i, state in sb3_adam["state"].items():
        assert torch.allclose(lean_adam["state"][i]["exp_avg_sq"], state["exp_avg_sq"], atol=1e-9, rtol=1e-4)


def test_a_convolutional_policy_updates_as_sb3_train():
    """Policies with their own features extractor take autograd's path; a convolution's weight gradient
    comes in another memory layout than its weight, which the fused Adam step must not see."""
    config = TrainConfig(name="cnn", robots=1, arena=ArenaSpec(rows=6, cols=6),
                         ppo=PPOConfig(policy="cnn", n_epochs=2, batch_size=8))
    torch.manual_seed(3)
    lean = create_learners(config)[0]
    lean.epsilon = 0.2
    assert fast_update.MlpGradients.of(lean.model.policy, list(lean.model.policy.parameters())) is None
    observations = gather(lean, 20, np.random.default_rng(4))
    reference = twin(lean)
    last_value = float(TeamActor([lean.model.policy]).values(observations[20])[0, 0])
    buffer = sb3_buffer(lean, False)
    buffer.compute_returns_and_advantage(torch.tensor([last_value]), np.array([False]))
    reference.model.rollout_buffer = buffer
    np.random.seed(11)
    reference.model.train()
    np.random.seed(11)
    lean.update([last_value], [False])
    after, expected = lean.model.policy.state_dict(), reference.model.policy.state_dict()
    assert any(param.dim() == 4 for param in lean.model.policy.parameters())
    for key in after:
        assert torch.allclose(after[key], expected[key], atol=1e-6, rtol=1e-5), key


def random_batch(n, obs=5, seed=6):
    rng = np.random.default_rng(seed)
    return Batch.from_arrays(rng.uniform(-1, 1, (n, obs)), rng.integers(3, size=n), rng.normal(size=n),
                             np.log(rng.uniform(0.2, 0.5, n)), rng.normal(size=n), rng.normal(size=n))


@pytest.mark.parametrize("epsilon, ent_coef, sizes, arch", [
    (0.0, 0.0, [64], {}), (0.0, 0.05, [64], {}), (0.3, 0.01, [64], {}), (0.3, 0.01, [7], {}),
    # an update's full minibatches then its shorter last one, in the same buffers
    (0.3, 0.01, [64, 7, 64], {}),
    (0.1, 0.01, [300, 100], dict(activation_fn=torch.nn.Tanh)),
    (0.1, 0.01, [4096, 2304], dict(net_arch=(128, 128), critic_arch=None)),  # the reference network, B = 64
])
def test_the_hand_written_gradients_are_autograds_bit_for_bit(epsilon, ent_coef, sizes, arch):
    arch = {"net_arch": (16, 16), "critic_arch": (24, 24), **arch}
    activation = arch.pop("activation_fn", torch.nn.ReLU)
    torch.manual_seed(5)
    ppo = PPOConfig(ent_coef=ent_coef, **arch)
    model = PPO(MixturePolicy, SpacesEnv(OBS_SPACE, ACT_SPACE), n_steps=64, ent_coef=ent_coef, device="cpu",
                policy_kwargs=dict(networks.policy_kwargs(ppo, None), activation_fn=activation))
    policy = model.policy
    policy.epsilon = epsilon
    params = list(policy.optimizer.param_groups[0]["params"])
    coefficients = Coefficients(clip_range=0.2, ent_coef=ent_coef, vf_coef=0.5)
    by_hand = fast_update.MlpGradients.of(policy, params)
    assert by_hand is not None
    for k, n in enumerate(sizes):
        batch = random_batch(n, seed=6 + k)
        expected, expected_figures = autograd_gradients(policy, params, batch, coefficients)
        grads, figures = by_hand(policy, params, batch, coefficients)
        assert len(grads) == len(params)
        for param, grad, reference in zip(params, grads, expected):
            assert grad.shape == param.shape and grad.stride() == param.stride()
            assert torch.equal(grad, reference)
        for mine, reference in zip(figures, expected_figures):
            assert torch.equal(mine, reference)


needs_onednn = pytest.mark.skipif(not fast_update.onednn_available(), reason="this torch has no oneDNN linear kernel")


@needs_onednn
@pytest.mark.parametrize("epsilon, sizes, arch", [
    (0.3, [64, 7], dict(net_arch=(16, 16), critic_arch=(24, 24))),
    (0.1, [4096, 2304], dict(net_arch=(128, 128))),
])
def test_the_onednn_gemms_give_autograds_gradients_to_float_precision(epsilon, sizes, arch):
    robot = learner(seed=5, **arch)
    robot.epsilon = epsilon
    policy = robot.model.policy
    params = list(policy.optimizer.param_groups[0]["params"])
    coefficients = Coefficients(clip_range=0.2, ent_coef=0.01, vf_coef=0.5)
    by_hand = fast_update.MlpGradients.of(policy, params, gemm="onednn")
    for k, n in enumerate(sizes):
        batch = random_batch(n, seed=6 + k)
        expected, expected_figures = autograd_gradients(policy, params, batch, coefficients)
        grads, figures = by_hand(policy, params, batch, coefficients)
        for param, grad, reference in zip(params, grads, expected):
            assert grad.shape == param.shape
            assert torch.allclose(grad, reference, rtol=1e-4, atol=1e-6 * float(reference.abs().max()))
        for mine, reference in zip(figures, expected_figures):
            assert torch.allclose(mine, reference, rtol=1e-5, atol=1e-6)


@needs_onednn
def test_an_update_on_onednn_moves_the_weights_as_the_exact_one_does():
    exact = learner(seed=7, n_epochs=4, batch_size=16)
    exact.epsilon = 0.2
    gather(exact, 40, np.random.default_rng(8))
    batch = exact.batch([0.5], [False])
    onednn = twin(exact)
    before = {k: v.clone() for k, v in exact.model.policy.state_dict().items()}
    np.random.seed(12)
    ppo_update(exact.model, batch)
    np.random.seed(12)
    ppo_update(onednn.model, batch, gemm="onednn")
    after, expected = onednn.model.policy.state_dict(), exact.model.policy.state_dict()
    assert any(not torch.equal(after[key], before[key]) for key in after)
    for key in after:
        assert torch.allclose(after[key], expected[key], atol=1e-6, rtol=1e-5), key


def test_ppo_update_refuses_a_gemm_it_cannot_use():
    robot = learner(seed=7)
    gather(robot, 5, np.random.default_rng(8))
    batch = robot.batch([0.5], [False])
    with pytest.raises(ValueError, match="gemm must be one of torch, onednn, got 'mkl'"):
        ppo_update(robot.model, batch, gemm="mkl")
    config = TrainConfig(name="cnn", robots=1, arena=ArenaSpec(rows=6, cols=6), ppo=PPOConfig(policy="cnn"))
    cnn = create_learners(config)[0]
    gather(cnn, 5, np.random.default_rng(8))
    with pytest.raises(ValueError, match="gemm 'onednn' needs the plain MLP policy"):
        ppo_update(cnn.model, cnn.batch([0.5], [False]), gemm="onednn")


def test_the_private_ops_are_probed_at_the_first_update_not_at_import():
    code = ("import swarm_clean.learn.train\n"
            "from swarm_clean.learn import fast_update\n"
            "print(fast_update.internals.cache_info().misses)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "0"


@pytest.mark.parametrize("ppo", [dict(n_epochs=3, batch_size=8), dict(n_epochs=4, batch_size=7, ent_coef=0.05)])
def test_when_the_probe_fails_the_update_takes_the_public_path_to_the_same_parameters(ppo, monkeypatch):
    fast = learner(seed=7, **ppo)
    fast.epsilon = 0.3
    gather(fast, 20, np.random.default_rng(8))
    batch = fast.batch([0.5], [False])
    public = twin(fast)
    assert fast_update.internals() is not None
    np.random.seed(12)
    ppo_update(fast.model, batch)
    without_private_ops(monkeypatch)
    np.random.seed(12)
    ppo_update(public.model, batch)
    assert public.model._n_updates == fast.model._n_updates
    before = learner(seed=7, **ppo).model.policy.state_dict()
    after, expected = public.model.policy.state_dict(), fast.model.policy.state_dict()
    assert any(not torch.equal(after[key], before[key]) for key in after)  # the public path moved the weights
    for key in after:
        assert torch.allclose(after[key], expected[key], atol=1e-6, rtol=1e-5), key

