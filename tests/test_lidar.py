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


def _map_by_numpy(rings, positions, dirs, knowledge, learned_at, mapped, step):
    """The mapping rule, sample by sample over every beam in plain numpy (what ``LidarRings.map`` must equal)."""
    n, (cols, rows) = knowledge.shape[0], knowledge.shape[1:]
    origin = (positions[:, None, :] + rings.half) * rings.per_tile
    distances, hit = rings.distances[0], rings.hit_static[0]
    open_ = rings.samples[None, None, :] <= (distances - rings.margin)[:, :, None]
    along = origin[:, :, None, :] + dirs[:, :, None, :] * (rings.samples * rings.per_tile)[None, None, :, None]
    ends = origin + (dirs * distances[:, :, None] - rings.margin * rings.normals[0]) * rings.per_tile
    for i in range(n):
        for points, wanted in ((along[i][open_[i]], (TileState.UNKNOWN,)),
                               (ends[i][hit[i]], (TileState.UNKNOWN, TileState.FREE))):
            for x, y in np.floor(points).astype(np.int64).tolist():
                if 0 <= x < cols and 0 <= y < rows and knowledge[i, x, y] in wanted:
                    knowledge[i, x, y] = TileState.FREE if len(wanted) == 1 else TileState.OBSTACLE
                    learned_at[i, x, y], mapped[i, x, y] = step, True


@pytest.mark.parametrize("unknown_share", [0.02, 0.1, 0.6])
def test_the_compiled_mapping_equals_the_rule_sample_by_sample_with_few_or_many_unknown_tiles(unknown_share):
    # Robots anywhere (the physics' poses), maps mostly known: the beams that pass no UNKNOWN tile are skipped.
    from swarm_clean.task.features.lidar import LidarRings

    layout = sc.ArenaSpec(rows=9, cols=11, seed=2).layout()
    rng = np.random.default_rng(3)
    rings = LidarRings(sc.LidarConfig(beams=72, range=2.5), 1, 4, layout)
    for trial in range(20):
        positions = rng.uniform(-1.0, 1.0, size=(4, 2)) * np.array(layout.size) / 2
        dirs = rings.directions(rng.uniform(-np.pi, np.pi, size=4))
        rings.distances[0] = rng.uniform(0.0, 2.5, size=(4, 72))
        rings.hit_static[0] = rng.random((4, 72)) < 0.7
        rings.normals[0] = np.array([(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)])[rng.integers(0, 4, (4, 72))]
        knowledge = rng.choice([1, 2, 3, 4], size=(4,) + layout.shape).astype(np.int8)
        knowledge[rng.random(knowledge.shape) < unknown_share] = TileState.UNKNOWN
        expected = [knowledge.copy(), np.full(knowledge.shape, -1, np.int32), np.zeros(knowledge.shape, bool)]
        _map_by_numpy(rings, positions, dirs, *expected, trial)
        learned_at, rings.mapped[0] = np.full(knowledge.shape, -1, np.int32), False
        rings.map(np.zeros(1, np.int64), positions[None], dirs[None], knowledge[None], 0, learned_at[None],
                  np.array([trial]))
        assert np.array_equal(knowledge, expected[0]) and np.array_equal(learned_at, expected[1])
        assert np.array_equal(rings.mapped[0], expected[2])
