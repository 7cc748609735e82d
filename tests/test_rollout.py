"""Several arenas per learner: worker processes play the same segments as this process would, and never outlive it."""

import dataclasses
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from swarm_clean.learn import rollout
from swarm_clean.learn.acting import TeamActor
from swarm_clean.learn.config import PPOConfig, TrainConfig
from swarm_clean.learn.learner import RobotLearner, create_learners
from swarm_clean.learn.loop import Timings, play_round
from swarm_clean.learn.train import train
from swarm_clean.maps.arena import ArenaSpec
from swarm_clean.runs.folder import RunDir
from tests.conftest import alive

ROOT = Path(__file__).resolve().parents[1]


def tiny_config(**changes):
    """2 robots on a 4 x 4 all-dirty floor, 8-step episodes, two arenas."""
    values = dict(name="tiny", robots=2, arena=ArenaSpec(rows=4, cols=4, dirt="all", obstacles="none"), steps=8,
                  episodes=4, update="every:3", checkpoint_every=2, n_envs=2, ppo=PPOConfig(n_epochs=2, batch_size=4))
    values.update(changes)
    return TrainConfig(**values)


def _metrics(run_dir):
    return [{k: v for k, v in row.items() if k != "wall_time"} for row in RunDir(run_dir).read_metrics()]


def _weights(run_dir, robots):
    run = RunDir(run_dir)
    return [RobotLearner.load(run.robot_checkpoint(i)).model.policy.state_dict() for i in range(robots)]


CASES = {
    "every:3, radio and marks": tiny_config(comm={"mode": "rt_aloha", "range": 2.0, "p": 0.3},
                                            marks={"kind": "visited", "decay": 0.1}),
    "episode, shared cnn": tiny_config(update="episode", sharing="shared", robots=3, arena=ArenaSpec(rows=5, cols=5),
                                       ppo=PPOConfig(policy="cnn", conv_channels=(4, 8), n_epochs=1, batch_size=8)),
    "step, 3 arenas, 5 episodes": tiny_config(update="step", n_envs=3, episodes=5, steps=4),
    "curriculum, battery, lidar": TrainConfig.from_dict({
        "name": "curriculum", "steps": 10, "episodes": 4, "n_envs": 2, "battery": {}, "lidar": {"beams": 12},
        "curriculum": {"levels": [0, 1], "threshold": 0.0, "eval_every": 2, "held_out": 1},
        "update": "every:4", "ppo": {"batch_size": 4, "n_epochs": 1}, "checkpoint_every": 2}),
}


@pytest.mark.parametrize("case", list(CASES))
def test_worker_processes_train_exactly_as_the_same_segments_played_here(case, recorded, tmp_path):
    config = CASES[case]
    train(config, tmp_path / "workers", progress=False)
    workers = recorded.made[-1]
    assert workers.processes and len(workers.pids) == config.n_envs
    assert not any(alive(pid) for pid in workers.pids)
    recorded.processes = False
    train(config, tmp_path / "here", progress=False)
    assert not recorded.made[-1].processes
    here = _metrics(tmp_path / "here")
    assert [r["episode"] for r in here if r["robot"] == 0] == list(range(1, config.episodes + 1))
    assert _metrics(tmp_path / "workers") == here
    for a, b in zip(_weights(tmp_path / "workers", config.robots), _weights(tmp_path / "here", config.robots)):
        assert all(torch.equal(a[k], b[k]) for k in a)


def test_a_curriculum_with_two_arenas_plays_the_rooms_of_the_unlocked_level(tmp_path):
    config = CASES["curriculum, battery, lidar"]
    summary = train(config, tmp_path / "run", progress=False)
    assert summary["curriculum"]["unlock_episodes"] == {0: 0, 1: 2}
    rows = [r for r in RunDir(tmp_path / "run").read_metrics() if r["robot"] == 0]
    assert [r["curriculum_level"] for r in rows] == [0, 0, 1, 1]


def test_imitation_rounds_with_two_arenas_run_here_and_the_run_resumes_exactly(tmp_path):
    config = tiny_config(imitation={"episodes": 2, "mix": 0.5}, episodes=8, checkpoint_every=2)
    chosen = [e for e in range(1, 9, 2) if config.imitation.is_imitation_episode(e, config.seed)]
    assert 1 in chosen and len(chosen) < 4  # imitation rounds and PPO rounds
    train(config, tmp_path / "whole", progress=False)
    train(dataclasses.replace(config, episodes=4), tmp_path / "split", progress=False)
    train(config, tmp_path / "split", resume=True, progress=False)
    whole = _metrics(tmp_path / "whole")
    assert [r["imitation"] for r in whole if r["robot"] == 0] == [int(e - (e - 1) % 2 in chosen) for e in range(1, 9)]
    assert _metrics(tmp_path / "split") == whole


def test_on_step_sees_every_env_step_of_a_round_in_order():
    config = tiny_config(steps=7, update="every:3")
    learners = create_learners(config)
    actor = TeamActor([learner.model.policy for learner in learners])
    seen = []
    with rollout.ArenaWorkers(config, 2, actor, processes=False) as workers:
        workers.start([1, 2], [{}, {}])
        stats = play_round(workers, learners, actor, config.update_interval, Timings(), on_step=seen.append)
    assert seen == list(range(1, max(s["steps"] for s in stats) + 1))


def test_a_segment_stores_what_storing_its_transitions_one_by_one_stores():
    torch.manual_seed(0)
    config = tiny_config()
    one_by_one, at_once = create_learners(dataclasses.replace(config, robots=1))[0], None
    at_once = RobotLearner(one_by_one.model)  # the same network: only the stored transitions differ
    rng = np.random.default_rng(0)
    observations = rng.random((5, 3), dtype=np.float32)
    actions, values, log_probs = rng.integers(3, size=5), rng.random(5, dtype=np.float32), rng.random(5)
    rewards = rng.random(5)
    for t in range(5):
        one_by_one.store(3, observations[t], int(actions[t]), float(values[t]), float(log_probs[t]), t == 0)
        one_by_one.reward(3, rewards[t])
    at_once.store_segment(3, observations, actions, values, log_probs, rewards, episode_start=True)
    last = {3: 0.25}
    for a, b in zip(one_by_one.batch(last, {3: False}), at_once.batch(last, {3: False})):
        assert torch.equal(a, b)


def test_a_worker_that_fails_or_dies_is_reported_and_no_worker_is_left():
    config = tiny_config()
    actor = TeamActor([learner.model.policy for learner in create_learners(config)])
    with rollout.ArenaWorkers(config, 2, actor) as workers:
        workers.start([1, 2], [{}, {"max_steps": 0}])
        with pytest.raises(RuntimeError, match="arena worker 1 failed: ValueError: settings.max_steps must be >= 1"):
            workers.play([0, 1], None)
        pids = workers.pids
    assert not any(alive(pid) for pid in pids)
    with rollout.ArenaWorkers(config, 2, actor) as workers:
        os.kill(workers.pids[0], signal.SIGKILL)
        workers.start([1, 2], [{}, {}])
        with pytest.raises(RuntimeError, match="arena worker 0 .* stopped unexpectedly"):
            workers.play([0, 1], None)
        pids = workers.pids
    assert not any(alive(pid) for pid in pids)


def _group(pgid: int) -> list[int]:
    """The live processes of process group ``pgid``."""
    pids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (FileNotFoundError, ProcessLookupError):
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            pids.append(int(stat.parent.name))
    return pids


def test_sigterm_to_the_whole_group_mid_round_keeps_the_finished_round_and_leaves_no_process(tmp_path):
    out = tmp_path / "run"
    script = textwrap.dedent(f"""
        from swarm_clean.learn.train import train
        from swarm_clean.maps.arena import ArenaSpec
        from swarm_clean.learn.config import PPOConfig, TrainConfig

        if __name__ == "__main__":
            config = TrainConfig(name="long", robots=2, arena=ArenaSpec(rows=8, cols=8), steps=600, episodes=4,
                                 update="every:200", n_envs=2, checkpoint_every=2, epsilon=None,
                                 ppo=PPOConfig(n_epochs=1, batch_size=256))
            train(config, {str(out)!r}, progress=False)
        """)
    log = tmp_path / "stderr.txt"
    with log.open("w") as stderr:
        process = subprocess.Popen([sys.executable, "-c", script], cwd=ROOT, start_new_session=True,
                                   env={**os.environ, "PYTHONPATH": str(ROOT)}, stderr=stderr)
    try:
        deadline = time.monotonic() + 300
        while not (out / "checkpoints" / "episode_000002").is_dir():  # round 1 done: round 2 is playing
            assert process.poll() is None and time.monotonic() < deadline, log.read_text()
            time.sleep(0.05)
        assert len(_group(process.pid)) >= 4  # the trainer, the fork server, two workers
        os.killpg(process.pid, signal.SIGTERM)
        process.wait(timeout=60)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    assert "KeyboardInterrupt" in log.read_text()
    deadline = time.monotonic() + 30
    while _group(process.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _group(process.pid) == []
    run = RunDir(out)
    assert run.latest_checkpoint().name == "episode_000002"
    assert [r["episode"] for r in run.read_metrics() if r["robot"] == 0] == [1, 2]
    assert json.loads((out / "summary.json").read_text())["interrupted"] is True


def test_a_stop_while_a_worker_starts_waits_for_the_start_then_interrupts():
    from swarm_clean.learn.rollout import held_signals

    before = {number: signal.getsignal(number) for number in (signal.SIGINT, signal.SIGTERM)}
    finished = []
    for number in (signal.SIGINT, signal.SIGTERM):
        with pytest.raises(KeyboardInterrupt):
            with held_signals():
                os.kill(os.getpid(), number)
                finished.append(number)  # the block runs to its end despite the signal
    assert finished == [signal.SIGINT, signal.SIGTERM]
    with held_signals():
        pass  # no signal: nothing raised
    assert {number: signal.getsignal(number) for number in before} == before  # the handlers given back
