"""The tile backend agrees with the physics at the issue's targets (small floors, short episodes)."""

import json

import numpy as np
import pytest

from swarm_clean.analysis import validate
from swarm_clean.maps.arena import ArenaSpec


def _small_floors(n_robots, seed):
    if n_robots <= 2:
        return {"5x5": ArenaSpec(rows=5, cols=5, dirt=0.5, obstacles=2, seed=seed)}
    return {"8x8": ArenaSpec(rows=8, cols=8, dirt=0.3, obstacles=3, seed=seed)}


@pytest.fixture(scope="module")
def result():
    return validate.validate_backends((2, 6), floors_for=_small_floors, episodes=2, steps=80, seed=3,
                                      identity_steps=150)


def test_one_step_agreement_meets_the_targets(result):
    for case in result["cases"]:
        assert case["robot_steps"] > 0
        assert case["one_step_agreement"] >= validate.ONE_STEP_TARGETS[case["team_size"]], case["examples"][:3]
        assert case["target_met"]


def test_rewards_identical_given_the_same_outcomes(result):
    for case in result["cases"]:
        assert case["reward_agreement"] == 1.0
        assert case["stats_agreement"] == 1.0


def test_ir_error_below_the_noise(result):
    for case in result["cases"]:
        assert case["ir"]["mae_raw"] < case["ir"]["noise_std_raw"]


def test_one_robot_episode_identical_on_both_backends(result):
    identity = result["identity"]
    assert identity["identical"], identity
    assert identity["steps"] == 150


def test_result_is_plain_json(result):
    assert json.loads(json.dumps(result)) == result


def test_a_wrong_rule_is_caught(monkeypatch):
    predict = validate._predict

    def turns_backwards(grid, tile_list, quarter, actions):
        predicted = predict(grid, tile_list, quarter, actions)
        turned = actions != 0
        predicted["quarter"] = np.where(turned, (2 * quarter - predicted["quarter"]) % 4, predicted["quarter"])
        return predicted

    monkeypatch.setattr(validate, "_predict", turns_backwards)
    case = validate.validate_backends((2,), floors_for=_small_floors, episodes=1, steps=30, identity_steps=0)["cases"][0]
    assert case["agreement"]["heading"] < 0.8
    assert case["examples"] and case["examples"][0]["action"] in ("TURN_LEFT", "TURN_RIGHT")


@pytest.mark.parametrize("kwargs", [{"team_sizes": ()}, {"team_sizes": (0,)}, {"episodes": 0}, {"steps": -1}])
def test_bad_settings_are_one_line_errors(kwargs):
    with pytest.raises(ValueError, match="must be"):
        validate.validate_backends(**kwargs)


def test_cli_writes_the_table_and_json(tmp_path, capsys):
    from swarm_clean.interfaces.cli import main

    out = tmp_path / "agreement.json"
    assert main(["validate-backends", "--robots", "1", "--episodes", "1", "--steps", "10", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "reference 10x10" in printed and "identical" in printed
    assert json.loads(out.read_text())["cases"][0]["team_size"] == 1
