"""The command line lists its subcommands and reports bad input in one line, never a traceback."""

import json
import subprocess
import sys


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "swarm_clean.cli", *args], capture_output=True, text=True,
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
