"""The cleaning task behaves as a user of the testbed relies on."""

import numpy as np
import pytest

import swarm_clean as sc
from swarm_clean import FORWARD, TURN_LEFT, TURN_RIGHT, TileState
from tests.conftest import heading_deg

TILE = 0.2


def centre_error(env, i=0):
    """Distance (m) of robot i from the centre of the tile it is on."""
    layout = env.task.layout
    return float(np.linalg.norm(env.physics.robot_pose(i)[:2] - layout.tile_center(*env.task.tiles[i])))


@pytest.mark.parametrize("heading, delta", [(0, (1, 0)), (90, (0, 1)), (180, (-1, 0)), (270, (0, -1))])
def test_forward_moves_exactly_one_tile(open_arena, heading, delta):
    env = sc.make_env(open_arena, 1, start_poses=[(2, 2, heading)], seed=0)
    env.reset()
    env.step([FORWARD])
    assert tuple(env.task.tiles[0]) == (2 + delta[0], 2 + delta[1])
    assert centre_error(env) < 0.01
    assert abs((heading_deg(env) - heading + 180) % 360 - 180) < 3


def test_turns_change_heading_by_ninety_degrees(open_arena):
    env = sc.make_env(open_arena, 1, start_poses=[(2, 2, 0)], seed=0)
    env.reset()
    env.step([TURN_LEFT])
    assert abs(heading_deg(env) - 90) < 3
    env.step([TURN_LEFT])
    assert abs(abs(heading_deg(env)) - 180) < 3
    env.step([TURN_RIGHT])
    env.step([TURN_RIGHT])
    assert abs(heading_deg(env)) < 3
    assert tuple(env.task.tiles[0]) == (2, 2) and centre_error(env) < 0.01


def test_robot_cannot_enter_an_obstacle_and_is_penalised():
    arena = sc.ArenaSpec(rows=5, cols=5, dirt="none", obstacles=[(3, 2)])
    env = sc.make_env(arena, 1, start_poses=[(2, 2, 0)], seed=0)
    env.reset()
    timestep = env.step([FORWARD])
    stats = env.task.stats()
    assert tuple(env.task.tiles[0]) == (2, 2) and centre_error(env) < 0.02
    assert stats["collisions_per_robot"] == [1]
    assert stats["reward_components"]["collision"] == [-2.0]
    assert timestep.reward[0] == pytest.approx(-0.1 - 2.0)


def test_out_of_bounds_attempt_is_penalised_and_robot_stays(open_arena):
    env = sc.make_env(open_arena, 1, start_poses=[(0, 0, 180)], seed=0)
    env.reset()
    env.step([FORWARD])
    assert tuple(env.task.tiles[0]) == (0, 0)
    assert env.task.stats()["reward_components"]["out_of_bounds"] == [-5.0]
    assert env.task.stats()["reward_components"]["collision"] == [0.0]


def test_robots_block_each_other_and_both_stay_on_their_tiles(open_arena):
    env = sc.make_env(open_arena, 2, start_poses=[(1, 2, 0), (3, 2, 180)], seed=0)
    env.reset()
    env.step([FORWARD, FORWARD])  # both aim at tile (2, 2)
    stats = env.task.stats()
    assert [tuple(t) for t in env.task.tiles] == [(1, 2), (3, 2)]
    assert stats["collisions_per_robot"] == [1, 1]
    assert stats["reward_components"]["collision"] == [-2.0, -2.0]


def test_dirt_is_credited_once_to_the_robot_that_cleaned_it():
    arena = sc.ArenaSpec(rows=5, cols=5, dirt=[(3, 0), (4, 4)], obstacles="none")
    env = sc.make_env(arena, 2, start_poses=[(2, 0, 0), (3, 2, 270)], seed=0)
    env.reset()
    first = env.step([FORWARD, TURN_LEFT])  # robot 0 enters the dirty tile (3, 0)
    env.step([FORWARD, TURN_RIGHT])  # robot 0 moves on to (4, 0); robot 1 faces -y again
    env.step([TURN_LEFT, FORWARD])  # robot 1 reaches (3, 1)
    env.step([TURN_LEFT, FORWARD])  # robot 1 enters the now clean (3, 0)
    stats = env.task.stats()
    assert tuple(env.task.tiles[1]) == (3, 0)
    assert stats["cleaned_per_robot"] == [1, 0]
    assert stats["reward_components"]["cleaned"] == [5.0, 0.0]
    assert first.reward[0] == pytest.approx(-0.1 + 5.0 + 0.2)
    assert stats["dirty_remaining"] == 1
    assert env.task.tile_states()[3, 0] == TileState.CLEAN


def test_episode_terminates_when_the_floor_is_clean():
    arena = sc.ArenaSpec(rows=3, cols=3, dirt=[(2, 1)], obstacles="none")
    env = sc.make_env(arena, 1, start_poses=[(1, 1, 0)], seed=0)
    env.reset()
    timestep = env.step([FORWARD])
    assert timestep.last() and timestep.discount == 0.0


def test_episode_is_truncated_at_max_steps(open_arena):
    env = sc.make_env(sc.ArenaSpec(rows=5, cols=5, dirt=[(4, 4)], obstacles="none"), 1,
                      start_poses=[(0, 0, 0)], max_steps=3, seed=0)
    env.reset()
    steps = [env.step([TURN_LEFT]) for _ in range(3)]
    assert [s.last() for s in steps] == [False, False, True]
    assert steps[-1].discount == 1.0
    assert env.step([TURN_LEFT]).first()  # the next step starts a new episode


def test_stuck_penalty_from_the_fifth_step_on_one_tile(open_arena):
    env = sc.make_env(open_arena, 1, start_poses=[(2, 2, 0)], seed=0)
    env.reset()
    stuck = [env.step([TURN_LEFT]) and env.task.rewards.last_components["stuck"][0] for _ in range(6)]
    assert stuck == [0, 0, 0, 0, -0.5, -0.5]
    env.step([FORWARD])
    assert env.task.rewards.last_components["stuck"][0] == 0


def test_new_tile_bonus_only_on_first_visit(open_arena):
    env = sc.make_env(open_arena, 1, start_poses=[(2, 2, 0)], seed=0)
    env.reset()
    bonuses = []
    for action in (FORWARD, TURN_LEFT, TURN_LEFT, FORWARD, FORWARD):
        env.step([action])
        bonuses.append(env.task.rewards.last_components["new_tile"][0])
    assert bonuses == [0.2, 0, 0, 0, 0.2]  # (3,2) new; back on the start tile; (1,2) new


def test_private_map_holds_only_what_the_robot_perceived():
    arena = sc.ArenaSpec(rows=5, cols=5, dirt=[(3, 2), (0, 4)], obstacles=[(2, 3)])
    env = sc.make_env(arena, 1, start_poses=[(2, 2, 0)], seed=0)
    env.reset()
    known = env.task.private_map(0)
    assert known[3, 2] == TileState.DIRTY and known[2, 3] == TileState.OBSTACLE
    assert known[2, 2] == TileState.CLEAN and known[1, 2] == TileState.CLEAN
    assert known[0, 4] == TileState.UNKNOWN and known[4, 4] == TileState.UNKNOWN
    env.step([FORWARD])
    assert env.task.private_map(0)[3, 2] == TileState.CLEAN
    patch = env.reset().observation[0]["local_map"]
    assert patch.shape == (5, 5) and patch[2, 2] == TileState.CLEAN and patch[3, 2] == TileState.DIRTY


def test_observation_keys_and_paper_state():
    env = sc.make_env(sc.ArenaSpec(), 2, seed=1)
    obs = env.reset().observation
    assert len(obs) == 2
    assert {"tile", "position", "heading", "proximity", "local_map", "private_map"} <= set(obs[0])
    assert obs[0]["proximity"].shape == (8,)
    assert obs[0]["private_map"].shape == (10, 10)
    paper = sc.make_env(sc.ArenaSpec(), 1, observation="paper", start_poses=[(9, 0, 0)], seed=1)
    state = paper.reset().observation[0]
    assert list(state) == ["grid_position"]
    np.testing.assert_allclose(state["grid_position"], [1.0, 0.0])


def test_random_starts_are_distinct_free_tiles_with_cardinal_headings():
    env = sc.make_env(sc.ArenaSpec(), 6, seed=5)
    for _ in range(3):
        env.reset()
        tiles = {tuple(t) for t in env.task.tiles}
        assert len(tiles) == 6 and not tiles & env.task.layout.obstacles
        yaw = np.degrees(env.physics.robot_poses()[:, 2])
        assert np.allclose(np.round(yaw / 90) * 90, yaw, atol=1e-6)


def test_wheels_mode_drives_the_robot(open_arena):
    env = sc.make_env(open_arena, 1, action_mode="wheels", start_poses=[(0, 2, 0)], seed=0)
    env.reset()
    for _ in range(20):  # 2 s at full speed: about 0.26 m
        env.step(np.array([[6.28, 6.28]]))
    assert tuple(env.task.tiles[0]) == (1, 2)
    with pytest.raises(ValueError, match="wheel actions"):
        env.step(np.array([6.28, 6.28]))


def test_stats_report_the_documented_keys():
    env = sc.make_env(sc.ArenaSpec(), 2, seed=0)
    env.reset()
    env.step([FORWARD, TURN_LEFT])
    stats = env.task.stats()
    for key in ("dirty_remaining", "cleaned_per_robot", "collisions_per_robot", "coverage", "reward_components"):
        assert key in stats
    total = np.sum([stats["reward_components"][k] for k in stats["reward_components"]], axis=0)
    np.testing.assert_allclose(total, stats["reward_per_robot"])
    assert 0 < stats["coverage"] <= 1


def test_same_seed_same_rollout():
    def rollout(seed):
        env = sc.make_env(sc.ArenaSpec(), 2, seed=seed)
        rng = np.random.RandomState(0)
        trace = [env.reset().observation]
        for _ in range(6):
            ts = env.step(rng.randint(0, 3, size=2))
            trace.append((ts.observation, ts.reward, env.physics.robot_poses()))
        return trace

    a, b, c = rollout(7), rollout(7), rollout(8)
    for x, y in zip(a[1:], b[1:]):
        for ox, oy in zip(x[0], y[0]):
            for key in ox:
                np.testing.assert_array_equal(ox[key], oy[key])
        np.testing.assert_array_equal(x[1], y[1])
        np.testing.assert_array_equal(x[2], y[2])
    assert not np.array_equal(a[0][0]["proximity"], c[0][0]["proximity"])


@pytest.mark.parametrize("kwargs, message", [
    (dict(n_robots=0), "n_robots"),
    (dict(n_robots=99), "free tiles"),
    (dict(action_mode="joystick"), "action_mode"),
    (dict(observation="camera"), "observation"),
    (dict(start_poses=[(2, 2, 0)]), "obstacle"),
    (dict(start_poses=[(12, 0, 0)]), "outside"),
    (dict(n_robots=2, start_poses=[(0, 0, 0), (0, 0, 90)]), "two robots"),
    (dict(start_poses=[(0, 0, 45)]), "multiple of 90"),
    (dict(max_steps=0), "max_steps"),
])
def test_bad_env_arguments_name_what_is_wrong(kwargs, message):
    kwargs.setdefault("n_robots", 1)
    with pytest.raises(ValueError, match=message):
        sc.make_env(sc.ArenaSpec(), **kwargs)


def test_bad_discrete_action_is_rejected(open_arena):
    env = sc.make_env(open_arena, 2, seed=0)
    env.reset()
    with pytest.raises(ValueError, match="FORWARD"):
        env.step([0, 3])


def test_reward_config_validation():
    with pytest.raises(ValueError, match="stepp"):
        sc.RewardConfig.from_dict({"stepp": -1})
    with pytest.raises(ValueError, match="proximity_threshold"):
        sc.RewardConfig(proximity_threshold=5000)


def test_proximity_penalty_fires_near_a_wall_when_enabled(open_arena):
    reward = sc.RewardConfig(proximity=-0.5, proximity_threshold=300)
    env = sc.make_env(open_arena, 1, start_poses=[(0, 2, 180)], reward=reward, seed=0)
    env.reset()
    env.step([FORWARD])  # drives into the west wall and backs off
    assert env.task.rewards.last_components["proximity"][0] == -0.5
    env.step([TURN_LEFT])
    assert env.task.rewards.last_components["proximity"][0] == 0.0


@pytest.mark.parametrize("kwargs, named", [
    (dict(start_poses=[(0.5, 0.7, 0)]), "start_poses.ix"),
    (dict(start_poses=[(1, 1, "north")]), "start_poses.heading"),
    (dict(seed=1.5), "seed"),
    (dict(seed=-1), "seed"),
    (dict(wheel_period=float("inf")), "wheel_period"),
    (dict(reward={"stepp": 1.0}), "stepp"),
    (dict(reward=3), "reward"),
])
def test_make_env_names_a_bad_argument(kwargs, named):
    with pytest.raises(ValueError, match=named):
        sc.make_env(sc.ArenaSpec(4, 4), 1, **kwargs)


def test_make_env_takes_a_reward_mapping():
    env = sc.make_env(sc.ArenaSpec(4, 4), 1, reward={"step": -0.5}, seed=0)
    env.reset()
    assert env.step(np.array([TURN_LEFT])).reward[0] == pytest.approx(-0.5)


def test_complex_wheel_speeds_are_refused():
    env = sc.make_env(sc.ArenaSpec(4, 4), 1, action_mode="wheels", seed=0)
    env.reset()
    with pytest.raises(ValueError, match="real numbers"):
        env.step(np.array([[1 + 2j, 1.0]]))


@pytest.mark.parametrize("field, value", [("n_robots", 0), ("max_steps", 0), ("patch_radius", -1),
                                          ("wheel_period", 0.0), ("perception", "ring"), ("compass", "yes")])
def test_make_env_and_settings_reject_the_same_bad_value_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field) as direct:
        sc.make_env(sc.ArenaSpec(rows=4, cols=4), **({"n_robots": 1} | {field: value}))
    with pytest.raises(ValueError, match=field) as settings:
        sc.EnvSettings(arena=sc.ArenaSpec(rows=4, cols=4), **{field: value})
    assert str(direct.value).split(".", 1)[-1] == str(settings.value).split(".", 1)[-1]
