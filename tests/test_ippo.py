"""Independent PPO learners: the SB3 parts they rely on, the training loop, resume, and real learning."""

import numpy as np
import pytest
import torch
from gymnasium import spaces

from swarm_clean import ippo
from swarm_clean.arena import ArenaSpec
from swarm_clean.policies.base import EnvSpec
from swarm_clean.policies.ppo import PPOPolicy, load_run
from swarm_clean.config import PPOConfig, TrainConfig
from swarm_clean.runs import RunDir

OBS_SPACE = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
ACT_SPACE = spaces.Discrete(3)


def tiny_config(**changes):
    """2 robots on a 3 x 3 all-dirty floor, 6-step episodes: a run of a few seconds."""
    values = dict(name="tiny", robots=2, arena=ArenaSpec(rows=3, cols=3, dirt="all", obstacles="none"), steps=6,
                  episodes=4, update="every:4", checkpoint_every=1, ppo=PPOConfig(n_epochs=2, batch_size=4))
    values.update(changes)
    return TrainConfig(**values)


def learner(seed=0, **ppo):
    torch.manual_seed(seed)
    return ippo.RobotLearner.create(OBS_SPACE, ACT_SPACE, PPOConfig(**ppo))


def gather(learner, n, rng, reward=1.0):
    for t in range(n):
        learner.act(rng.uniform(-1, 1, 4).astype(np.float32), episode_start=(t == 0))
        learner.reward(reward)


def value(learner, observation):
    with torch.no_grad():
        return float(learner.model.policy.predict_values(torch.as_tensor(observation[None])))


def test_truncated_rollouts_bootstrap_from_the_last_value_and_terminal_ones_do_not():
    robot = learner()
    rng = np.random.default_rng(0)
    gather(robot, 5, rng, reward=2.0)
    last = np.full(4, 0.5, dtype=np.float32)
    truncated = robot.rollout_buffer(last, terminated=False)
    terminated = robot.rollout_buffer(last, terminated=True)
    gamma = robot.model.gamma
    assert truncated.returns[-1, 0] == pytest.approx(2.0 + gamma * value(robot, last), rel=1e-5)
    assert terminated.returns[-1, 0] == pytest.approx(2.0, rel=1e-5)
    assert truncated.buffer_size == 5 and truncated.full  # sized to exactly the transitions gathered


def test_an_update_trains_the_critic():
    robot = learner(n_epochs=20, batch_size=16)
    rng = np.random.default_rng(1)
    gather(robot, 64, rng, reward=1.0)
    last = np.zeros(4, dtype=np.float32)
    buffer = robot.rollout_buffer(last, terminated=True)
    observations = torch.as_tensor(buffer.observations[:, 0])
    targets = torch.as_tensor(buffer.returns[:, 0])
    critic_before = [p.detach().clone() for p in robot.model.policy.mlp_extractor.value_net.parameters()]

    def value_loss():
        with torch.no_grad():
            return float(((robot.model.policy.predict_values(observations).flatten() - targets) ** 2).mean())

    before = value_loss()
    robot.update(last, terminated=True)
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
    robot.update(np.zeros(4, dtype=np.float32), terminated=False)
    robot.save(tmp_path / "robot.zip")
    loaded = ippo.RobotLearner.load(tmp_path / "robot.zip")
    observation = np.full(4, 0.3, dtype=np.float32)
    assert value(loaded, observation) == pytest.approx(value(robot, observation))
    state, loaded_state = robot.model.policy.optimizer.state_dict(), loaded.model.policy.optimizer.state_dict()
    assert torch.equal(state["state"][0]["exp_avg"], loaded_state["state"][0]["exp_avg"])
    assert loaded.epsilon == 0.0


def test_train_writes_the_run_folder(tmp_path):
    summary = ippo.train(tiny_config(episodes=3), tmp_path / "run", progress=False)
    run = RunDir(tmp_path / "run")
    rows = run.read_metrics()
    assert [(r["episode"], r["robot"]) for r in rows] == [(e, i) for e in (1, 2, 3) for i in (0, 1)]
    assert all(r["steps"] <= 6 for r in rows)
    assert run.load_config() == tiny_config(episodes=3)
    assert run.latest_checkpoint().name == "episode_000003"
    assert all(run.tensorboard_dir(i).is_dir() and any(run.tensorboard_dir(i).iterdir()) for i in (0, 1))
    assert sorted(p.name for p in run.plots_dir.iterdir()) == ["cumulative_steps.png", "tiles_cleaned.png",
                                                              "total_reward.png"]
    assert summary["episodes"] == 3 and len(summary["robots"]) == 2 and not summary["interrupted"]
    assert summary["env_steps"] == sum(r["steps"] for r in rows if r["robot"] == 0)
    with pytest.raises(ValueError, match="already holds a run"):
        ippo.train(tiny_config(episodes=3), tmp_path / "run", progress=False)


def _comparable(rows):
    return [{k: v for k, v in r.items() if k != "wall_time"} for r in rows]


def test_same_seed_same_run_and_resume_neither_repeats_nor_skips(tmp_path):
    ippo.train(tiny_config(), tmp_path / "straight", progress=False)
    ippo.train(tiny_config(episodes=2), tmp_path / "resumed", progress=False)
    ippo.train(tiny_config(), tmp_path / "resumed", resume=True, progress=False)
    straight = RunDir(tmp_path / "straight").read_metrics()
    resumed = RunDir(tmp_path / "resumed").read_metrics()
    assert [r["episode"] for r in resumed] == [1, 1, 2, 2, 3, 3, 4, 4]
    assert _comparable(resumed) == _comparable(straight)
    ippo.train(tiny_config(seed=1), tmp_path / "other", progress=False)
    assert _comparable(RunDir(tmp_path / "other").read_metrics()) != _comparable(straight)


def test_resume_after_a_crash_reruns_episodes_past_the_last_checkpoint(tmp_path):
    out = tmp_path / "run"
    ippo.train(tiny_config(episodes=3, checkpoint_every=2), out, progress=False)
    run = RunDir(out)
    # A crash after episode 3's metrics were flushed but before its checkpoint was renamed into place:
    (run.checkpoints_dir / "episode_000003").rename(run.checkpoints_dir / ".episode_000003.tmp")
    ippo.train(tiny_config(episodes=4, checkpoint_every=2), out, resume=True, progress=False)
    assert [r["episode"] for r in run.read_metrics() if r["robot"] == 0] == [1, 2, 3, 4]


def test_resume_refuses_changed_settings_and_a_folder_without_a_run(tmp_path):
    out = tmp_path / "run"
    ippo.train(tiny_config(episodes=1), out, progress=False)
    with pytest.raises(ValueError, match="steps"):
        ippo.train(tiny_config(episodes=2, steps=9), out, resume=True, progress=False)
    with pytest.raises(ValueError, match="no training run"):
        ippo.train(tiny_config(), tmp_path / "empty", resume=True, progress=False)


def test_resume_before_the_first_checkpoint_starts_again(tmp_path):
    out = tmp_path / "run"
    ippo.train(tiny_config(episodes=2), out, progress=False)
    run = RunDir(out)
    for checkpoint in run.checkpoints():  # as if it had crashed before checkpointing
        checkpoint.rename(checkpoint.with_name("." + checkpoint.name + ".tmp"))
    ippo.train(tiny_config(episodes=2), out, resume=True, progress=False)
    assert [r["episode"] for r in run.read_metrics() if r["robot"] == 0] == [1, 2]


def test_interrupt_saves_finished_episodes_and_resume_completes(tmp_path, monkeypatch):
    out = tmp_path / "run"
    real_run_episode = ippo.run_episode
    calls = []

    def interrupted_third_episode(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real_run_episode(*args, **kwargs)

    monkeypatch.setattr(ippo, "run_episode", interrupted_third_episode)
    with pytest.raises(KeyboardInterrupt):
        ippo.train(tiny_config(checkpoint_every=10), out, progress=False)
    run = RunDir(out)
    assert run.latest_checkpoint().name == "episode_000002"
    assert [r["episode"] for r in run.read_metrics() if r["robot"] == 0] == [1, 2]
    monkeypatch.setattr(ippo, "run_episode", real_run_episode)
    summary = ippo.train(tiny_config(checkpoint_every=10), out, resume=True, progress=False)
    assert summary["episodes"] == 4


def test_trained_robots_load_as_policies(tmp_path):
    ippo.train(tiny_config(episodes=1), tmp_path / "run", progress=False)
    run = load_run(tmp_path / "run", deterministic=True)
    assert run.config.robots == 2 and len(run.policies) == 2
    assert all(p.epsilon == pytest.approx(run.config.epsilon.value(1)) for p in run.policies)
    env = run.config.make_env(seed=5)
    timestep = env.reset()
    spec = EnvSpec.from_env(env)
    for i, policy in enumerate(run.policies):
        policy.reset(i, spec)
    actions = [p.act(o) for p, o in zip(run.policies, timestep.observation)]
    assert actions == [p.act(o) for p, o in zip(run.policies, timestep.observation)]  # deterministic
    assert all(a in (0, 1, 2) for a in actions)
    paper_env = run.config.make_env(seed=5, observation="paper")
    with pytest.raises(ValueError, match="observation"):
        run.policies[0].reset(0, EnvSpec.from_env(paper_env))
    with pytest.raises(ValueError, match="no checkpoint|not found"):
        PPOPolicy.from_checkpoint(tmp_path / "missing.zip", observation="local")


def _tiles_cleaned(config, act, seeds):
    cleaned = []
    for seed in seeds:
        env = config.make_env(seed=seed)
        timestep = env.reset()
        while not timestep.last():
            timestep = env.step(np.array([act(timestep.observation[0])]))
        cleaned.append(env.task.stats()["cleaned_per_robot"][0])
    return np.array(cleaned)


@pytest.mark.slow
def test_one_robot_learns_to_clean_better_than_random(tmp_path):
    config = TrainConfig(name="learn", arena=ArenaSpec(rows=5, cols=5, dirt="all", obstacles="none"), steps=50,
                         episodes=100, epsilon=None, checkpoint_every=100)
    ippo.train(config, tmp_path / "run", progress=False)
    robot = load_run(tmp_path / "run").policies[0]
    unseen = range(1000, 1012)  # training episodes use config.episode_seed(e), never these
    torch.manual_seed(0)
    trained = _tiles_cleaned(config, robot.act, unseen)
    rng = np.random.default_rng(0)
    random = _tiles_cleaned(config, lambda observation: int(rng.integers(3)), unseen)
    assert trained.mean() > random.mean() + 3, (trained, random)
