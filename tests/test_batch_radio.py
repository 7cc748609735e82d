"""The radio in a batch of tile arenas: B arenas equal B single tile envs with a radio, seed for seed, bit for bit."""

import math

import numpy as np
import pytest

import swarm_clean as sc
from swarm_clean.task.features.radio import CommConfig
from tests.batch_checks import FLOORS, begin_against_singles, play, same_step_against_next_step

MODES = {
    "ideal": CommConfig(mode="ideal", range=2.0),
    "ideal_everyone": CommConfig(mode="ideal", range=math.inf, max_age=3),
    "random_error": CommConfig(mode="random_error", range=3.0, error=0.4),
    "random_error_everyone": CommConfig(mode="random_error", range=math.inf, error=0.2, slots_per_step=2),
    "rt_aloha": CommConfig(mode="rt_aloha", range=2.5, p=0.3),
    "rt_aloha_everyone": CommConfig(mode="rt_aloha", range=math.inf, p=0.5, error=0.1, slots_per_step=3),
    "rt_aloha_no_sense": CommConfig(mode="rt_aloha", range=3.0, p=0.4, carrier_sense=False, max_age=5),
    "rt_aloha_no_sense_everyone": CommConfig(mode="rt_aloha", range=math.inf, p=0.3, carrier_sense=False),
}


def _play(comm, n_robots, options, B=3, seed=7, max_steps=12):
    """A batch with the radio ``comm`` against B single envs (``play``), on ``FLOORS[n_robots]``; the radio delivers."""
    options = dict(options, comm=comm)
    play(FLOORS[n_robots], n_robots, options, lambda stats: stats["comm"]["deliveries"], B, seed, max_steps)


@pytest.mark.parametrize("n_robots", [2, 6])
@pytest.mark.parametrize("mode", sorted(MODES))
def test_batched_radio_equals_separate_tile_envs_step_by_step_through_autoreset(n_robots, mode):
    _play(MODES[mode], n_robots, {})


@pytest.mark.parametrize("comm, options", [
    (MODES["rt_aloha"], {"perception": "tile", "patch_radius": 1, "compass": True}),
    (MODES["random_error"], {"marks": sc.MarkConfig(kind="dirt_seen", decay=0.2), "ego_map": True}),
    (MODES["rt_aloha_everyone"], {"observation": "portable", "blocked": True}),
])
def test_the_radio_with_other_vectorised_features_equals_separate_tile_envs(comm, options):
    _play(comm, 2, options)


def test_same_step_autoreset_keeps_the_radios_last_stats_and_starts_the_next_episode_idle():
    kwargs = {"arena": FLOORS[2], "n_robots": 2, "n_arenas": 2, "seed": 3, "max_steps": 6,
              "comm": {"mode": "rt_aloha", "range": "inf", "p": 0.5}}
    _, same, _ = same_step_against_next_step(kwargs, np.array([[0, 1], [2, 0]]), 6)
    assert same.final_stats[0]["comm"]["slots"] == 6
    assert same.stats(0)["comm"] == {"slots": 0, "attempts": 0, "deliveries": 0, "collisions": 0, "link_errors": 0,
                                     "mean_age": 0.0}


def test_begin_plays_each_arenas_own_seed_with_the_radio():
    comm = CommConfig(mode="random_error", range=math.inf, error=0.5)
    begin_against_singles(FLOORS[6], 6, {"comm": comm}, [5, 9], np.array([[0, 0, 1, 2, 0, 0], [1, 0, 0, 0, 2, 0]]), 8)


def test_a_bad_comm_value_is_a_one_line_error():
    with pytest.raises(ValueError, match="make_batch_env.comm") as error:
        sc.make_batch_env(n_robots=2, n_arenas=2, comm="ideal")
    assert "\n" not in str(error.value)
    with pytest.raises(ValueError, match="CommConfig.p"):
        sc.make_batch_env(n_robots=2, n_arenas=2, comm={"mode": "rt_aloha", "p": 2.0})
