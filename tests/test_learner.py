"""A robot's learner: its SB3 parts, the transitions it stores, its GAE batch and update, save and load."""

import numpy as np
import pytest
import torch
from gymnasium import spaces

from swarm_clean.learn.acting import TeamActor
from swarm_clean.learn.config import PPOConfig
from swarm_clean.learn.learner import RobotLearner

OBS_SPACE = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
ACT_SPACE = spaces.Discrete(3)

def learner(seed=0, **ppo):
    torch.manual_seed(seed)
    return RobotLearner.create(OBS_SPACE, ACT_SPACE, PPOConfig(**ppo))


def gather(learner, n, rng, reward=1.0):
    actor = TeamActor([learner.model.policy])
    for t in range(n):
        observation = rng.uniform(-1, 1, (1, 1, 4)).astype(np.float32)
        actions, values, log_probs = actor.act(observation)
        learner.store(0, observation[0, 0], int(actions[0, 0]), float(values[0, 0]), float(log_probs[0, 0]),
                      episode_start=(t == 0))
        learner.reward(0, reward)


def value(learner, observation):
    with torch.no_grad():
        return float(learner.model.policy.predict_values(torch.as_tensor(observation[None])))


def test_truncated_rollouts_bootstrap_from_the_last_value_and_terminal_ones_do_not():
    robot = learner()
    rng = np.random.default_rng(0)
    gather(robot, 5, rng, reward=2.0)
    last = np.full(4, 0.5, dtype=np.float32)
    truncated = robot.batch([value(robot, last)], terminated=[False])
    terminated = robot.batch([value(robot, last)], terminated=[True])
    gamma = robot.model.gamma
    assert float(truncated.returns[-1]) == pytest.approx(2.0 + gamma * value(robot, last), rel=1e-5)
    assert float(terminated.returns[-1]) == pytest.approx(2.0, rel=1e-5)
    assert len(truncated.actions) == 5  # exactly the transitions gathered


def test_an_update_trains_the_critic():
    robot = learner(n_epochs=20, batch_size=16)
    rng = np.random.default_rng(1)
    gather(robot, 64, rng, reward=1.0)
    last = np.zeros(4, dtype=np.float32)
    batch = robot.batch([0.0], terminated=[True])
    observations, targets = batch.observations, batch.returns
    critic_before = [p.detach().clone() for p in robot.model.policy.mlp_extractor.value_net.parameters()]

    def value_loss():
        with torch.no_grad():
            return float(((robot.model.policy.predict_values(observations).flatten() - targets) ** 2).mean())

    before = value_loss()
    robot.update([0.0], terminated=[True])
    assert value_loss() < 0.9 * before  # the reference's critic never moved (REFERENCE.md §1)
    assert any(not torch.equal(a, b) for a, b in zip(critic_before, robot.model.policy.mlp_extractor.value_net.parameters()))
    assert robot.pending() == 0


def test_epsilon_mixture_is_the_distribution_acted_from_and_updated_on():
    robot = learner()
    observation = torch.zeros(1, 4)
    policy = robot.model.policy
    pure = policy.get_distribution(observation).distribution.probs
    robot.epsilon = 0.6
    mixed = policy.get_distribution(observation).distribution.probs
    assert torch.allclose(mixed, 0.4 * pure + 0.2)
    # evaluate_actions (PPO's ratio) uses the same mixture as acting, so the first-epoch ratio is 1.
    actions = torch.arange(3)
    _, log_prob, _ = policy.evaluate_actions(observation.repeat(3, 1), actions)
    assert torch.allclose(log_prob.exp(), mixed[0])


def test_save_and_load_keep_the_policy_and_the_optimiser(tmp_path):
    robot = learner()
    rng = np.random.default_rng(2)
    gather(robot, 16, rng)
    robot.update([0.0], terminated=[False])
    robot.save(tmp_path / "robot.zip")
    loaded = RobotLearner.load(tmp_path / "robot.zip")
    observation = np.full(4, 0.3, dtype=np.float32)
    assert value(loaded, observation) == pytest.approx(value(robot, observation))
    state, loaded_state = robot.model.policy.optimizer.state_dict(), loaded.model.policy.optimizer.state_dict()
    assert torch.equal(state["state"][0]["exp_avg"], loaded_state["state"][0]["exp_avg"])
    assert loaded.epsilon == 0.0


def test_normalize_reward_scales_by_the_running_return_std_and_is_saved_with_the_model(tmp_path):
    from stable_baselines3.common.running_mean_std import RunningMeanStd

    robot = learner(normalize_reward=True, gamma=0.5)
    scaler = robot.model.reward_scaler
    # Returns run on along a trajectory, restart where an episode starts, and carry into the next update.
    assert scaler.returns_of(7, np.array([1.0, 1.0, 2.0]), np.array([True, False, True])).tolist() == [1.0, 1.5, 2.0]
    assert scaler.returns_of(7, np.array([4.0]), np.array([False])).tolist() == [5.0]
    scaler.returns.clear()
    gather(robot, 16, np.random.default_rng(2), reward=3.0)
    batch = robot.batch([0.0], terminated=[True])
    expected = RunningMeanStd(shape=())
    expected.update(np.array([3.0 * sum(0.5 ** j for j in range(k + 1)) for k in range(16)]))
    assert scaler.rms.var == pytest.approx(expected.var) and scaler.rms.count == pytest.approx(expected.count)
    # The last transition is terminal: its return is its (scaled) reward alone.
    assert float(batch.returns[-1]) == pytest.approx(3.0 / np.sqrt(expected.var + 1e-8), rel=1e-5)
    assert 3.0 / np.sqrt(expected.var + 1e-8) != pytest.approx(3.0)
    robot.update([0.0], terminated=[True])
    robot.save(tmp_path / "robot.zip")
    loaded = RobotLearner.load(tmp_path / "robot.zip").model.reward_scaler
    assert (loaded.rms.count, loaded.rms.var, loaded.gamma) == (scaler.rms.count, scaler.rms.var, 0.5)
    assert not hasattr(learner().model, "reward_scaler")
