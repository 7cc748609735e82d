"""experiments/learners: the Optuna sweep and the seeds-then-physics runner, at a toy size."""

import json
import subprocess
import sys

import pytest
import yaml

from swarm_clean.learn.config import TrainConfig


@pytest.fixture
def toy_config(tmp_path):
    values = yaml.safe_load(open("experiments/learners/ego_compass_blocked_shared_2robots_tuned.yaml"))
    values.update(steps=20, episodes=4, n_envs=2, checkpoint_every=4, arena={"rows": 5, "cols": 5, "dirt": "all",
                                                                           "obstacles": 2, "seed": 3})
    values["ppo"].update(batch_size=32, n_epochs=1)
    path = tmp_path / "toy.yaml"
    path.write_text(yaml.safe_dump(values))
    return path


def _script(name, *args):
    """experiments/learners/<name>.py as a user runs it (its trials run in worker processes)."""
    return subprocess.run([sys.executable, f"experiments/learners/{name}.py", *map(str, args)], capture_output=True,
                          text=True, timeout=600)


def test_sweep_scores_each_trial_on_the_validation_seeds_and_writes_the_best_config(tmp_path, toy_config):
    pytest.importorskip("optuna")
    point = {"learning_rate": 1e-3, "ent_coef": 0.01, "gamma": 0.95, "n_epochs": 2, "update_every": 64,
             "step_reward": -0.3}
    out = tmp_path / "sweep"
    done = _script("sweep", toy_config, "--trials", 2, "--jobs", 1, "--validation", 2, "--out", out,
                   "--enqueue", json.dumps(point))
    assert done.returncode == 0, done.stderr
    result = json.loads((out / "sweep.json").read_text())
    assert [t["trial"] for t in result["trials"]] == [0, 1] and result["finished"]
    assert result["trials"][0]["params"] == point  # the enqueued point is tried first
    assert [e["seed"] for e in result["trials"][0]["episodes"]] == [7000, 7001]  # neither training nor evaluation's
    best = TrainConfig.from_yaml(out / "best.yaml")
    chosen = result["trials"][result["best_trial"]]["params"]
    assert (best.ppo.learning_rate, best.reward.step, best.update) == (
        pytest.approx(chosen["learning_rate"]), chosen["step_reward"], f"every:{chosen['update_every']}")
    assert "(best)" in (out / "sweep.md").read_text()
    refused = _script("sweep", toy_config, "--enqueue", json.dumps({**point, "gamma": 0.9}), "--out", tmp_path / "x")
    assert refused.returncode == 2 and "gamma=0.9 lies outside the search space" in refused.stderr
    assert "Traceback" not in refused.stderr


def test_run_trains_on_tiles_and_judges_each_seed_in_the_physics_beside_the_planners(tmp_path, toy_config):
    out = tmp_path / "runs"
    done = _script("run", toy_config, "--seeds", 1, "--jobs", 1, "--zero-shot-episodes", 0, "--out", out)
    assert done.returncode == 0, done.stderr
    seed = TrainConfig.from_yaml(toy_config).seed
    evaluation = json.loads((out / f"seed_{seed}" / "evaluation.json").read_text())
    assert evaluation["backend"] == "physics"
    assert [e["seed"] for e in evaluation["episodes"]] == list(range(5000, 5010))
    planners = json.loads((out / "baselines.json").read_text())
    assert set(planners) == {"grassfire", "boustrophedon"}
    report = (out / "report.md").read_text()
    assert "| learner |" in report and "| grassfire |" in report and "Goal" in report
    # A stopped seed (its summary says interrupted) is trained on, not judged half-trained.
    summary_path = out / f"seed_{seed}" / "summary.json"
    summary = json.loads(summary_path.read_text())
    summary_path.write_text(json.dumps({**summary, "interrupted": True}))
    (out / f"seed_{seed}" / "evaluation.json").unlink()
    again = _script("run", toy_config, "--seeds", 1, "--jobs", 1, "--zero-shot-episodes", 0, "--out", out)
    assert again.returncode == 0, again.stderr
    assert json.loads(summary_path.read_text())["interrupted"] is False
    assert (out / f"seed_{seed}" / "evaluation.json").is_file()


def _results(folder, per_seed_steps, planner_steps):
    """A run.py results folder: seeds with ten evaluation episodes each, and the planners' episodes."""
    def entry(steps):
        return {"episodes": [{"team": {"steps_to_90": s, "steps_to_100": s + 10, "reached_100": 1.0}} for s in steps]}

    for k, steps in enumerate(per_seed_steps):
        (folder / f"seed_{k}").mkdir(parents=True)
        (folder / f"seed_{k}" / "evaluation.json").write_text(json.dumps(entry(steps)))
    (folder / "baselines.json").write_text(json.dumps({p: entry(planner_steps) for p in ("grassfire", "boustrophedon")}))


def test_compare_marks_what_lies_beyond_the_seed_spread_against_the_first_config(tmp_path):
    first, close, far = tmp_path / "first", tmp_path / "close", tmp_path / "far"
    _results(first, [[70, 72], [68, 70], [75, 71]], [60, 62, 58])
    _results(close, [[71, 69], [73, 70], [69, 74]], [60, 62, 58])
    _results(far, [[120, 118], [125, 121], [119, 122]], [60, 62, 58])
    done = _script("compare", first, close, far, "--out", tmp_path / "table.md")
    assert done.returncode == 0, done.stderr
    rows = {line.split(" | ")[0].strip("| "): line for line in (tmp_path / "table.md").read_text().splitlines()
            if line.startswith("| ") and " | 3 | " in line}
    assert rows["first"].split(" | ")[5] == "—"  # the reference of the Δ column
    assert "**" not in rows["close"].split(" | ")[5]  # within the spread
    assert rows["far"].split(" | ")[5].startswith("**+") and "p < 0.001" in rows["far"]  # beyond it, worse
    assert "**+" in rows["first"].split(" | ")[6]  # the learners are slower than grassfire beyond the spread
    missing = _script("compare", tmp_path / "nothing")
    assert missing.returncode == 2 and "run.py" in missing.stderr.strip().splitlines()[-1]
