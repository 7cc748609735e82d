"""Training: the run folder, resume, interrupts and signals, several arenas, and real learning."""

import dataclasses

import numpy as np
import pytest
import torch

from swarm_clean.learn.checkpoints import EpisodeEnd
from swarm_clean.learn.config import PPOConfig, TrainConfig
from swarm_clean.learn.learner import RobotLearner
from swarm_clean.learn.loop import play_round
from swarm_clean.learn.train import train
from swarm_clean.learn.trained import PPOPolicy, load_run
from swarm_clean.learn.update import ppo_update
from swarm_clean.maps.arena import ArenaSpec
from swarm_clean.policies.base import EnvSpec
from swarm_clean.runs.folder import RunDir
from tests.conftest import alive


def tiny_config(**changes):
    """2 robots on a 3 x 3 all-dirty floor, 6-step episodes: a run of a few seconds."""
    values = dict(name="tiny", robots=2, arena=ArenaSpec(rows=3, cols=3, dirt="all", obstacles="none"), steps=6,
                  episodes=4, update="every:4", checkpoint_every=1, ppo=PPOConfig(n_epochs=2, batch_size=4))
    values.update(changes)
    return TrainConfig(**values)

def test_train_writes_the_run_folder(tmp_path):
    summary = train(tiny_config(episodes=3), tmp_path / "run", progress=False)
    run = RunDir(tmp_path / "run")
    rows = run.read_metrics()
    assert [(r["episode"], r["robot"]) for r in rows] == [(e, i) for e in (1, 2, 3) for i in (0, 1)]
    assert all(r["steps"] <= 6 for r in rows)
    assert TrainConfig.from_run(run) == tiny_config(episodes=3)
    assert run.latest_checkpoint().name == "episode_000003"
    assert all(run.tensorboard_dir(i).is_dir() and any(run.tensorboard_dir(i).iterdir()) for i in (0, 1))
    assert sorted(p.name for p in run.plots_dir.iterdir()) == ["cumulative_steps.png", "tiles_cleaned.png",
                                                              "total_reward.png"]
    assert summary["episodes"] == 3 and len(summary["robots"]) == 2 and not summary["interrupted"]
    assert summary["env_steps"] == sum(r["steps"] for r in rows if r["robot"] == 0)
    with pytest.raises(ValueError, match="already holds a run"):
        train(tiny_config(episodes=3), tmp_path / "run", progress=False)


def _comparable(rows):
    return [{k: v for k, v in r.items() if k != "wall_time"} for r in rows]


def test_same_seed_same_run_and_resume_neither_repeats_nor_skips(tmp_path):
    train(tiny_config(), tmp_path / "straight", progress=False)
    train(tiny_config(episodes=2), tmp_path / "resumed", progress=False)
    train(tiny_config(), tmp_path / "resumed", resume=True, progress=False)
    straight = RunDir(tmp_path / "straight").read_metrics()
    resumed = RunDir(tmp_path / "resumed").read_metrics()
    assert [r["episode"] for r in resumed] == [1, 1, 2, 2, 3, 3, 4, 4]
    assert _comparable(resumed) == _comparable(straight)
    train(tiny_config(seed=1), tmp_path / "other", progress=False)
    assert _comparable(RunDir(tmp_path / "other").read_metrics()) != _comparable(straight)


@pytest.mark.parametrize("n_envs", [1, 2])
def test_resume_after_a_crash_reruns_episodes_past_the_last_checkpoint(tmp_path, n_envs):
    out = tmp_path / "run"
    train(tiny_config(episodes=3, checkpoint_every=2, n_envs=n_envs), out, progress=False)
    run = RunDir(out)
    # A crash after episode 3's metrics were flushed but before its checkpoint was renamed into place:
    (run.checkpoints_dir / "episode_000003").rename(run.checkpoints_dir / ".episode_000003.tmp")
    train(tiny_config(episodes=4, checkpoint_every=2, n_envs=n_envs), out, resume=True, progress=False)
    assert [r["episode"] for r in run.read_metrics() if r["robot"] == 0] == [1, 2, 3, 4]


def test_resume_refuses_changed_settings_and_a_folder_without_a_run(tmp_path):
    out = tmp_path / "run"
    train(tiny_config(episodes=1), out, progress=False)
    with pytest.raises(ValueError, match="steps"):
        train(tiny_config(episodes=2, steps=9), out, resume=True, progress=False)
    with pytest.raises(ValueError, match="no training run"):
        train(tiny_config(), tmp_path / "empty", resume=True, progress=False)


def test_resume_before_the_first_checkpoint_starts_again(tmp_path):
    out = tmp_path / "run"
    train(tiny_config(episodes=2), out, progress=False)
    run = RunDir(out)
    for checkpoint in run.checkpoints():  # as if it had crashed before checkpointing
        checkpoint.rename(checkpoint.with_name("." + checkpoint.name + ".tmp"))
    train(tiny_config(episodes=2), out, resume=True, progress=False)
    assert [r["episode"] for r in run.read_metrics() if r["robot"] == 0] == [1, 2]


@pytest.mark.parametrize("n_envs, interrupted_round", [(1, 3), (2, 2)])  # either way during episode 3
def test_interrupt_saves_finished_episodes_and_resume_completes(tmp_path, monkeypatch, n_envs, interrupted_round):
    out = tmp_path / "run"
    real_play_round = play_round
    calls = []

    def interrupted_during_episode_3(*args, **kwargs):
        calls.append(1)
        if len(calls) == interrupted_round:
            raise KeyboardInterrupt
        return real_play_round(*args, **kwargs)

    monkeypatch.setattr("swarm_clean.learn.train.play_round", interrupted_during_episode_3)
    with pytest.raises(KeyboardInterrupt):
        train(tiny_config(checkpoint_every=10, n_envs=n_envs), out, progress=False)
    run = RunDir(out)
    assert run.latest_checkpoint().name == "episode_000002"
    assert [r["episode"] for r in run.read_metrics() if r["robot"] == 0] == [1, 2]
    monkeypatch.setattr("swarm_clean.learn.train.play_round", real_play_round)
    summary = train(tiny_config(checkpoint_every=10, n_envs=n_envs), out, resume=True, progress=False)
    assert summary["episodes"] == 4


def test_a_second_sigterm_while_the_interrupt_saves_does_not_lose_the_checkpoint(tmp_path, monkeypatch):
    import os
    import signal

    real_play_round, real_save = play_round, EpisodeEnd.save
    calls = []

    def interrupted_mid_episode_3(arenas, learners, actor, update_interval, timings, on_step=None, **schedule):
        calls.append(1)

        def interrupt(step):
            if len(calls) == 3 and step == 4:
                os.kill(os.getpid(), signal.SIGTERM)

        return real_play_round(arenas, learners, actor, update_interval, timings, on_step=interrupt,
                               **schedule)

    def save_under_a_second_sigterm(self, run):
        os.kill(os.getpid(), signal.SIGTERM)  # as a second `kill` of an impatient user would
        return real_save(self, run)

    monkeypatch.setattr("swarm_clean.learn.train.play_round", interrupted_mid_episode_3)
    monkeypatch.setattr(EpisodeEnd, "save", save_under_a_second_sigterm)
    with pytest.raises(KeyboardInterrupt):
        train(tiny_config(update="episode", checkpoint_every=10), tmp_path / "run", progress=False)
    assert RunDir(tmp_path / "run").latest_checkpoint().name == "episode_000002"


def test_trained_robots_load_as_policies(tmp_path):
    train(tiny_config(episodes=1), tmp_path / "run", progress=False)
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
    # acting runs on one torch thread and leaves the caller's setting as it was
    threads = torch.get_num_threads()
    network, seen = run.policies[0].model.policy, []
    real = network.get_distribution
    network.get_distribution = lambda features: seen.append(torch.get_num_threads()) or real(features)
    try:
        torch.set_num_threads(2)
        assert [p.act(o) for p, o in zip(run.policies, timestep.observation)] == actions
        assert seen == [1] and torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(threads)
        del network.get_distribution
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
    # lr 1e-3 as in the demo: with the reference's 3e-4 this 5000-step budget beat random by ~3 tiles,
    # on the edge of the bar (it passed or failed with the sampling stream); with 1e-3 it passes on seeds 0-2.
    config = TrainConfig(name="learn", arena=ArenaSpec(rows=5, cols=5, dirt="all", obstacles="none"), steps=50,
                         episodes=100, epsilon=None, checkpoint_every=100, ppo=PPOConfig(learning_rate=1e-3))
    train(config, tmp_path / "run", progress=False)
    robot = load_run(tmp_path / "run").policies[0]
    unseen = range(1000, 1012)  # training episodes use config.episode_seed(e), never these
    torch.manual_seed(0)
    trained = _tiles_cleaned(config, robot.act, unseen)
    rng = np.random.default_rng(0)
    random = _tiles_cleaned(config, lambda observation: int(rng.integers(3)), unseen)
    assert trained.mean() > random.mean() + 3, (trained, random)


def _metrics_without_wall_time(run_dir):
    return [{k: v for k, v in row.items() if k != "wall_time"} for row in RunDir(run_dir).read_metrics()]


def _weights(run_dir):
    run = RunDir(run_dir)
    return [RobotLearner.load(run.robot_checkpoint(i)).model.policy.state_dict() for i in range(2)]


@pytest.mark.parametrize("how", ["ctrl-c", "sigterm"])
@pytest.mark.parametrize("n_envs, interrupted_round", [(1, 3), (2, 2)])  # either way during episode 3
def test_an_interrupt_mid_episode_then_resume_is_bit_for_bit_the_uninterrupted_run(tmp_path, monkeypatch, how,
                                                                                    n_envs, interrupted_round,
                                                                                    recorded):
    import os
    import signal

    config = tiny_config(update="every:2", checkpoint_every=10, n_envs=n_envs)  # updates inside every episode
    train(config, tmp_path / "whole", progress=False)
    real_play_round = play_round
    calls = []

    def interrupted_in_third_episode(arenas, learners, actor, update_interval, timings, on_step=None, **schedule):
        calls.append(1)

        def interrupt(step):
            if len(calls) == interrupted_round and step == 4:  # after two of the round's updates
                if how == "sigterm":
                    os.kill(os.getpid(), signal.SIGTERM)
                raise KeyboardInterrupt

        return real_play_round(arenas, learners, actor, update_interval, timings, on_step=interrupt,
                               **schedule)

    monkeypatch.setattr("swarm_clean.learn.train.play_round", interrupted_in_third_episode)
    with pytest.raises(KeyboardInterrupt):
        train(config, tmp_path / "cut", progress=False)
    assert RunDir(tmp_path / "cut").latest_checkpoint().name == "episode_000002"
    assert len(recorded.made) == (n_envs > 1) * 2  # K = 2 played in workers, none left after the interrupt
    assert not any(alive(pid) for w in recorded.made for pid in w.pids)
    monkeypatch.setattr("swarm_clean.learn.train.play_round", real_play_round)
    train(config, tmp_path / "cut", resume=True, progress=False)
    assert _metrics_without_wall_time(tmp_path / "cut") == _metrics_without_wall_time(tmp_path / "whole")
    for cut, whole in zip(_weights(tmp_path / "cut"), _weights(tmp_path / "whole")):
        assert all(torch.equal(cut[k], whole[k]) for k in whole)


@pytest.mark.parametrize("n_envs", [1, 2])
def test_a_stop_in_the_middle_of_an_episodic_update_keeps_every_finished_episode(tmp_path, monkeypatch, n_envs,
                                                                                 recorded):
    config = tiny_config(update="episode", checkpoint_every=10, n_envs=n_envs)
    train(config, tmp_path / "whole", progress=False)
    from swarm_clean.learn import learner as learner_module

    real_update, updates = learner_module.ppo_update, []

    def stopped_halfway_through_episode_3s_update(model, batch):
        updates.append(1)
        if len(updates) == 2 * (2 if n_envs == 1 else 1) + 1:  # the first robot's update after episode 3
            with torch.no_grad():  # half an update: some weights have moved already
                for parameter in model.policy.parameters():
                    parameter.add_(0.5)
            raise KeyboardInterrupt
        return real_update(model, batch)

    monkeypatch.setattr("swarm_clean.learn.learner.ppo_update", stopped_halfway_through_episode_3s_update)
    with pytest.raises(KeyboardInterrupt):
        train(config, tmp_path / "cut", progress=False)
    kept = RunDir(tmp_path / "cut").latest_checkpoint()
    assert kept is not None and RunDir.checkpoint_episodes(kept) == (2 if n_envs == 1 else 2)
    monkeypatch.setattr("swarm_clean.learn.learner.ppo_update", real_update)
    train(config, tmp_path / "cut", resume=True, progress=False)
    assert _metrics_without_wall_time(tmp_path / "cut") == _metrics_without_wall_time(tmp_path / "whole")
    for cut, whole in zip(_weights(tmp_path / "cut"), _weights(tmp_path / "whole")):
        assert all(torch.equal(cut[k], whole[k]) for k in whole)


def test_sigterm_is_handled_like_ctrl_c(tmp_path, monkeypatch):
    import os
    import signal

    real_play_round = play_round
    calls = []

    def terminated_second_episode(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            os.kill(os.getpid(), signal.SIGTERM)
        return real_play_round(*args, **kwargs)

    monkeypatch.setattr("swarm_clean.learn.train.play_round", terminated_second_episode)
    with pytest.raises(KeyboardInterrupt):
        train(tiny_config(checkpoint_every=10), tmp_path / "run", progress=False)
    assert RunDir(tmp_path / "run").latest_checkpoint().name == "episode_000001"
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # restored after training


@pytest.mark.parametrize("damage", ["truncated zip", "garbage state"])
def test_resume_skips_a_damaged_latest_checkpoint_and_changes_nothing_when_none_loads(tmp_path, damage):
    out = tmp_path / "run"
    train(tiny_config(episodes=3), out, progress=False)
    run = RunDir(out)
    older, latest = run.checkpoints()
    if damage == "truncated zip":
        zip_path = latest / "robot_1.zip"
        zip_path.write_bytes(zip_path.read_bytes()[:200])
    else:
        (latest / "state.pt").write_bytes(b"not a torch file")
    with pytest.warns(UserWarning, match=f"skipping checkpoint {latest.name}"):
        train(tiny_config(episodes=4), out, resume=True, progress=False)
    assert [r["episode"] for r in run.read_metrics() if r["robot"] == 0] == [1, 2, 3, 4]
    # Every checkpoint damaged: the resume fails and the folder stays as it was.
    for checkpoint in run.checkpoints():
        (checkpoint / "state.pt").write_bytes(b"")
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    with pytest.warns(UserWarning), pytest.raises(ValueError, match="no checkpoint loads"):
        train(tiny_config(episodes=6), out, resume=True, progress=False)
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


def test_a_folder_with_another_runs_files_is_refused_unless_overwritten(tmp_path):
    out = tmp_path / "run"
    train(tiny_config(episodes=2), out, progress=False)
    (out / "config.yaml").unlink()  # leftovers: checkpoints and metrics, no config
    with pytest.raises(ValueError, match="holds files of another run .*--overwrite"):
        train(tiny_config(episodes=1, seed=5), out, progress=False)
    assert RunDir(out).latest_checkpoint().name == "episode_000002"  # nothing deleted
    train(tiny_config(episodes=1, seed=5), out, overwrite=True, progress=False)
    run = RunDir(out)
    assert [c.name for c in run.checkpoints()] == ["episode_000001"] and TrainConfig.from_run(run).seed == 5
    assert [r["episode"] for r in run.read_metrics()] == [1, 1]


def test_a_start_that_fails_leaves_nothing_behind(tmp_path, monkeypatch):
    out = tmp_path / "run"

    def broken(config):
        raise ValueError("the env cannot be built")

    monkeypatch.setattr("swarm_clean.learn.checkpoints.create_learners", broken)
    with pytest.raises(ValueError, match="cannot be built"):
        train(tiny_config(), out, progress=False)
    assert not out.exists()
    monkeypatch.undo()
    train(tiny_config(episodes=1), out, progress=False)  # the retry is not blocked
    assert RunDir(out).holds_run()


def test_resume_drops_a_torn_last_metrics_row(tmp_path):
    out = tmp_path / "run"
    train(tiny_config(episodes=10, checkpoint_every=5), out, progress=False)
    metrics = RunDir(out).metrics_path
    metrics.write_text(metrics.read_text() + "1")  # the power went as episode 11's first row began
    train(tiny_config(episodes=11, checkpoint_every=5), out, resume=True, progress=False)
    assert [r["episode"] for r in RunDir(out).read_metrics() if r["robot"] == 0] == list(range(1, 12))
    train(tiny_config(episodes=12, checkpoint_every=5), out, resume=True, progress=False)  # later ones too
    assert len(RunDir(out).read_metrics()) == 2 * 12


def test_resume_refuses_fewer_episodes_than_done_and_keeps_the_config(tmp_path):
    out = tmp_path / "run"
    train(tiny_config(episodes=3), out, progress=False)
    config_text = (out / "config.yaml").read_text()
    with pytest.raises(ValueError, match="fewer than the 3 episodes"):
        train(tiny_config(episodes=2), out, resume=True, progress=False)
    assert (out / "config.yaml").read_text() == config_text


def test_a_second_process_cannot_train_a_locked_run_folder(tmp_path):
    import subprocess
    import sys
    import textwrap

    out = tmp_path / "run"
    train(tiny_config(episodes=1), out, progress=False)
    holder = textwrap.dedent(f"""
        import sys, time
        from swarm_clean.runs.folder import RunDir
        with RunDir({str(out)!r}).lock():
            print("locked", flush=True)
            sys.stdin.read()
    """)
    process = subprocess.Popen([sys.executable, "-c", holder], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                               text=True)
    try:
        assert process.stdout.readline().strip() == "locked"
        with pytest.raises(ValueError, match=f"in use by pid {process.pid}"):
            train(tiny_config(episodes=2), out, resume=True, progress=False)
    finally:
        process.communicate("")
    train(tiny_config(episodes=2), out, resume=True, progress=False)  # free again once it is gone


def _robot_weights(run_dir, robot):
    return RobotLearner.load(RunDir(run_dir).robot_checkpoint(robot)).model.policy.state_dict()


def test_two_arenas_train_checkpoint_and_resume_bit_for_bit(tmp_path, recorded):
    config = tiny_config(n_envs=2, checkpoint_every=2)
    train(config, tmp_path / "straight", progress=False)
    train(dataclasses.replace(config, episodes=2), tmp_path / "resumed", progress=False)
    train(config, tmp_path / "resumed", resume=True, progress=False)
    # Each run played in two worker processes, all gone once it returned.
    assert [(w.processes, len(w.pids)) for w in recorded.made] == [(True, 2)] * 3
    assert not any(alive(pid) for w in recorded.made for pid in w.pids)
    straight = RunDir(tmp_path / "straight").read_metrics()
    resumed = RunDir(tmp_path / "resumed").read_metrics()
    assert [r["episode"] for r in straight if r["robot"] == 0] == [1, 2, 3, 4]
    assert _comparable(resumed) == _comparable(straight)
    for robot in (0, 1):
        a, b = _robot_weights(tmp_path / "straight", robot), _robot_weights(tmp_path / "resumed", robot)
        assert all(torch.equal(a[k], b[k]) for k in a)
    # Each arena runs its own seeded episode: the two of a round differ, and differ from n_envs=1's order of play.
    assert _comparable(straight)[:2] != _comparable(straight)[2:4]
    train(dataclasses.replace(config, n_envs=1), tmp_path / "one", progress=False)
    assert _comparable(RunDir(tmp_path / "one").read_metrics()) != _comparable(straight)


def test_an_episodic_update_with_two_arenas_learns_from_both_episodes(tmp_path, monkeypatch):
    sizes = []
    real_update = ppo_update

    def recording_update(model, batch):
        sizes.append(len(batch.actions))
        return real_update(model, batch)

    monkeypatch.setattr("swarm_clean.learn.learner.ppo_update", recording_update)
    train(tiny_config(n_envs=2, update="episode"), tmp_path / "run", progress=False)
    rows = RunDir(tmp_path / "run").read_metrics()
    steps = [r["steps"] for r in rows if r["robot"] == 0]
    # Two rounds of two episodes; each robot's learner updates once per round on both episodes' steps.
    assert sizes == [steps[0] + steps[1]] * 2 + [steps[2] + steps[3]] * 2
