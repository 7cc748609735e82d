"""Imitation from a planner: expert episodes, the expert memory, and behaviour cloning of the actor."""

import numpy as np
import pytest
import torch

from swarm_clean.analysis.evaluate import run_episode
from swarm_clean.learn import config as config_module
from swarm_clean.learn import imitation
from swarm_clean.learn.config import ImitationConfig, PPOConfig, TrainConfig
from swarm_clean.learn.learner import create_learners
from swarm_clean.learn.train import train
from swarm_clean.maps.arena import ArenaSpec
from swarm_clean.policies.baselines import GrassfirePolicy


def small_floor(**changes):
    """1 robot on a 3 x 3 all-dirty floor: its 5 x 5 patch shows the whole floor, so the expert can be copied."""
    values = dict(name="imitate", robots=1, arena=ArenaSpec(rows=3, cols=3, dirt="all", obstacles="none"), steps=30,
                  episodes=1, epsilon=None, ppo=PPOConfig(learning_rate=1e-3, batch_size=32))
    values.update(changes)
    return TrainConfig(**values)


def test_every_configured_expert_exists():
    assert set(imitation.EXPERTS) == set(config_module.EXPERTS)


def test_an_expert_episode_records_what_the_expert_did_from_the_learners_observations():
    config = small_floor(robots=2, arena=ArenaSpec(rows=4, cols=4))
    stats, observations, actions = imitation.expert_episode(config.make_env(seed=3), imitation.make_experts(
        "grassfire", 2))
    replay = run_episode(config.make_env(seed=3), [GrassfirePolicy(), GrassfirePolicy()])
    assert stats["steps"] == replay.steps == len(actions[0]) == len(actions[1])
    assert stats["cleaned_per_robot"] == replay.stats["cleaned_per_robot"]
    assert observations[0].shape == (stats["steps"], 2 + 2 + 8 + 25) and observations[0].dtype == np.float32
    assert set(np.concatenate(actions)) <= {0, 1, 2}


def test_a_return_expert_cleans_and_docks_and_needs_a_battery():
    from swarm_clean.maps import rooms

    config = small_floor(arena=rooms.generate(0, 3), battery={}, steps=200)
    stats, observations, actions = imitation.expert_episode(config.make_env(seed=1), imitation.make_experts(
        "grassfire+return", 1))
    assert stats["battery"]["returned"] == [True] and stats["dirty_remaining"] == 0
    assert len(actions[0]) == stats["steps"] < 200
    assert small_floor(imitation={"expert": "boustrophedon+return"}, battery={}).imitation.expert == \
        "boustrophedon+return"
    with pytest.raises(ValueError, match="battery"):
        small_floor(imitation={"expert": "grassfire+return"})


def test_the_memory_keeps_the_newest_pairs():
    memory = imitation.ExpertMemory(5)
    memory.add(np.arange(8, dtype=np.float32).reshape(4, 2), np.arange(4))
    memory.add(np.full((3, 2), 9, dtype=np.float32), np.array([7, 8, 9]))
    assert len(memory) == 5
    np.testing.assert_array_equal(memory.actions, [2, 3, 7, 8, 9])
    restored = imitation.ExpertMemory(**memory.state())
    np.testing.assert_array_equal(restored.observations, memory.observations)


def test_cloning_drives_the_actors_agreement_with_a_fixed_expert_above_90_percent():
    config = small_floor()
    torch.manual_seed(0)
    np.random.seed(0)
    policy = create_learners(config)[0].model.policy
    memory = imitation.ExpertMemory(ImitationConfig().memory)
    critic = [p.detach().clone() for p in policy.value_net.parameters()]
    agreements = []
    for episode in range(1, 21):
        _, observations, actions = imitation.expert_episode(config.make_env(seed=episode),
                                                            imitation.make_experts("grassfire", 1))
        result = imitation.clone(policy, memory, observations[0], actions[0], epochs=4, batch_size=32,
                                 max_grad_norm=0.5)
        agreements.append(result["expert_agreement"])
    assert np.mean(agreements[:3]) < 0.8
    assert np.mean(agreements[-5:]) > 0.9  # measured on each episode's states before training on them
    assert all(torch.equal(a, b) for a, b in zip(critic, policy.value_net.parameters()))


@pytest.mark.parametrize("values, named", [
    ({"imitation": {"expert": "astar"}}, "imitation.expert"),
    ({"imitation": {"episodes": -1}}, "imitation.episodes"),
    ({"imitation": {"mix": 1.5}}, "imitation.mix"),
    ({"imitation": {"rate": 0.1}}, "rate"),
    ({"imitation": {}, "observation": "paper"}, "imitation"),
    ({"sharing": "central"}, "sharing"),
])
def test_bad_imitation_and_sharing_keys_are_named(values, named):
    with pytest.raises(ValueError, match=named.replace(".", r"\.")):
        TrainConfig.from_dict(values)


def test_imitation_episodes_are_the_first_k_then_a_seeded_mix():
    schedule = ImitationConfig(episodes=3, mix=0.25)
    chosen = [e for e in range(1, 401) if schedule.is_imitation_episode(e, seed=7)]
    assert chosen[:3] == [1, 2, 3]
    assert 0.15 < (len(chosen) - 3) / 397 < 0.35
    assert chosen == [e for e in range(1, 401) if schedule.is_imitation_episode(e, seed=7)]
    assert [e for e in range(1, 50) if ImitationConfig(episodes=2).is_imitation_episode(e, seed=7)] == [1, 2]


def comparable(rows):
    """Metrics rows without wall time."""
    return [{k: v for k, v in r.items() if k != "wall_time"} for r in rows]


def test_training_with_imitation_logs_the_actors_rising_agreement_in_metrics(tmp_path):
    from swarm_clean.runs.folder import RunDir

    config = small_floor(episodes=22, imitation=ImitationConfig(expert="grassfire", episodes=20))
    train(config, tmp_path / "run", progress=False)
    rows = RunDir(tmp_path / "run").read_metrics()
    assert [r["imitation"] for r in rows] == [1] * 20 + [0, 0]
    agreement = [r["expert_agreement"] for r in rows[:20]]
    assert np.mean(agreement[:3]) < 0.8 and np.mean(agreement[-5:]) > 0.9
    assert all(r["expert_agreement"] is None and r["imitation_loss"] is None for r in rows[20:])
    assert rows[-1]["steps"] <= 30


@pytest.mark.parametrize("sharing", ["independent", "shared"])
def test_a_run_with_imitation_resumes_exactly(sharing, tmp_path):
    from swarm_clean.runs.folder import RunDir

    schedule = ImitationConfig(episodes=1, mix=0.5)
    config = small_floor(robots=2, arena=ArenaSpec(rows=4, cols=4), steps=12, episodes=6, imitation=schedule,
                         sharing=sharing, checkpoint_every=1)
    chosen = [e for e in range(1, 7) if schedule.is_imitation_episode(e, config.seed)]
    assert any(e > 3 for e in chosen) and len(chosen) < 6  # imitation after the split, and PPO too
    train(config, tmp_path / "whole", progress=False)
    train(small_floor(robots=2, arena=ArenaSpec(rows=4, cols=4), steps=12, episodes=3, imitation=schedule,
                      sharing=sharing, checkpoint_every=1), tmp_path / "split", progress=False)
    train(config, tmp_path / "split", resume=True, progress=False)
    whole, split = RunDir(tmp_path / "whole").read_metrics(), RunDir(tmp_path / "split").read_metrics()
    assert [r["imitation"] for r in whole if r["robot"] == 0] == [int(e in chosen) for e in range(1, 7)]
    assert comparable(split) == comparable(whole)
