"""MAPPO's centralised critic (ppo.critic: central): the critic reads the arena's global state, the actor does not."""

import dataclasses
import io

import gymnasium
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO

import swarm_clean as sc
from swarm_clean.analysis.evaluate import evaluate
from swarm_clean.learn import fast_update
from swarm_clean.learn.acting import TeamActor
from swarm_clean.learn.config import PPOConfig, TrainConfig
from swarm_clean.learn.learner import RobotLearner, create_learners
from swarm_clean.learn.loss import Batch, Coefficients, autograd_gradients
from swarm_clean.learn.train import train
from swarm_clean.task.batch import episode_seed
from swarm_clean.task.observations import global_state
from tests.test_acting import assert_actor_matches_sb3

OBS, STATE = 5, 4  # the robot's observation, then its arena's state
SPACE = gymnasium.spaces.Box(-1.0, 1.0, (OBS + STATE,), np.float32)


def central(seed=0, **ppo):
    torch.manual_seed(seed)
    return RobotLearner.create(SPACE, gymnasium.spaces.Discrete(3), PPOConfig(**ppo), actor_inputs=OBS)


def test_the_actor_ignores_the_state_and_the_critic_reads_it():
    policy = central(net_arch=(16, 16)).model.policy
    x = torch.as_tensor(np.random.default_rng(0).uniform(-1, 1, (6, OBS + STATE)), dtype=torch.float32)
    y = x.clone()
    y[:, OBS:] = -y[:, OBS:]  # another global state, the same observations
    with torch.no_grad():
        assert torch.equal(policy.get_distribution(x).distribution.probs, policy.get_distribution(y).distribution.probs)
        assert not torch.allclose(policy.predict_values(x), policy.predict_values(y))
        # The actor acts from the observation alone (a trained team in an env without the state).
        assert torch.equal(policy.get_distribution(x[:, :OBS]).distribution.probs,
                           policy.get_distribution(x).distribution.probs)


def test_the_team_actor_and_the_hand_written_gradients_handle_the_split():
    robots = [central(seed=s, net_arch=(16, 16), critic_arch=(24, 24)) for s in (1, 2)]
    actor = TeamActor([r.model.policy for r in robots])
    assert_actor_matches_sb3(actor, robots, np.random.default_rng(3).uniform(-1, 1, (2, 4, OBS + STATE)).astype(np.float32))
    policy = robots[0].model.policy
    params = list(policy.optimizer.param_groups[0]["params"])
    rng, n = np.random.default_rng(4), 32
    batch = Batch.from_arrays(rng.uniform(-1, 1, (n, OBS + STATE)), rng.integers(3, size=n), rng.normal(size=n),
                              np.log(rng.uniform(0.2, 0.5, n)), rng.normal(size=n), rng.normal(size=n))
    coefficients = Coefficients(clip_range=0.2, ent_coef=0.01, vf_coef=0.5)
    by_hand = fast_update.MlpGradients.of(policy, params)
    expected, _ = autograd_gradients(policy, params, batch, coefficients)
    grads, _ = by_hand(policy, params, batch, coefficients)
    for param, grad, reference in zip(params, grads, expected):
        assert grad.shape == param.shape and torch.allclose(grad, reference, rtol=1e-6, atol=1e-9)


def test_a_saved_central_critic_loads_as_one():
    robot = central(seed=3)
    data = io.BytesIO()
    robot.save(data)
    data.seek(0)
    loaded = PPO.load(data, device="cpu").policy
    assert loaded.actor_inputs == OBS and loaded.mlp_extractor.policy_net[0].in_features == OBS
    x = torch.ones((2, OBS + STATE))
    with torch.no_grad():
        assert torch.equal(loaded.predict_values(x), robot.model.policy.predict_values(x))


def test_the_batch_state_is_each_single_envs_global_state():
    arena = sc.ArenaSpec(rows=6, cols=8, dirt=0.6, obstacles=4, seed=2)
    batch = sc.make_batch_env(arena, 2, n_arenas=3, seed=4, compass=True)
    singles = [sc.make_env(arena, 2, seed=episode_seed(4, b, 0), backend="tiles", compass=True) for b in range(3)]
    batch.reset()
    for env in singles:
        env.reset()
    rng = np.random.default_rng(0)
    for _ in range(15):
        state = batch.state()
        for b, env in enumerate(singles):
            assert np.array_equal(state[b], global_state(env))
        actions = rng.integers(0, 3, (3, 2))
        batch.step(actions)
        for b, env in enumerate(singles):
            env.step(actions[b])
    looped = sc.make_batch_env(arena, 2, n_arenas=2, seed=4, backend="physics")
    looped.reset()
    assert looped.state().shape == (2, state.shape[1])


CONFIG = dict(name="mappo", robots=2, arena=dict(rows=5, cols=5), steps=20, episodes=8, update="every:10",
              sharing="shared", epsilon=None, backend="tiles", n_envs=4, seed=1,
              ppo=dict(critic="central", batch_size=20, n_epochs=2))


def test_a_central_critic_trains_on_tiles_and_its_team_drives_in_the_physics(tmp_path):
    config = TrainConfig.from_dict(CONFIG)
    learners = create_learners(config)
    env = config.make_env(seed=0)
    size = learners[0].model.observation_space.shape[0]
    assert learners[0].model.policy.actor_inputs + len(global_state(env)) == size
    train(config, str(tmp_path / "run"), progress=False)
    evaluation = evaluate(f"ppo:{tmp_path / 'run'}", episodes=1, seed=5000, settings=dataclasses.replace(
        config.env_settings(), backend="physics", max_steps=10))
    assert evaluation.episodes[0].steps == 10


@pytest.mark.parametrize("change, message", [
    (dict(backend="physics", n_envs=1), "backend: tiles"),
    (dict(ppo=dict(critic="central", policy="cnn")), "policy 'mlp'"),
    (dict(ppo=dict(critic="joint")), "ppo.critic"),
])
def test_a_central_critic_it_cannot_run_is_refused_in_one_line(change, message):
    with pytest.raises(ValueError, match=message) as error:
        TrainConfig.from_dict({**CONFIG, **change})
    assert "\n" not in str(error.value)
