"""Lean PPO: its update equals SB3's PPO.train(), its batched acting is the SB3 policy's distribution."""

import io

import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer

from swarm_clean.learn import ippo, lean_ppo
from swarm_clean.learn.config import PPOConfig, TrainConfig
from swarm_clean.maps.arena import ArenaSpec

OBS_SPACE = spaces.Box(-1.0, 1.0, shape=(5,), dtype=np.float32)
ACT_SPACE = spaces.Discrete(3)


def learner(seed=0, **ppo):
    torch.manual_seed(seed)
    return ippo.RobotLearner.create(OBS_SPACE, ACT_SPACE, PPOConfig(**ppo))


def twin(robot):
    """A second learner with the same weights and optimiser state, through SB3's own save/load."""
    data = io.BytesIO()
    robot.save(data)
    data.seek(0)
    copy = ippo.RobotLearner(PPO.load(data, device="cpu"))
    copy.epsilon = robot.epsilon
    return copy


def gather(robot, n, rng):
    """n transitions in one arena, acted by the lean actor, with random rewards; returns the observations."""
    actor = lean_ppo.TeamActor([robot.model.policy])
    observations = rng.uniform(-1, 1, (n + 1, 1, 1, robot.model.observation_space.shape[0])).astype(np.float32)
    for t in range(n):
        actions, values, log_probs = actor.act(observations[t])
        robot.store(0, observations[t, 0, 0], int(actions[0, 0]), float(values[0, 0]), float(log_probs[0, 0]),
                    episode_start=(t == 0))
        robot.reward(0, float(rng.normal()))
    return observations


def sb3_buffer(robot, terminated):
    """The same transitions in SB3's RolloutBuffer, returns and advantages by SB3."""
    model, t = robot.model, robot._arenas[0]
    buffer = RolloutBuffer(len(t.rewards), model.observation_space, model.action_space, device="cpu",
                           gae_lambda=model.gae_lambda, gamma=model.gamma, n_envs=1)
    for obs, action, reward, start, value, log_prob in zip(t.observations, t.actions, t.rewards, t.episode_starts,
                                                           t.values, t.log_probs):
        buffer.add(obs[None], np.array([action]), np.array([reward]), np.array([start]), torch.tensor([value]),
                   torch.tensor([log_prob]))
    return buffer


def test_the_torch_this_project_pins_has_the_internals_of_the_fast_update():
    assert lean_ppo.PRIVATE_OPS, "lean_ppo.update fell back to the public (slower) path on this torch"


@pytest.mark.parametrize("ppo, epsilon, terminated, path", [
    (dict(n_epochs=3, batch_size=8), 0.0, False, "by hand"),
    (dict(n_epochs=4, batch_size=7, ent_coef=0.05, target_kl=0.002), 0.4, True, "by hand"),
    (dict(n_epochs=1, batch_size=64), 0.1, False, "by hand"),  # one transition: run 4's per-step update
    # the autograd path, which policies with their own features extractor take
    (dict(n_epochs=4, batch_size=7, ent_coef=0.05, target_kl=0.002), 0.4, True, "autograd"),
    # a torch without the internals the fast path calls: SB3's public calls
    (dict(n_epochs=4, batch_size=7, ent_coef=0.05, target_kl=0.002), 0.4, True, "public"),
    (dict(n_epochs=1, batch_size=64), 0.1, False, "public"),
])
def test_the_lean_update_gives_the_parameters_of_sb3_train(ppo, epsilon, terminated, path, monkeypatch):
    if path == "autograd":
        monkeypatch.setattr(lean_ppo._MlpGradients, "of", classmethod(lambda cls, policy, params: None))
    if path == "public":
        monkeypatch.setattr(lean_ppo, "PRIVATE_OPS", False)
        monkeypatch.setattr(lean_ppo, "adam", None)  # the fast path's call would fail
    n = 1 if ppo["batch_size"] == 64 else 20
    lean = learner(seed=3, **ppo)
    lean.epsilon = epsilon
    rng = np.random.default_rng(4)
    observations = gather(lean, n, rng)
    reference = twin(lean)
    last_value = float(lean_ppo.TeamActor([lean.model.policy]).values(observations[n])[0, 0])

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
    lean = ippo.create_learners(config)[0]
    lean.epsilon = 0.2
    assert lean_ppo._MlpGradients.of(lean.model.policy, list(lean.model.policy.parameters())) is None
    observations = gather(lean, 20, np.random.default_rng(4))
    reference = twin(lean)
    last_value = float(lean_ppo.TeamActor([lean.model.policy]).values(observations[20])[0, 0])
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


@pytest.mark.parametrize("epsilon, ent_coef, n", [(0.0, 0.0, 64), (0.0, 0.05, 64), (0.3, 0.01, 64), (0.3, 0.01, 7)])
def test_the_hand_written_gradients_are_autograds(epsilon, ent_coef, n):
    robot = learner(seed=5, ent_coef=ent_coef, net_arch=(16, 16), critic_arch=(24, 24))
    robot.epsilon = epsilon
    policy = robot.model.policy
    params = list(policy.optimizer.param_groups[0]["params"])
    rng = np.random.default_rng(6)
    batch = lean_ppo.Batch.from_arrays(rng.uniform(-1, 1, (n, 5)), rng.integers(3, size=n), rng.normal(size=n),
                                       np.log(rng.uniform(0.2, 0.5, n)), rng.normal(size=n), rng.normal(size=n))
    coefficients = lean_ppo._Coefficients(clip_range=0.2, ent_coef=ent_coef, vf_coef=0.5)
    by_hand = lean_ppo._MlpGradients.of(policy, params)
    assert by_hand is not None
    expected, expected_figures = lean_ppo._autograd_step(policy, params, batch, coefficients)
    grads, figures = by_hand(policy, params, batch, coefficients)
    assert len(grads) == len(params)
    for param, grad, reference in zip(params, grads, expected):
        assert grad.shape == param.shape
        assert torch.allclose(grad, reference, rtol=1e-6, atol=1e-9)
    for mine, reference in zip(figures, expected_figures):
        assert torch.allclose(mine, reference, rtol=1e-6, atol=1e-9)


def assert_actor_matches_sb3(actor, robots, observations):
    """The team actor's probabilities and values are each robot's SB3 distribution and critic value."""
    probs, values = actor.probabilities(observations), actor.values(observations)
    for i, robot in enumerate(robots):
        obs = torch.as_tensor(observations[i])
        with torch.no_grad():
            expected = robot.model.policy.get_distribution(obs).distribution.probs.numpy()
            expected_values = robot.model.policy.predict_values(obs).numpy()[:, 0]
        assert np.allclose(probs[i], expected, atol=1e-6)
        assert np.allclose(values[i], expected_values, atol=1e-5)


def test_the_team_actor_is_each_robots_sb3_distribution_and_value():
    robots = [learner(seed=s) for s in (0, 1)]
    robots[1].epsilon = 0.3
    actor = lean_ppo.TeamActor([r.model.policy for r in robots])
    observations = np.random.default_rng(0).uniform(-1, 1, (2, 3, 5)).astype(np.float32)  # 2 robots, 3 arenas

    def check():
        assert_actor_matches_sb3(actor, robots, observations)

    check()
    probs_before = actor.probabilities(observations)[0]
    gather(robots[0], 16, np.random.default_rng(1))
    robots[0].update([0.0], [False])
    assert np.allclose(actor.probabilities(observations)[0], probs_before)  # the mirror holds the old weights
    actor.sync(0)
    assert not np.allclose(actor.probabilities(observations)[0], probs_before)  # sync picks up the update
    check()


def test_the_team_actor_runs_a_critic_wider_than_the_actor():
    robots = [learner(seed=s, net_arch=(16, 16), critic_arch=(32, 32)) for s in (3, 4)]
    actor = lean_ppo.TeamActor([r.model.policy for r in robots])
    observations = np.random.default_rng(2).uniform(-1, 1, (2, 4, 5)).astype(np.float32)
    assert_actor_matches_sb3(actor, robots, observations)


def test_acting_samples_the_distribution_reproducibly_with_its_log_probability():
    robot = learner(seed=2)
    robot.epsilon = 0.2
    actor = lean_ppo.TeamActor([robot.model.policy])
    observation = np.full((1, 20000, 5), 0.4, dtype=np.float32)
    np.random.seed(5)
    actions, _, log_probs = actor.act(observation)
    np.random.seed(5)
    again, _, _ = actor.act(observation)
    assert np.array_equal(actions, again)
    probs = actor.probabilities(observation[:, :1])[0, 0]
    frequencies = np.bincount(actions[0], minlength=3) / actions.size
    assert np.allclose(frequencies, probs, atol=0.015), (frequencies, probs)
    assert np.allclose(log_probs[0, :3], np.log(probs[actions[0, :3]]))
    _, sb3_log_prob, _ = robot.model.policy.evaluate_actions(torch.as_tensor(observation[0, :3]),
                                                             torch.as_tensor(actions[0, :3]))
    assert np.allclose(log_probs[0, :3], sb3_log_prob.detach().numpy(), atol=1e-6)


def test_policies_with_their_own_extractor_act_through_torch_with_sb3s_distribution():
    import swarm_clean as sc
    from swarm_clean.maps import rooms
    from swarm_clean.task.observations import flat_entries, flat_observation_space, flatten_observation

    env = sc.make_env(rooms.generate(1, 0), 1, battery=sc.BatteryConfig(), lidar=sc.LidarConfig(beams=36),
                      patch_radius=5, seed=0)
    layout = flat_entries(env.observation_spec()[0])
    torch.manual_seed(0)
    robot = ippo.RobotLearner.create(flat_observation_space(env), ACT_SPACE, PPOConfig(policy="multi_encoder"),
                                     layout)
    robot.epsilon = 0.2
    actor = lean_ppo.TeamActor([robot.model.policy])
    observation = flatten_observation(env.reset().observation[0])[None, None]  # 1 robot, 1 arena
    with torch.no_grad():
        expected = robot.model.policy.get_distribution(torch.as_tensor(observation[0])).distribution.probs.numpy()
        value = robot.model.policy.predict_values(torch.as_tensor(observation[0])).numpy()[:, 0]
    assert np.allclose(actor.probabilities(observation)[0], expected, atol=1e-6)
    assert np.allclose(actor.values(observation)[0], value, atol=1e-5)
