"""experiments/vacuum_compare.py and the vacuum control configs: what the comparison calls beyond the spread."""

import importlib.util
import sys
from pathlib import Path

import pytest

from swarm_clean.learn.config import TrainConfig

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"


@pytest.fixture(scope="module")
def compare():
    sys.path.insert(0, str(EXPERIMENTS))
    try:
        spec = importlib.util.spec_from_file_location("vacuum_compare", EXPERIMENTS / "vacuum_compare.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(EXPERIMENTS))
    return module


def episode(policy, run, success, clean):
    return {"policy": policy, "run": run, "level": 0, "room_seed": 5000, "robots": 1, "success": success,
            "returned": success, "depleted": 1 - success, "clean": clean, "battery_left": 0.5, "collisions": 0,
            "coverage": clean, "steps": 100}


def test_differences_flag_the_spread_the_seeds_and_fisher(compare):
    rows = [episode("a", f"seed_{s}", 0, 0.50 + 0.01 * k) for s in (1, 2) for k in range(10)]
    rows += [episode("b", f"seed_{s}", 1, 0.90 + 0.01 * k) for s in (1, 2) for k in range(10)]
    found = {d["figure"]: d for d in compare.differences(rows, "a", "b")}
    success = found["success"]
    assert success["difference"] == 1.0 and success["exceeds_spread"] and success["seeds_separate"]
    assert success["fisher_p"] < 1e-6
    assert found["clean"]["fisher_p"] is None and found["clean"]["exceeds_spread"]
    assert not found["steps"]["exceeds_spread"] and not found["steps"]["seeds_separate"]
    assert "robots_returned" not in found  # a figure the rows lack is left out, not made up


def test_overlapping_seeds_do_not_separate(compare):
    rows = [episode("a", "seed_1", k % 2, 0.8) for k in range(10)] + [episode("a", "seed_2", 0, 0.8)] * 10
    rows += [episode("b", "seed_1", 1, 0.8)] * 10 + [episode("b", "seed_2", k % 2, 0.8) for k in range(10)]
    success = {d["figure"]: d for d in compare.differences(rows, "a", "b")}["success"]
    assert success["a seeds"] == {"seed_1": 0.5, "seed_2": 0.0}
    assert not success["seeds_separate"] and not success["exceeds_spread"]


@pytest.mark.parametrize("control, twin", [("vacuum_imitation_only_small.yaml", "vacuum_curriculum_small.yaml"),
                                           ("vacuum_team_imitation_only_small.yaml", "vacuum_team_small.yaml")])
def test_imitation_only_controls_match_their_twin_but_for_the_ppo_episodes(control, twin):
    control, twin = TrainConfig.from_yaml(EXPERIMENTS / control), TrainConfig.from_yaml(EXPERIMENTS / twin)
    assert all(control.imitation.is_imitation_episode(e, seed) for seed in (11, 12) for e in range(1, 251))
    assert control.env_settings() == twin.env_settings()
    assert (control.ppo, control.curriculum, control.robots) == (twin.ppo, twin.curriculum, twin.robots)
    assert (control.imitation.expert, control.imitation.epochs, control.imitation.memory) == (
        twin.imitation.expert, twin.imitation.epochs, twin.imitation.memory)


def test_a_variant_with_one_seed_is_not_judged(compare):
    rows = [episode("a", f"seed_{s}", s % 2, 0.5 + 0.1 * s) for s in (1, 2) for _ in range(5)]
    rows += [episode("b", "seed_1", 1, 0.99)] * 5
    clean = {d["figure"]: d for d in compare.differences(rows, "a", "b")}["clean"]
    assert clean["exceeds_spread"] is None and clean["welch_p"] is None
    assert "n/a (one seed)" in compare.differences_table([clean], "a", "b")
