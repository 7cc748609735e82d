"""Faults a run survives: a disk that fills during a checkpoint of a batched run, SIGKILLs of a curriculum run."""

import errno
import io
import json

import torch

from swarm_clean.interfaces.cli import main
from swarm_clean.learn.checkpoints import load_checkpoint
from swarm_clean.learn.config import PPOConfig, TrainConfig
from swarm_clean.learn.learner import RobotLearner
from swarm_clean.maps.arena import ArenaSpec
from swarm_clean.runs.folder import RunDir


def batched_config(**changes) -> TrainConfig:
    """8 tile arenas of 2 robots, 20-step episodes, a checkpoint every round: 4 rounds in a few seconds."""
    values = dict(name="disk_full", robots=2, arena=ArenaSpec(rows=4, cols=4), steps=20, episodes=32,
                  update="episode", n_envs=8, backend="tiles", checkpoint_every=8, seed=5,
                  ppo=PPOConfig(n_epochs=2, batch_size=64))
    values.update(changes)
    return TrainConfig(**values)


def _metrics(run_dir):
    return [{k: v for k, v in row.items() if k != "wall_time"} for row in RunDir(run_dir).read_metrics()]


def _weights(run_dir):
    run = RunDir(run_dir)
    return [RobotLearner.load(run.robot_checkpoint(i)).model.policy.state_dict() for i in range(2)]


def _train_cli(config_path, out, *extra):
    return main(["train", "--config", str(config_path), "--out", str(out), "--quiet", *extra])


def test_a_disk_that_fills_during_a_checkpoint_keeps_the_older_one_and_resume_is_exact(tmp_path, monkeypatch,
                                                                                        capsys):
    config_path = tmp_path / "config.yaml"
    config_path.write_text(batched_config().to_yaml())
    assert _train_cli(config_path, tmp_path / "whole") == 0
    real_save, failed = torch.save, []

    def disk_fills_in_episode_24s_state(obj, f, *args, **kwargs):
        if not hasattr(f, "write") and str(f).endswith(".episode_000024.tmp/state.pt"):
            buffer = io.BytesIO()
            real_save(obj, buffer, *args, **kwargs)
            with open(f, "wb") as out:  # half the file, then the disk is full
                out.write(buffer.getvalue()[:len(buffer.getvalue()) // 2])
            failed.append(f)
            raise OSError(errno.ENOSPC, "No space left on device", str(f))
        return real_save(obj, f, *args, **kwargs)

    monkeypatch.setattr(torch, "save", disk_fills_in_episode_24s_state)
    cut = tmp_path / "cut"
    capsys.readouterr()
    assert _train_cli(config_path, cut) == 2 and failed
    err = capsys.readouterr().err  # the run's banner, then the error in one line
    assert err.count("error") == 1 and "Traceback" not in err, err
    err = err.splitlines(keepends=True)[-1]
    assert err.startswith(f"swarm-clean train: error: no space left on the disk that holds {cut} ("), err
    assert (f"checkpoint episode_000024 was not written (its partial files are removed); episode_000016 is intact: "
            f"free some space, then continue with swarm-clean train --out {cut} --resume\n") in err, err
    monkeypatch.setattr(torch, "save", real_save)

    run = RunDir(cut)
    assert [c.name for c in run.checkpoints()] == ["episode_000008", "episode_000016"]
    assert sorted(p.name for p in run.checkpoints_dir.iterdir()) == ["episode_000008", "episode_000016"]
    learners, state = load_checkpoint(run, run.latest_checkpoint(), 2)
    assert state["episodes_done"] == 16 and len(learners) == 2

    assert _train_cli(config_path, cut, "--resume") == 0
    assert _metrics(cut) == _metrics(tmp_path / "whole")
    for resumed, whole in zip(_weights(cut), _weights(tmp_path / "whole")):
        assert all(torch.equal(resumed[k], whole[k]) for k in whole)


def test_sigkills_of_a_curriculum_run_with_imitation_resume_exactly(experiment_script, tmp_path):
    fault_kills = experiment_script("fault_kills")
    out = tmp_path / "kills.json"
    assert fault_kills.main(["--run", "curriculum", "--kills", "2", "--episodes", "20", "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    assert len(result["kills"]) == 2 and result["levels_played"] == ["0", "1", "2"]
    assert result["imitation_episodes"] >= 6
    assert result["metrics_identical"] and result["weights_identical"] and result["curriculum_identical"]
