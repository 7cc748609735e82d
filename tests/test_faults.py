"""Faults a run survives: a disk that fills during a checkpoint of a batched run, SIGKILLs of a curriculum run."""

import errno
import io
import json

import pytest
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

    def summary_on_a_full_disk(run, summary):
        if failed:
            raise OSError(errno.ENOSPC, "No space left on device", str(run.summary_path))
        real_summary(run, summary)

    real_summary = RunDir.write_summary
    monkeypatch.setattr(torch, "save", disk_fills_in_episode_24s_state)
    monkeypatch.setattr(RunDir, "write_summary", summary_on_a_full_disk)  # the disk stays full after the checkpoint
    cut = tmp_path / "cut"
    capsys.readouterr()
    assert _train_cli(config_path, cut) == 2 and failed
    err = capsys.readouterr().err  # the run's banner, then the error in one line
    assert err.count("error") == 1 and "Traceback" not in err, err
    err = err.splitlines(keepends=True)[-1]
    assert err.startswith(f"swarm-clean train: error: no space left on the disk that holds {cut} ("), err
    assert (f"checkpoint episode_000024 was not written (its partial files are removed); episode_000016 is intact: "
            f"free some space, then continue with swarm-clean train --out {cut} --resume\n") in err, err
    monkeypatch.undo()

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


def test_sigint_and_sigterm_at_start_up_and_in_an_update_then_the_advice_give_the_same_run(experiment_script,
                                                                                           tmp_path):
    fault_signals = experiment_script("fault_signals")
    out = tmp_path / "signals.json"
    assert fault_signals.main(["--runs", "one", "--moments", "2", "--seed", "1", "--out", str(out)]) == 0
    cases = json.loads(out.read_text())["runs"]["one"]["cases"]
    assert [c["signal"] for c in cases] == ["SIGINT", "SIGTERM"] and all(c["rc"] == 130 for c in cases)
    assert cases[0]["at_s"] < 10 and "after_round_s" in cases[1]  # one in the first seconds, one in an update
    assert cases[1]["message"].startswith("interrupted: episodes 1-")  # the finished episodes kept
    assert all(c["advice"] and c["identical"] and c["untrue"] is None for c in cases)


@pytest.mark.parametrize("stop", [
    "os.kill(os.getpid(), signal.SIGTERM)",  # before swarm_clean_cli's handler it ended the process without a word
    # a Ctrl-C inside a pybind11 module's initialisation (mujoco's) reaches Python as this ImportError
    "raise ImportError('initialization failed') from KeyboardInterrupt()",
])
def test_a_stop_while_the_package_still_imports_is_one_line_with_the_command_to_run_again(stop):
    import subprocess
    import sys

    # The stop lands where swarm_clean probes its OpenGL backend at import, as the console script runs.
    script = f"""
import os, signal, sys
class Stop:
    def find_spec(self, name, path=None, target=None):
        if name == "swarm_clean.sim._gl":
            {stop}
sys.meta_path.insert(0, Stop())
import swarm_clean_cli
sys.exit(swarm_clean_cli.main())
"""
    result = subprocess.run([sys.executable, "-c", script, "train", "--out", "x"], capture_output=True, text=True)
    assert result.returncode == 130
    assert result.stderr == ("swarm-clean: interrupted while starting, before it did anything; run it again with "
                             "swarm-clean train --out x\n")


def test_a_ctrl_c_inside_an_extensions_import_while_train_starts_prints_the_advice(tmp_path, monkeypatch, capsys):
    import builtins

    real_import = builtins.__import__

    def interrupted_torch(name, *args, **kwargs):
        if name == "swarm_clean.learn.train":
            raise ImportError("initialization failed") from KeyboardInterrupt()
        return real_import(name, *args, **kwargs)

    config_path = tmp_path / "config.yaml"
    config_path.write_text(batched_config().to_yaml())
    monkeypatch.setattr(builtins, "__import__", interrupted_torch)
    assert _train_cli(config_path, tmp_path / "run") == 130
    assert capsys.readouterr().err == (f"interrupted before the run began: nothing was saved in {tmp_path / 'run'}; "
                                       f"start it again with swarm-clean train --config {config_path} --out "
                                       f"{tmp_path / 'run'} --quiet\n")
    monkeypatch.undo()
    from swarm_clean.interfaces.cli import interrupted

    wrapped = ImportError("initialization failed")
    wrapped.__cause__ = KeyboardInterrupt()
    assert interrupted(wrapped) and not interrupted(ImportError("No module named 'x'"))  # a real one stays one


def test_a_stop_after_the_command_has_finished_is_ignored_not_a_traceback():
    import subprocess
    import sys

    # A SIGTERM that lands once the command has returned (its work done and said) used to raise inside the
    # interpreter's teardown and print "KeyboardInterrupt:" after the command's own last line.
    script = """
import os, signal, sys, time
import swarm_clean_cli
code = swarm_clean_cli.main()
os.kill(os.getpid(), signal.SIGTERM)
time.sleep(0.2)
print("torn down", file=sys.stderr)
sys.exit(code)
"""
    result = subprocess.run([sys.executable, "-c", script, "train", "--dry-run"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stderr.endswith("torn down\n") and "KeyboardInterrupt" not in result.stderr
