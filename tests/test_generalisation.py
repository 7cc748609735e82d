"""experiments/generalisation.py: the interior-wall test map, resumable runs and the results it writes."""

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from swarm_clean.analysis.evaluate import evaluate

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"


@pytest.fixture(scope="module")
def generalisation():
    spec = importlib.util.spec_from_file_location("generalisation", EXPERIMENTS / "generalisation.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["generalisation"] = module  # its dataclass looks its module up while it is made
    try:
        spec.loader.exec_module(module)
        yield module
    finally:
        del sys.modules["generalisation"]


def test_walls_map_is_four_rooms_joined_by_doorways_and_cleanable_without_a_base(generalisation):
    settings = generalisation.test_settings("walls_15x15", 0.1)
    layout = settings.arena.layout()
    assert layout.shape == (15, 15) and settings.n_robots == 3 and settings.max_steps == 150
    walls = layout.wall_mask()
    assert walls[6, 0] and walls[6, 14] and walls[0, 8] and not layout.bases  # interior walls, no base
    assert len(layout.dirt) == int((~walls & ~layout.obstacle_mask()).sum())  # every floor tile starts dirty
    episode = evaluate("grassfire", episodes=1, seed=0, settings=settings).episodes[0]
    assert episode.cleaned_fraction[-1] > 0.3  # the planner gets through the doorways


def test_a_finished_run_is_skipped_and_another_plan_refused(generalisation, monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(generalisation, "TESTS", {"walls_15x15": generalisation.TESTS["walls_15x15"]})
    argv = ["--policies", "mlp", "--imitation", "yes", "--sharing", "independent", "--train-episodes", "2",
            "--train-steps", "6", "--test-scale", "0.01", "--episodes", "1", "--out", str(tmp_path)]
    assert generalisation.main(argv + ["--seeds", "1"]) == 0
    run = tmp_path / "mlp-imitation-independent" / "seed_0"
    assert sorted(p.name for p in run.iterdir()) == ["config.yaml", "metrics.csv", "summary.json", "zero_shot.json"]
    first = (run / "zero_shot.json").stat().st_mtime_ns
    result = json.loads((run / "zero_shot.json").read_text())
    assert len(result["curve"]) == 2 and result["tests"]["walls_15x15"]["max_steps"] == 20
    assert result["cpu_s"]["train"] > 0 and result["cpu_s"]["evaluate"] > 0

    assert generalisation.main(argv + ["--seeds", "2"]) == 0  # adds seed 1, reads seed 0 back
    assert (run / "zero_shot.json").stat().st_mtime_ns == first
    results = json.loads((tmp_path / "results.json").read_text())
    assert [(r["condition"], r["seed"]) for r in results["runs"]] == [
        ("grassfire", None), ("boustrophedon", None), ("random", None), ("mlp-imitation-independent", 0),
        ("mlp-imitation-independent", 1)]
    row = next(r for r in results["rows"] if r["condition"] == "mlp-imitation-independent")
    shares = [r["tests"]["walls_15x15"]["cleaned_share"] for r in results["runs"][3:]]
    assert row["seeds"] == 2 and row["cleaned_share"]["mean"] == pytest.approx(np.mean(shares))
    assert row["cleaned_share"]["std"] == pytest.approx(np.std(shares, ddof=1))
    table = (tmp_path / "results.md").read_text()
    assert "| mlp-imitation-independent | 2 |" in table and "training 2 episodes x 6 steps" in table
    assert (tmp_path / "training_curves.png").stat().st_size > 5_000

    assert generalisation.main(argv + ["--seeds", "5", "--report-only"]) == 0  # trains nothing
    assert not (run.parent / "seed_2").exists()
    assert json.loads((tmp_path / "results.json").read_text())["rows"] == results["rows"]

    capsys.readouterr()
    assert generalisation.main(argv[:-2] + ["--train-steps", "7", "--out", str(tmp_path)]) == 2
    assert "give another --out" in capsys.readouterr().err


def test_separations_name_only_the_pairs_beyond_the_spread(generalisation, monkeypatch):
    from swarm_clean.analysis import spread

    monkeypatch.setattr(generalisation, "TESTS", {"t": None})

    def row(name, values):
        return {"condition": name, "test": "t", "seeds": len(values), "cleaned_share": spread.summary(values)}

    rows = [row("a", [0.88, 0.90, 0.92]), row("one_seed", [0.8]), row("b", [0.65, 0.70, 0.75]),
            row("random", [0.65]), row("c", [0.61, 0.62, 0.63])]
    # b - c is 0.08 (t = 2.7 on ~2 degrees of freedom, p = 0.1) and b - random 0.05: neither is beyond;
    # random (a yardstick) - c is 0.03 against c's tight seeds (t = 5.2, p = 0.04): beyond
    assert generalisation.separations(rows) == {"t": [("a", "b"), ("a", "random"), ("a", "c"), ("random", "c")]}


def test_training_curves_get_a_panel_per_network_and_one_for_the_expert_agreement(generalisation, tmp_path):
    import matplotlib.image

    plan = {"train_episodes": 8, "train_steps": 10, "test_scale": 0.1, "episodes": 1}
    runs = [{"condition": f"{policy}-{variant}", "seed": seed, "curve": list(range(seed, seed + 8)),
             "imitation": [episode == 0 and variant.startswith("imitation") for episode in range(8)],
             "agreement": [0.5 if episode == 0 and variant.startswith("imitation") else None for episode in range(8)]}
            for policy in ("mlp", "relational") for variant in ("rl-independent", "imitation-shared")
            for seed in (0, 1)]
    generalisation.plot_curves(runs[:4], tmp_path / "one.png", plan)  # mlp only: its panel and the agreement
    generalisation.plot_curves(runs, tmp_path / "two.png", plan)  # mlp, relational and the agreement: 2 x 2
    one, two = (matplotlib.image.imread(tmp_path / name) for name in ("one.png", "two.png"))
    assert one.shape[1] == two.shape[1] and two.shape[0] == 2 * one.shape[0]
