"""The LiDAR in a batch of tile arenas: B arenas equal B single tile envs with a LiDAR, seed for seed, bit for bit."""

import numpy as np
import pytest

import swarm_clean as sc
from swarm_clean.maps import rooms
from swarm_clean.task.batch import BatchEnv, estimated_bytes
from swarm_clean.task.features.lidar import LidarConfig
from swarm_clean.task.looped import LoopedBatchEnv
from tests.batch_checks import FLOORS, begin_against_singles, play, same_step_against_next_step


def _mapped(stats) -> int:
    return sum(stats["lidar"]["cells_mapped"])


@pytest.mark.parametrize("n_robots", [2, 6])
@pytest.mark.parametrize("mapping", [True, False])
def test_batched_lidar_equals_separate_tile_envs_step_by_step_through_autoreset(n_robots, mapping):
    lidar = LidarConfig(beams=24, range=1.5, noise=0.02, mapping=mapping)
    happened = _mapped if mapping else (lambda stats: _mapped(stats) == 0)  # without mapping nothing is mapped
    play(FLOORS[n_robots], n_robots, {"lidar": lidar}, happened)


def test_the_default_lidar_with_noise_clipped_at_its_range_equals_separate_tile_envs():
    play(FLOORS[2], 2, {"lidar": LidarConfig(noise=0.3, range=0.5)}, _mapped, max_steps=8)


@pytest.mark.parametrize("options", [{"observation": "paper", "compass": True}, {"observation": "portable",
                                     "perception": "tile", "ego_map": True, "blocked": True, "patch_radius": 3}])
def test_the_lidar_in_the_other_observation_modes_equals_separate_tile_envs(options):
    # The paper mode's batch gives the features' entries too, as its single envs do.
    play(FLOORS[2], 2, {"lidar": LidarConfig(beams=16, noise=0.05), **options}, _mapped)


def test_the_vacuums_settings_lidar_battery_and_marks_together_equal_separate_tile_envs():
    # The vacuum's LiDAR and battery (experiments/vacuum_team.yaml) on a generated room, with marks on top.
    options = {"lidar": LidarConfig(beams=36, range=2.0, noise=0.01), "battery": sc.BatteryConfig(capacity=0.03),
               "marks": sc.MarkConfig(kind="dirt_seen"), "patch_radius": 5}
    play(rooms.generate(2, seed=4, bases=2), 2, options,
         lambda stats: _mapped(stats) * stats["marks"]["deposits"] * any(stats["battery"]["depleted"]))


@pytest.mark.parametrize("comm", [sc.CommConfig(mode="ideal", range=3.0),
                                  sc.CommConfig(mode="rt_aloha", range=2.5, p=0.5, error=0.1)])
def test_the_lidars_mapping_is_stamped_for_the_radio_and_sent_as_its_single_envs(comm):
    play(FLOORS[6], 6, {"lidar": LidarConfig(beams=16), "comm": comm, "compass": True},
         lambda stats: stats["comm"]["deliveries"] * _mapped(stats))


def test_the_batchs_robots_see_each_other_and_map_nothing_there():
    batch = sc.make_batch_env(FLOORS[6], 6, n_arenas=4, seed=1, lidar=LidarConfig(beams=36, noise=0.0))
    batch.reset()
    rings = batch.lidar.rings
    robots_seen = (rings.distances < 2.0) & ~rings.hit_static
    assert robots_seen.any() and rings.hit_static.any()


def test_same_step_autoreset_keeps_the_lidars_last_readings_and_stats_and_scans_the_next_episode():
    kwargs = {"arena": FLOORS[2], "n_robots": 2, "n_arenas": 2, "seed": 3, "max_steps": 5,
              "lidar": {"beams": 12, "noise": 0.05}}
    _, same, restarted = same_step_against_next_step(kwargs, np.array([[0, 1], [2, 0]]), 5)
    assert sum(same.final_stats[0]["lidar"]["cells_mapped"]) > sum(same.stats(0)["lidar"]["cells_mapped"]) > 0
    assert restarted["lidar"].shape == (2, 2, 12)


def test_begin_plays_each_arenas_own_seed_with_the_lidar():
    begin_against_singles(FLOORS[6], 6, {"lidar": LidarConfig(beams=20, noise=0.05)}, [5, 9],
                          np.array([[0, 0, 1, 2, 0, 0], [1, 0, 0, 0, 2, 0]]), 8)


def test_the_vec_env_view_flattens_the_lidar_readings():
    venv = sc.sb3_vec_env(n_robots=2, n_arenas=3, seed=0, max_steps=4, lidar={"beams": 8})
    assert isinstance(venv.batch, BatchEnv)
    obs = venv.reset()
    for _ in range(5):
        assert all(venv.observation_space.contains(row) for row in obs)
        venv.step_async(np.zeros(6, np.int64))
        obs, _, _, _ = venv.step_wait()


def test_a_feature_of_your_own_still_steps_single_envs_beside_the_lidar():
    batch = sc.make_batch_env(n_robots=2, n_arenas=2, seed=0, lidar={"beams": 8}, features=[sc.Feature()])
    assert isinstance(batch, LoopedBatchEnv)


def test_the_memory_estimate_counts_the_beams_and_a_bad_lidar_value_is_a_one_line_error():
    arena = sc.ArenaSpec()
    assert estimated_bytes(arena, 2, 64, lidar_beams=36) > estimated_bytes(arena, 2, 64)
    with pytest.raises(ValueError, match="make_batch_env.lidar") as error:
        sc.make_batch_env(n_robots=2, n_arenas=2, lidar=36)
    assert "\n" not in str(error.value)
    with pytest.raises(ValueError, match="rays"):
        sc.make_batch_env(n_robots=2, n_arenas=2, lidar={"rays": 8})
