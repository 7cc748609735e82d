"""update_min: no update on a handful of transitions; what waits is learned from later, exactly, and resumes exactly."""

import numpy as np
import pytest

from swarm_clean.learn import learner as learner_module
from swarm_clean.learn.config import PPOConfig, TrainConfig
from swarm_clean.learn.learner import RobotLearner
from swarm_clean.learn.train import train
from swarm_clean.runs.folder import RunDir
from tests.test_batched_training import _comparable, _weights, tiles_config


def _sizes(monkeypatch) -> list[int]:
    """The transitions of every PPO update from here on."""
    sizes, real = [], learner_module.ppo_update
    monkeypatch.setattr(learner_module, "ppo_update", lambda model, batch: (sizes.append(len(batch.actions)),
                                                                           real(model, batch)))
    return sizes


def test_without_update_min_a_round_ends_with_an_update_on_its_last_few_steps(tmp_path, monkeypatch):
    sizes = _sizes(monkeypatch)
    train(tiles_config(update="every:5", episodes=3), tmp_path / "run", progress=False)
    # 3 arenas x 12 steps in chunks of 5: 15, 15, then the last 2 steps (6 transitions) per robot
    assert sizes == [15, 15, 15, 15, 6, 6]


def test_update_min_lets_no_update_take_fewer_transitions(tmp_path, monkeypatch):
    sizes = _sizes(monkeypatch)
    summary = train(tiles_config(update="every:5", episodes=6, update_min=25), tmp_path / "run", progress=False)
    # round 1: 15 waits for 30 (an update), its last 6 are held; round 2: 6 + 15 wait for 6 + 15 + 15
    assert sizes == [30, 30, 36, 36] and min(sizes) >= 25
    assert summary["transitions_held"] == 2 * 6  # round 2's last steps wait for a round that never comes
    assert summary["env_steps"] == 6 * 12


def test_a_held_trajectory_keeps_the_advantages_it_had_when_it_was_held():
    learner = RobotLearner.create(*_spaces(), PPOConfig(batch_size=8))
    other = RobotLearner.create(*_spaces(), PPOConfig(batch_size=8))
    rng = np.random.default_rng(0)
    for target in (learner, other):
        generator = np.random.default_rng(1)
        for trajectory, n in ((0, 5), (1, 3)):
            target.store_segment(trajectory, generator.random((n, 4)).astype(np.float32), generator.integers(0, 3, n),
                                 generator.random(n).astype(np.float32), -generator.random(n).astype(np.float32),
                                 generator.normal(size=n), episode_start=True)
    last_values, terminated = np.array([0.7, -0.2]), np.array([False, True])
    now = learner.batch(last_values, terminated)
    other.hold(last_values, terminated)
    assert other.pending() == 8
    later = other.batch(rng.random(2), np.array([True, False]))  # the held ones keep their own bootstrap
    for a, b in zip(now, later):
        assert np.array_equal(a.numpy(), b.numpy())


def test_held_transitions_are_saved_with_the_learner(tmp_path):
    learner = RobotLearner.create(*_spaces(), PPOConfig(batch_size=8))
    learner.store_segment(3, np.ones((2, 4), np.float32), np.array([1, 2]), np.zeros(2, np.float32),
                          np.full(2, -1.1, np.float32), np.array([0.5, -1.0]), episode_start=False)
    learner.hold(np.arange(4.0), np.zeros(4, bool))
    learner.save(tmp_path / "robot.zip")
    assert not hasattr(learner.model, "held_transitions")
    loaded = RobotLearner.load(tmp_path / "robot.zip")
    assert loaded.pending() == 2
    for a, b in zip(learner.batch([], []), loaded.batch([], [])):
        assert np.array_equal(a.numpy(), b.numpy())


@pytest.mark.parametrize("changes", [{}, {"sharing": "shared",
                                          "ppo": PPOConfig(n_epochs=2, batch_size=8, normalize_reward=True)}])
def test_a_run_that_holds_transitions_across_a_checkpoint_resumes_exactly(tmp_path, changes):
    config = dict(update="every:5", update_min=20, **changes)
    train(tiles_config(**config), tmp_path / "straight", progress=False)
    train(tiles_config(episodes=3, **config), tmp_path / "resumed", progress=False)  # ends holding round 1's tail
    train(tiles_config(**config), tmp_path / "resumed", resume=True, progress=False)
    assert _comparable(RunDir(tmp_path / "resumed").read_metrics()) == \
        _comparable(RunDir(tmp_path / "straight").read_metrics())
    assert _weights(tmp_path / "resumed") == _weights(tmp_path / "straight")


def test_a_negative_update_min_is_refused_in_one_line():
    with pytest.raises(ValueError, match="update_min") as error:
        TrainConfig(update_min=-1)
    assert "\n" not in str(error.value)


def _spaces():
    import gymnasium

    return gymnasium.spaces.Box(-1.0, 1.0, (4,), np.float32), gymnasium.spaces.Discrete(3)


def test_a_shared_learner_saves_its_held_transitions_once(tmp_path):
    config = dict(update="every:5", update_min=20, sharing="shared", episodes=3)
    train(tiles_config(**config), tmp_path / "run", progress=False)
    checkpoint = RunDir(tmp_path / "run").latest_checkpoint()
    sizes = [path.stat().st_size for path in sorted(checkpoint.glob("robot_*.zip"))]
    assert sizes[0] > sizes[1]  # robot 0's zip holds round 1's tail
    assert RobotLearner.load(checkpoint / "robot_0.zip").pending() == 2 * 6
    assert RobotLearner.load(checkpoint / "robot_1.zip").pending() == 0
