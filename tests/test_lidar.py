"""The LiDAR reads the distance to what surrounds the robot and maps it into the robot's private map."""

import numpy as np
import pytest

import swarm_clean as sc
from swarm_clean.task.tilemaps import TileMaps, TileState, merge_maps

SQUARE = "\n".join(["#########"] + ["#.......#"] * 7 + ["#########"])  # 7 x 7 floor inside walls


def _square_env(noise, heading=0, seed=0):
    env = sc.make_env(sc.ArenaSpec.from_map(SQUARE), 1, lidar=sc.LidarConfig(beams=36, noise=noise),
                      start_poses=[(4, 4, heading)], seed=seed)
    return env, env.reset()


@pytest.mark.parametrize("heading", [0, 90])
def test_readings_match_the_walls_in_every_direction(heading):
    half = 3.5 * 0.2  # from the centre tile to each wall's face
    angles = 2 * np.pi * np.arange(36) / 36 + np.radians(heading)
    expected = half / np.maximum(np.abs(np.cos(angles)), np.abs(np.sin(angles)))
    _, exact = _square_env(0.0, heading)
    assert exact.observation[0]["lidar"] == pytest.approx(expected, abs=1e-4)
    _, noisy = _square_env(0.01, heading)
    errors = noisy.observation[0]["lidar"] - expected
    assert np.abs(errors).max() < 0.045 and 0.003 < errors.std() < 0.02


def test_noise_is_seeded():
    readings = [_square_env(0.01, seed=s)[1].observation[0]["lidar"] for s in (1, 1, 2)]
    assert (readings[0] == readings[1]).all() and not (readings[0] == readings[2]).all()


def test_mapping_marks_the_wall_ahead_and_the_free_tiles_before_it():
    # The robot faces east along a corridor; a wall 5 tiles ahead, a room beyond it.
    text = "B....#...\n#########"
    env = sc.make_env(sc.ArenaSpec.from_map(text), 1, lidar=sc.LidarConfig(noise=0.01), perception="tile",
                      start_poses=[(0, 1, 0)], seed=0)
    env.reset()
    known = env.task.private_map(0)[:, 1]  # the corridor's row, ix = 0..8
    assert known[0] == TileState.CLEAN  # the base, under the robot
    assert (known[1:5] == TileState.FREE).all()  # seen from afar: floor, dirt unknown
    assert known[5] == TileState.OBSTACLE
    assert (known[6:] == TileState.UNKNOWN).all()  # behind the wall
    stats = env.task.stats()["lidar"]
    assert stats["mapping_accuracy"] == [1.0] and stats["cells_mapped"][0] >= 5


def test_robots_are_seen_but_not_mapped():
    env = sc.make_env(sc.ArenaSpec.from_map("........"), 2, lidar=sc.LidarConfig(noise=0.0),
                      start_poses=[(1, 0, 0), (5, 0, 180)], perception="tile", seed=0)
    first = env.reset()
    gap = 4 * 0.2 - 0.037  # centre to the other robot's shell
    assert first.observation[0]["lidar"][0] == pytest.approx(gap, abs=2e-3)
    assert env.task.private_map(0)[5, 0] != TileState.OBSTACLE


def test_low_obstacles_block_the_beams():
    env = sc.make_env(sc.ArenaSpec.from_map("B..o...."), 1, lidar=sc.LidarConfig(noise=0.0),
                      start_poses=[(0, 0, 0)], seed=0)
    first = env.reset()
    assert first.observation[0]["lidar"][0] == pytest.approx(2.5 * 0.2, abs=1e-4)
    assert env.task.private_map(0)[3, 0] == TileState.OBSTACLE


def test_free_ranks_between_unknown_and_dirty_in_the_merge():
    layout = sc.ArenaSpec(rows=1, cols=3, dirt="none", obstacles="none").layout()
    maps = TileMaps(layout, 2)
    maps.knowledge[0] = [[int(TileState.FREE)], [int(TileState.FREE)], [int(TileState.UNKNOWN)]]
    maps.knowledge[1] = [[int(TileState.UNKNOWN)], [int(TileState.DIRTY)], [int(TileState.FREE)]]
    maps.learned_at[:] = 1
    merge_maps(maps.knowledge, maps.learned_at, np.array([[False, True], [True, False]]))
    assert maps.knowledge[0, :, 0].tolist() == [TileState.FREE, TileState.DIRTY, TileState.FREE]
    assert maps.knowledge[1, :, 0].tolist() == [TileState.FREE, TileState.DIRTY, TileState.FREE]


def test_observation_spec_covers_the_readings_and_free_tiles():
    env, first = _square_env(0.01)
    spec = env.observation_spec()[0]
    assert spec["lidar"].shape == (36,) and spec["local_map"].maximum == int(TileState.FREE)
    for key, value in first.observation[0].items():
        spec[key].validate(value)


def test_bad_lidar_configs_name_the_field():
    with pytest.raises(ValueError, match="beams"):
        sc.LidarConfig(beams=0)
    with pytest.raises(ValueError, match="range"):
        sc.LidarConfig(range=0.01)
    with pytest.raises(ValueError, match="rays"):
        sc.LidarConfig.from_dict({"rays": 8})


def test_map_observations_stay_inside_their_specs_and_spaces_with_free_cells():
    import swarm_clean as sc
    from swarm_clean.maps import rooms
    from swarm_clean.task.observations import flat_observation_space, flatten_observation

    env = sc.make_env(rooms.generate(1, 0), 1, battery=sc.BatteryConfig(), lidar=sc.LidarConfig(beams=36), seed=0)
    spec = env.observation_spec()[0]
    space = flat_observation_space(env)
    timestep = env.reset()
    for _ in range(3):
        observation = timestep.observation[0]
        assert (observation["private_map"] == sc.TileState.FREE).any()  # the LiDAR mapped free cells
        for key in ("local_map", "private_map"):
            spec[key].validate(observation[key])
        assert space.contains(flatten_observation(observation))
        timestep = env.step([0])
