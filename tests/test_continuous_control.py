"""experiments/continuous_control.py: SB3's PPO on the wheels, at a toy size (a 5 x 5 floor, seconds)."""

import json
import subprocess
import sys

TOY = ["--seeds", "1", "--timesteps", "64", "--n-steps", "32", "--floor", "5x5", "--episode-seconds", "3",
       "--eval-episodes", "2", "--workers", "1"]


def _run(out, *extra):
    """The script as a user runs it (its arena steps in a worker process)."""
    return subprocess.run([sys.executable, "experiments/continuous_control.py", *TOY, "--out", str(out), *extra],
                          check=False, capture_output=True, text=True, timeout=300)


def test_a_seed_writes_its_files_repeats_exactly_and_is_skipped_once_finished(tmp_path):
    first = _run(tmp_path / "a")
    assert first.returncode == 0, first.stderr
    seed = tmp_path / "a" / "seed_1"
    for name in ("model.zip", "metrics.csv", "progress.csv", "evaluation.json", "timing.json", "config.json"):
        assert (seed / name).exists(), name
    evaluation = json.loads((seed / "evaluation.json").read_text())
    assert [e["seed"] for e in evaluation["episodes"]] == [5000, 5001]  # the unseen evaluation seeds
    assert all(e["sim_seconds"] <= 3.0 + 1e-6 and len(e["cleaned_by_time"]) == 1 for e in evaluation["episodes"])
    assert (seed / "metrics.csv").read_text().splitlines()[0].startswith("episode,timesteps,arena")

    again = _run(tmp_path / "b")  # the same seed in another folder: the same model, the same figures
    assert again.returncode == 0, again.stderr
    assert json.loads((tmp_path / "b" / "seed_1" / "evaluation.json").read_text()) == evaluation

    model_bytes = (seed / "model.zip").stat().st_mtime_ns
    skipped = _run(tmp_path / "a")
    assert skipped.returncode == 0, skipped.stderr
    assert "seed 1: finished, skipped" in skipped.stdout
    assert (seed / "model.zip").stat().st_mtime_ns == model_bytes
