"""The whole-map summary: the way to the nearest tile a robot believes unfinished; the finish reward."""

import numpy as np
import pytest

import swarm_clean as sc
from swarm_clean import FORWARD, TURN_LEFT
from swarm_clean.task.tilemaps import TileState


def test_compass_points_at_the_nearest_unknown_or_dirty_tile_in_the_robot_frame():
    arena = sc.ArenaSpec(rows=5, cols=5, dirt=[(4, 2)], obstacles="none")
    env = sc.make_env(arena, 1, start_poses=[(2, 2, 0)], compass=True, seed=0)
    observation = env.reset().observation[0]
    forward, left, distance, found = observation["nearest_target"]
    # The robot perceives its cross; the nearest unknown tiles are 2 tiles away, the lowest (ix, iy) is (0, 2).
    assert found == 1.0 and distance == pytest.approx(2 / 10)
    assert forward == pytest.approx(-0.4 / 1.0) and left == pytest.approx(0.0, abs=1e-3)
    env.step([TURN_LEFT])  # facing +y, the same tile is now to the robot's right... and behind
    forward, left, _, _ = env.step([TURN_LEFT]).observation[0]["nearest_target"]  # facing -x: straight ahead
    assert forward == pytest.approx(0.4, abs=2e-3) and left == pytest.approx(0.0, abs=2e-3)


def test_compass_reads_zero_when_the_robot_believes_the_floor_done():
    arena = sc.ArenaSpec(rows=3, cols=3, dirt=[(0, 0)], obstacles="none")
    env = sc.make_env(arena, 1, start_poses=[(1, 1, 0)], compass=True, seed=0)
    env.reset()
    env.task.maps.knowledge[0] = TileState.CLEAN
    assert env.task.get_observation(env.physics)[0]["nearest_target"].tolist() == [0.0, 0.0, 0.0, 0.0]


def test_compass_is_flattened_by_the_adapters():
    plain = sc.gym_env(arena=sc.ArenaSpec(rows=5, cols=5), seed=0)
    with_compass = sc.gym_env(arena=sc.ArenaSpec(rows=5, cols=5), compass=True, seed=0)
    assert with_compass.observation_space.shape[0] == plain.observation_space.shape[0] + 4
    observation, _ = with_compass.reset(seed=0)
    assert with_compass.observation_space.contains(observation)


def test_finish_reward_is_paid_to_every_robot_when_the_last_dirt_goes():
    arena = sc.ArenaSpec(rows=3, cols=4, dirt=[(2, 1)], obstacles="none")
    env = sc.make_env(arena, 2, start_poses=[(1, 1, 0), (0, 0, 90)], reward=sc.RewardConfig(finish=10.0), seed=0)
    env.reset()
    timestep = env.step([FORWARD, TURN_LEFT])
    assert timestep.last() and env.task.rewards.last_components["finish"].tolist() == [10.0, 10.0]
    assert sc.RewardConfig().finish == 0.0  # off in the reference


def test_compass_must_be_a_flag():
    with pytest.raises(ValueError, match="compass"):
        sc.make_env(compass="yes")


def test_portable_observation_leaves_out_the_position_and_reads_the_same_sensors():
    arena = sc.ArenaSpec(rows=6, cols=7, dirt=0.5, obstacles=3, seed=2)
    local = sc.make_env(arena, 2, ego_map=True, seed=3)
    portable = sc.make_env(arena, 2, observation="portable", ego_map=True, seed=3)
    assert "position" not in portable.observation_spec()[0] and "position" in local.observation_spec()[0]
    for a, b in [(local.reset(), portable.reset())] + [
            (local.step(actions), portable.step(actions)) for actions in ([0, 1], [0, 0], [2, 0], [0, 0])]:
        for robot in range(2):
            expected = {key: value for key, value in a.observation[robot].items() if key != "position"}
            assert list(b.observation[robot]) == list(expected)  # the same entries, in the same order
            for key, value in expected.items():
                assert np.array_equal(b.observation[robot][key], value), key  # IR noise: the same draws
    gym = sc.gym_env(arena=arena, observation="portable", seed=0)
    assert gym.observation_space.shape[0] == sc.gym_env(arena=arena, seed=0).observation_space.shape[0] - 2


def test_portable_compass_measures_in_tiles_and_clips_far_targets():
    arena = sc.ArenaSpec(rows=3, cols=30, dirt=[(29, 1)], obstacles="none")
    floor = sc.make_env(arena, 1, start_poses=[(0, 1, 0)], compass=True, seed=0)
    portable = sc.make_env(arena, 1, start_poses=[(0, 1, 0)], compass=True, observation="portable", seed=0)
    for env in (floor, portable):
        env.reset()
        env.task.maps.knowledge[0] = TileState.CLEAN
        env.task.maps.knowledge[0][5, 1] = TileState.DIRTY  # 5 tiles straight ahead
    forward, left, distance, found = floor.task.get_observation(floor.physics)[0]["nearest_target"]
    assert forward == pytest.approx(5 / 30, abs=1e-3) and distance == pytest.approx(5 / 33)  # scaled by the floor
    forward, left, distance, found = portable.task.get_observation(portable.physics)[0]["nearest_target"]
    assert forward == pytest.approx(5 / 10, abs=1e-3) and distance == pytest.approx(5 / 20) and found == 1.0
    portable.task.maps.knowledge[0][5, 1] = TileState.CLEAN
    portable.task.maps.knowledge[0][29, 1] = TileState.DIRTY  # 29 tiles ahead: beyond the unit, clipped
    forward, left, distance, found = portable.task.get_observation(portable.physics)[0]["nearest_target"]
    assert forward == 1.0 and distance == 1.0 and left == pytest.approx(0.0, abs=1e-2)
    square = sc.ArenaSpec(rows=10, cols=10, dirt=0.5, obstacles=4, seed=1)  # the reference floor's side: no change
    a = sc.make_env(square, 2, compass=True, seed=4).reset().observation
    b = sc.make_env(square, 2, compass=True, observation="portable", seed=4).reset().observation
    assert all(np.array_equal(a[i]["nearest_target"], b[i]["nearest_target"]) for i in range(2))
