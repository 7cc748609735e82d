"""swarm-clean train: flags over configs, dry runs, errors on bad input, resume and Ctrl-C."""

import pytest
import yaml

from swarm_clean import ippo
from swarm_clean.cli import main
from swarm_clean.runs import RunDir

TINY = ["--arena", "3x3", "--dirt", "all", "--obstacles", "none", "--steps", "5", "--quiet"]


def dry_run(capsys, *flags):
    assert main(["train", "--dry-run", *flags]) == 0
    out = capsys.readouterr().out
    return yaml.safe_load(out)


def test_dry_run_without_config_prints_reference_run_1(capsys):
    config = dry_run(capsys)
    assert (config["robots"], config["steps"], config["episodes"], config["update"]) == (1, 1000, 300, "episode")
    assert (config["arena"]["rows"], config["arena"]["cols"], config["arena"]["dirt"]) == (10, 10, "reference")


def test_flags_override_the_config_file(tmp_path, capsys):
    path = tmp_path / "c.yaml"
    path.write_text("name: mine\nrobots: 2\nsteps: 300\narena: {rows: 6, cols: 6, obstacles: none}\n")
    config = dry_run(capsys, "--config", str(path), "--robots", "3", "--arena", "8x9", "--dirt", "0.5",
                     "--update", "every:50", "--episodes", "12", "--seed", "4")
    assert (config["name"], config["robots"], config["steps"], config["episodes"]) == ("mine", 3, 300, 12)
    assert (config["arena"]["rows"], config["arena"]["cols"]) == (8, 9)
    assert config["arena"]["dirt"] == 0.5 and config["arena"]["obstacles"] == "none"
    assert config["update"] == "every:50" and config["seed"] == 4


@pytest.mark.parametrize("flags, named", [
    (["--update", "hourly"], "--update"),
    (["--arena", "ten"], "--arena"),
    (["--dirt", "lots"], "--dirt"),
    (["--robots", "0"], "robots"),
    (["--steps", "0"], "steps"),
    (["--resume"], "--out"),
])
def test_bad_flags_fail_in_one_line_naming_them(capsys, flags, named):
    assert main(["train", "--dry-run", *flags]) == 2
    err = capsys.readouterr().err
    assert named in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_config_errors_fail_before_anything_runs(tmp_path, capsys):
    path = tmp_path / "c.yaml"
    path.write_text("robots: 1\nppo: {learning_rat: 0.1}\n")
    out = tmp_path / "run"
    assert main(["train", "--config", str(path), "--out", str(out)]) == 2
    assert "learning_rat" in capsys.readouterr().err
    assert not out.exists()


def test_train_then_resume_to_more_episodes(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", *TINY, "--episodes", "2", "--out", str(out)]) == 0
    assert "done: 2 episodes" in capsys.readouterr().out
    assert main(["train", *TINY, "--episodes", "2", "--out", str(out)]) == 2
    assert "--resume" in capsys.readouterr().err
    assert main(["train", "--out", str(out), "--resume", "--episodes", "3", "--quiet"]) == 0
    run = RunDir(out)
    assert [r["episode"] for r in run.read_metrics()] == [1, 2, 3]
    assert run.load_config().episodes == 3
    assert main(["train", "--out", str(out), "--resume", "--steps", "9", "--quiet"]) == 2
    assert "steps" in capsys.readouterr().err


def test_ctrl_c_exits_cleanly_and_says_how_to_resume(tmp_path, capsys, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(ippo, "train", interrupted)
    assert main(["train", *TINY, "--out", str(tmp_path / "run")]) == 130
    assert "--resume" in capsys.readouterr().err
