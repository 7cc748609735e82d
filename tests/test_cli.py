"""The command line lists its subcommands and reports bad input in one line, never a traceback."""

import json
import os
import subprocess
import sys

import pytest


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "swarm_clean.interfaces.cli", *args], capture_output=True, text=True,
                          cwd=cwd)


def test_help_lists_the_subcommands():
    result = _cli("--help")
    assert result.returncode == 0
    for command in ("demo", "arena", "train", "evaluate", "render", "bench"):
        assert command in result.stdout


def test_bench_prints_figures_and_writes_json(tmp_path):
    out = tmp_path / "bench.json"
    result = _cli("bench", "--steps", "3", "--json", str(out))
    assert result.returncode == 0, result.stderr
    assert "6 robots 20x20" in result.stdout and "MB RSS" in result.stdout
    figures = json.loads(out.read_text())
    for row in figures["cases"].values():
        assert row["env_steps_per_s"] > 0 and 0 < row["raw_over_env"]
        assert row["physics_steps"] > 0


def test_bad_cli_value_is_one_line(tmp_path):
    result = _cli("bench", "--steps", "-1")
    assert result.returncode == 2
    assert "Traceback" not in result.stderr and "--steps" in result.stderr
    result = _cli("arena", "--rows", "ten", "--out", str(tmp_path / "x.xml"))
    assert result.returncode == 2 and "Traceback" not in result.stderr


def test_file_system_errors_are_one_line(tmp_path):
    not_a_folder = tmp_path / "file"
    not_a_folder.write_text("x")
    result = _cli("arena", "--out", str(not_a_folder / "arena.xml"))
    assert result.returncode == 2
    assert "Traceback" not in result.stderr and str(not_a_folder) in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_an_invalid_mujoco_gl_breaks_only_rendering(tmp_path):
    env = {**os.environ, "MUJOCO_GL": "nonsense"}
    assert subprocess.run([sys.executable, "-m", "swarm_clean.interfaces.cli", "--help"], capture_output=True, text=True,
                          env=env).returncode == 0
    arena = subprocess.run([sys.executable, "-m", "swarm_clean.interfaces.cli", "arena", "--out", str(tmp_path / "a.xml")],
                           capture_output=True, text=True, env=env)
    assert arena.returncode == 0, arena.stderr
    video = subprocess.run([sys.executable, "-m", "swarm_clean.interfaces.cli", "render", "--policy", "random", "--max-steps",
                            "1", "--quiet", "--out", str(tmp_path / "x.mp4")], capture_output=True, text=True, env=env)
    assert video.returncode == 2 and len(video.stderr.strip().splitlines()) == 1
    assert "MUJOCO_GL='nonsense'" in video.stderr and "egl, osmesa, glfw" in video.stderr


def test_ctrl_c_during_start_up_is_one_line_and_exit_130(monkeypatch, capsys):
    from swarm_clean.interfaces import cli

    def interrupted():
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "build_parser", interrupted)
    assert cli.main(["arena", "--out", "x.xml"]) == 130
    assert capsys.readouterr().err.strip() == ("swarm-clean: interrupted while starting, before it did anything; "
                                               "run it again with swarm-clean arena --out x.xml")


def test_ctrl_c_while_the_package_still_imports_is_one_line_and_exit_130():
    # A Ctrl-C that lands while swarm_clean probes its OpenGL backend at import, made certain here by an
    # import hook that raises it there, as the console script runs.
    script = """
import sys
class CtrlC:
    def find_spec(self, name, path=None, target=None):
        if name == "swarm_clean.sim._gl":
            raise KeyboardInterrupt
sys.meta_path.insert(0, CtrlC())
import swarm_clean_cli
sys.exit(swarm_clean_cli.main())
"""
    result = subprocess.run([sys.executable, "-c", script, "--help"], capture_output=True, text=True)
    assert result.returncode == 130
    assert result.stderr == ("swarm-clean: interrupted while starting, before it did anything; run it again with "
                             "swarm-clean --help\n") and result.stdout == ""


@pytest.mark.parametrize("argv, named", [
    (["demo", "--scale", "inf"], "--scale"),
    (["arena", "--tile-size", "inf", "--out", "{tmp}/a.xml"], "--tile-size"),
    (["arena", "--rows", "1000000", "--cols", "1000000", "--out", "{tmp}/a.xml"], "arena 1000000 x 1000000 needs"),
    (["render", "--policy", "random", "--speed", "1e-9", "--out", "{tmp}/v.mp4"], "--speed"),
    (["render", "--policy", "random", "--speed", "nan", "--out", "{tmp}/v.mp4"], "--speed"),
    (["train", "--dry-run", "--seed", "99999999999999999999"], "--seed"),
    (["bench", "--seed", "-1"], "--seed"),
    (["render", "--policy", "random", "--room", "9:1", "--out", "{tmp}/v.mp4"], "--room"),
    (["render", "--policy", "random", "--room", "2:5", "--arena", "5x5", "--out", "{tmp}/v.mp4"], "--room"),
])
def test_edge_numbers_are_refused_in_one_line(tmp_path, capsys, argv, named):
    from swarm_clean.interfaces.cli import main

    assert main([a.format(tmp=tmp_path) for a in argv]) == 2
    error = capsys.readouterr().err
    assert named in error and len(error.strip().splitlines()) == 1 and "Traceback" not in error
    assert not (tmp_path / "a.xml").exists() and not (tmp_path / "v.mp4").exists()


@pytest.mark.parametrize("text, named", [("arena: {tile_size: .inf}", "tile_size"),
                                         ("reward: {step: .nan}", "RewardConfig.step"),
                                         ("robots: 1\nrobots: 2", "given twice")])
def test_bad_config_values_fail_the_dry_run_in_one_line(tmp_path, capsys, text, named):
    from swarm_clean.interfaces.cli import main

    path = tmp_path / "c.yaml"
    path.write_text(text)
    assert main(["train", "--dry-run", "--config", str(path)]) == 2
    error = capsys.readouterr().err
    assert named in error and len(error.strip().splitlines()) == 1


def test_config_odds_are_named(tmp_path, capsys):
    from swarm_clean.interfaces.cli import main

    assert main(["train", "--dry-run", "--config", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    assert main(["train", "--dry-run", "--config", str(empty)]) == 0
    assert capsys.readouterr().err.strip() == f"swarm-clean: warning: {empty} is empty: the run uses the defaults " \
                                              "(the reference's run 1)"


def test_bench_json_into_a_new_folder_and_a_bad_path_fails_first(tmp_path, monkeypatch, capsys):
    from swarm_clean.analysis import bench
    from swarm_clean.interfaces.cli import main

    monkeypatch.setattr(bench, "run_benchmark", lambda **k: {"cases": {}, "rss_mb_process_with_6_robot_env": 1.0,
                                                             "rss_mb_added_by_6_robot_env": 0.5})
    assert main(["bench", "--json", str(tmp_path / "nodir" / "x.json")]) == 0
    assert json.loads((tmp_path / "nodir" / "x.json").read_text())["cases"] == {}
    monkeypatch.setattr(bench, "run_benchmark", lambda **k: pytest.fail("benchmarked before checking --json"))
    assert main(["bench", "--json", "/proc/x.json"]) == 2
    assert "--json" in capsys.readouterr().err


@pytest.mark.parametrize("out", ["/proc/x.mp4", "{tmp}", "{tmp}/x.gif/"])
def test_unwritable_video_paths_fail_before_training_or_rendering(tmp_path, capsys, monkeypatch, out):
    from swarm_clean.interfaces.cli import main

    out = out.format(tmp=tmp_path)
    if out.endswith("/"):
        (tmp_path / "x.gif").mkdir()
    monkeypatch.setattr("swarm_clean.learn.train.train", lambda *a, **k: pytest.fail("trained before checking --video"))
    assert main(["train", "--robots", "1", "--steps", "2", "--episodes", "1", "--out", str(tmp_path / "run"),
                 "--video", out]) == 2
    assert "--video" in capsys.readouterr().err
    assert main(["render", "--policy", "random", "--max-steps", "1", "--quiet", "--out", out]) == 2
    error = capsys.readouterr().err
    assert "--out" in error and len(error.strip().splitlines()) == 1


def test_runs_check_says_what_is_wrong_with_a_run_folder(tmp_path, capsys):
    from swarm_clean.interfaces.cli import main
    from swarm_clean.learn.config import PPOConfig, TrainConfig
    from swarm_clean.learn.train import train
    from swarm_clean.maps.arena import ArenaSpec
    from swarm_clean.runs.folder import RunDir

    config = TrainConfig(name="tiny", robots=1, arena=ArenaSpec(rows=3, cols=3, dirt="all", obstacles="none"),
                         steps=4, episodes=3, checkpoint_every=1, ppo=PPOConfig(n_epochs=1, batch_size=4))
    out = tmp_path / "run"
    train(config, out, progress=False)
    assert main(["runs", "check", str(out)]) == 0
    assert f"{out}: ok" in capsys.readouterr().out
    run = RunDir(out)
    (run.latest_checkpoint() / "robot_0.zip").write_bytes(b"PK")
    run.metrics_path.write_text("".join(run.metrics_path.read_text().splitlines(keepends=True)[:2]))
    assert main(["runs", "check", str(out)]) == 1
    captured = capsys.readouterr()
    assert "episode_000003: robot_0.zip is not a readable zip" in captured.err
    assert "rows end at episode 1 but the checkpoint is after episode 2" in captured.err
    assert "summary.json covers 3 episode(s), metrics.csv holds 1" in captured.err
    assert "3 problem(s)" in captured.out
    assert main(["runs", "check", str(tmp_path / "nothing")]) == 2


def test_render_room_films_the_generated_room_with_a_base_per_robot():
    import argparse

    from swarm_clean.interfaces.commands import render as render_command
    from swarm_clean.maps import rooms

    parser = argparse.ArgumentParser()
    render_command.register(parser.add_subparsers())
    args = parser.parse_args(["render", "--policy", "random", "--robots", "2", "--room", "2:5000", "--out", "v.mp4"])
    env, team = render_command.env_and_team(args)
    expected = rooms.generate(2, 5000, bases=2).layout()
    assert env.task.layout.bases == expected.bases and env.task.layout.shape == expected.shape
    assert len(team) == 2
