"""experiments/policy_shape.py: a trained team's own policy pi, read apart from its epsilon."""

import numpy as np
import pytest
import torch

from swarm_clean.learn.config import PPOConfig, TrainConfig
from swarm_clean.learn.train import train
from swarm_clean.learn.trained import flatten_observation, load_run
from swarm_clean.maps.arena import ArenaSpec


@pytest.fixture(scope="module")
def policy_shape(experiment_script):
    return experiment_script("policy_shape")


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """Two robots after 2 episodes: epsilon still high (0.9 x 0.995), pi already moved by 2 updates."""
    config = TrainConfig(name="tiny", robots=2, arena=ArenaSpec(rows=4, cols=4, dirt="all", obstacles="none"),
                         steps=12, episodes=2, ppo=PPOConfig(n_epochs=2, batch_size=8))
    out = tmp_path_factory.mktemp("shape") / "run"
    train(config, out, progress=False)
    return out


def test_pi_is_the_mixture_with_its_epsilon_taken_out_and_the_policy_is_left_as_it_was(trained, policy_shape):
    import swarm_clean as sc

    policy = load_run(trained).policies[0]
    epsilon = policy.epsilon
    assert 0.5 < epsilon < 0.9
    env = sc.make_env(ArenaSpec(rows=4, cols=4, dirt="all", obstacles="none"), 2, seed=3)
    observation = env.reset().observation[0]
    pi = policy_shape.own_policy(policy, observation)
    with torch.no_grad():
        mixture = policy.model.policy.get_distribution(
            torch.as_tensor(flatten_observation(observation)[None])).distribution.probs[0].numpy()
    assert policy.epsilon == epsilon  # restored
    assert pi.sum() == pytest.approx(1.0) and not np.allclose(pi, 1 / 3)
    np.testing.assert_allclose(mixture, (1 - epsilon) * pi + epsilon / 3, rtol=1e-5)


def test_shape_reads_pi_at_every_robot_step_played(trained, policy_shape, capsys):
    result = policy_shape.shape(str(trained), episodes=2, steps=9)
    assert result["checkpoint"] == "episode_000002" and result["seeds"] == [5000, 5001]
    assert all(1 <= steps <= 9 for steps in result["steps_played"])
    assert 0 < result["forward"] < 1 and 0 < result["entropy"] < np.log(3) and 0 <= result["greedy_turn"] <= 1
    assert policy_shape.main([str(trained), "--steps", "5", "--episodes", "1"]) == 0
    assert "| episode_000002 |" in capsys.readouterr().out


def test_a_folder_without_a_run_is_named_in_one_line(tmp_path, policy_shape, capsys):
    with pytest.raises(SystemExit) as stopped:
        policy_shape.main([str(tmp_path)])
    assert stopped.value.code == 2 and "not a run folder (no config.yaml)" in capsys.readouterr().err
