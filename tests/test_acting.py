"""Acting for the team: one batched forward pass is every robot's SB3 distribution and value, sampled reproducibly."""

import numpy as np
import torch

from swarm_clean.learn.acting import TeamActor
from swarm_clean.learn.config import PPOConfig
from swarm_clean.learn.learner import RobotLearner
from tests.test_update import ACT_SPACE, gather, learner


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
    actor = TeamActor([r.model.policy for r in robots])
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
    actor = TeamActor([r.model.policy for r in robots])
    observations = np.random.default_rng(2).uniform(-1, 1, (2, 4, 5)).astype(np.float32)
    assert_actor_matches_sb3(actor, robots, observations)


def test_acting_samples_the_distribution_reproducibly_with_its_log_probability():
    robot = learner(seed=2)
    robot.epsilon = 0.2
    actor = TeamActor([robot.model.policy])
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
    robot = RobotLearner.create(flat_observation_space(env), ACT_SPACE, PPOConfig(policy="multi_encoder"),
                                     layout)
    robot.epsilon = 0.2
    actor = TeamActor([robot.model.policy])
    observation = flatten_observation(env.reset().observation[0])[None, None]  # 1 robot, 1 arena
    with torch.no_grad():
        expected = robot.model.policy.get_distribution(torch.as_tensor(observation[0])).distribution.probs.numpy()
        value = robot.model.policy.predict_values(torch.as_tensor(observation[0])).numpy()[:, 0]
    assert np.allclose(actor.probabilities(observation)[0], expected, atol=1e-6)
    assert np.allclose(actor.values(observation)[0], value, atol=1e-5)
