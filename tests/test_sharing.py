"""Parameter sharing: one network and optimiser for the team, each robot acting on its own observation."""

import numpy as np
import pytest
import torch

from swarm_clean.learn.acting import TeamActor
from swarm_clean.learn.checkpoints import load_checkpoint
from swarm_clean.learn.config import PPOConfig, RelationalConfig, TrainConfig
from swarm_clean.learn.learner import create_learners
from swarm_clean.learn.train import train
from swarm_clean.learn.trained import load_run
from swarm_clean.maps.arena import ArenaSpec
from swarm_clean.runs.folder import RunDir
from swarm_clean.task.observations import flatten_observation

POLICY_TYPES = ("mlp", "cnn", "relational")
SMALL = dict(conv_channels=(4, 8), relational=RelationalConfig(blocks=1, heads=2, width=16), n_epochs=1, batch_size=8)


def config_for(policy, sharing, **changes):
    values = dict(name=f"{policy}_{sharing}", robots=3, arena=ArenaSpec(rows=5, cols=5), steps=8, episodes=2,
                  update="every:4", checkpoint_every=1, sharing=sharing, ppo=PPOConfig(policy=policy, **SMALL))
    values.update(changes)
    return TrainConfig(**values)


def team_observations(config, steps=6):
    """(steps, robots, 1 arena, obs) flat observations of the team over a few random steps."""
    env = config.make_env(seed=4)
    rng = np.random.default_rng(4)
    timestep, gathered = env.reset(), []
    for _ in range(steps):
        gathered.append(np.stack([flatten_observation(o) for o in timestep.observation])[:, None])
        timestep = env.step(rng.integers(0, 3, config.robots))
    return gathered


@pytest.mark.parametrize("policy", POLICY_TYPES)
def test_shared_and_independent_learners_act_alike_for_the_same_weights(policy):
    torch.manual_seed(0)
    independent = create_learners(config_for(policy, "independent"))
    shared = create_learners(config_for(policy, "shared"))
    assert len({id(learner) for learner in shared}) == 1 and len({id(learner) for learner in independent}) == 3
    weights = shared[0].model.policy.state_dict()
    for learner in independent:
        learner.model.policy.load_state_dict(weights)
    independent_actor = TeamActor([learner.model.policy for learner in independent])
    shared_actor = TeamActor([learner.model.policy for learner in shared])
    for observations in team_observations(config_for(policy, "shared")):
        np.testing.assert_allclose(shared_actor.probabilities(observations),
                                   independent_actor.probabilities(observations), rtol=1e-5, atol=1e-6)
        np.random.seed(1)
        actions, values, _ = independent_actor.act(observations)
        np.random.seed(1)
        shared_actions, shared_values, _ = shared_actor.act(observations)
        np.testing.assert_array_equal(shared_actions, actions)
        np.testing.assert_allclose(shared_values, values, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("policy", POLICY_TYPES)
def test_a_shared_network_learns_from_every_robots_transitions_and_saves_once_per_robot(policy, tmp_path):
    config = config_for(policy, "shared")
    summary = train(config, tmp_path / "run", progress=False)
    run = RunDir(tmp_path / "run")
    checkpoint = run.latest_checkpoint()
    learners, _ = load_checkpoint(run, checkpoint, 3, shared=True)
    assert len({id(learner) for learner in learners}) == 1
    # 2 episodes x up to 8 steps x 3 robots: all of them went into the one network's updates
    assert learners[0].model.num_timesteps == 3 * summary["env_steps"]
    trained = load_run(tmp_path / "run", deterministic=True)
    observation = team_observations(config, steps=1)[0][0, 0]
    with torch.no_grad():
        probs = [p.model.policy.get_distribution(torch.as_tensor(observation[None])).distribution.probs
                 for p in trained.policies]
    assert all(torch.equal(probs[0], p) for p in probs[1:])  # every robot drives with the same network


def test_a_shared_run_resumes_exactly(tmp_path):
    config = config_for("relational", "shared", episodes=3)
    train(config, tmp_path / "whole", progress=False)
    train(config_for("relational", "shared", episodes=2), tmp_path / "split", progress=False)
    train(config, tmp_path / "split", resume=True, progress=False)
    def comparable(rows):
        return [{k: v for k, v in r.items() if k != "wall_time"} for r in rows]

    split, whole = RunDir(tmp_path / "split").read_metrics(), RunDir(tmp_path / "whole").read_metrics()
    assert comparable(split) == comparable(whole)


@pytest.mark.parametrize("policy", ["mlp", "relational"])
def test_a_shared_run_drives_a_team_of_any_size_and_an_independent_one_asks_for_a_robot(policy, tmp_path, capsys):
    from swarm_clean.analysis.registry import load_team
    from swarm_clean.interfaces.cli import main

    for sharing in ("shared", "independent"):
        train(config_for(policy, sharing, robots=2, episodes=1), tmp_path / sharing, progress=False)
    team = load_team(f"ppo:{tmp_path / 'shared'}", 5)
    assert len(team) == 5 and len({id(p) for p in team}) == 5  # each robot samples on its own
    capsys.readouterr()
    assert main(["evaluate", "--policy", f"ppo:{tmp_path / 'shared'}", "--robots", "4", "--arena", "6x6",
                 "--episodes", "1", "--max-steps", "5"]) == 0
    assert "4 robot" in capsys.readouterr().out
    with pytest.raises(ValueError, match="has no robot 2; use ppo:.*@K"):
        load_team(f"ppo:{tmp_path / 'independent'}", 3)
