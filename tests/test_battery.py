"""The battery: it drains with work, a depleted robot stops, the base charges, and the way home pays only when due."""

import numpy as np
import pytest

import swarm_clean as sc
from swarm_clean import FORWARD, TURN_LEFT
from swarm_clean.maps import rooms
from swarm_clean.task.features.battery import BatteryConfig

CORRIDOR = "Bdddd"  # one row: the base at the west end, facing east


def _env(config, text=CORRIDOR, n_robots=1, **kwargs):
    kwargs.setdefault("reward", sc.RewardConfig.vacuum())
    env = sc.make_env(sc.ArenaSpec.from_map(text), n_robots, battery=config, seed=0, **kwargs)
    return env, env.reset()


def _level(env):
    return env.task.stats()["battery"]["level"]


def test_robots_start_on_their_bases_facing_into_the_room():
    env, first = _env(BatteryConfig(), text="B....\n....B\n.....", n_robots=2)
    assert env.task.tile_list == [(0, 2), (4, 1)]
    headings = [np.degrees(np.arctan2(*o["heading"])) % 360 for o in first.observation]
    assert headings == pytest.approx([0.0, 180.0], abs=1e-6)
    assert [o["docked"][0] for o in first.observation] == [1.0, 1.0]
    assert first.observation[0]["battery"][0] == 1.0 and first.observation[0]["base"] == pytest.approx([0, 0, 0])


def test_driving_drains_more_than_idling_and_never_below_zero():
    levels = {}
    for name, wheels in (("drive", 5.0), ("idle", 0.0)):
        env, _ = _env(BatteryConfig(), action_mode="wheels", start_poses=[(2, 0, 0)])  # off the base
        for _ in range(20):
            env.step(np.full((1, 2), wheels))
        levels[name] = _level(env)[0]
    assert levels["drive"] < levels["idle"] < 1.0
    env, _ = _env(BatteryConfig(capacity=0.01), action_mode="wheels", max_steps=100)
    for _ in range(60):
        timestep = env.step(np.full((1, 2), 5.0))
        assert _level(env)[0] >= 0.0
        if timestep.last():
            break
    assert env.task.stats()["battery"]["depleted"] == [True] and _level(env) == [0.0]


def test_a_depleted_robot_does_not_move():
    config = BatteryConfig(capacity=0.05, per_metre=1.0, per_radian=0.0)  # one tile empties it
    env, _ = _env(config, text="B....\nB....", n_robots=2)
    env.step([FORWARD, TURN_LEFT])  # robot 1 turns on its base, charging: it keeps the episode going
    assert env.task.stats()["battery"]["depleted"] == [True, False]
    before = env.physics.robot_pose(0)
    for _ in range(3):
        timestep = env.step([FORWARD, TURN_LEFT])
    assert not timestep.last() and env.task.stats()["battery"]["depleted"] == [True, False]
    assert np.allclose(env.physics.robot_pose(0), before, atol=1e-3)
    wheels, _ = _env(config, text="B....\nB....", n_robots=2, action_mode="wheels")
    drive = np.array([[5.0, 5.0], [0.0, 0.0]])
    while not wheels.task.stats()["battery"]["depleted"][0]:
        wheels.step(drive)
    wheels.step(drive)  # its wheels stopped: it comes to rest
    x_before = wheels.physics.robot_pose(0)[0]
    for _ in range(3):
        wheels.step(drive)
    assert wheels.physics.robot_pose(0)[0] == pytest.approx(x_before, abs=1e-3)


def test_docking_charges():
    config = BatteryConfig(per_metre=1.0, per_radian=0.0, idle_per_second=0.0, charge_per_second=0.01)
    env, _ = _env(config)
    for action in (FORWARD, TURN_LEFT, TURN_LEFT, FORWARD):  # out one tile and back onto the base
        env.step([action])
    assert env.task.stats()["battery"]["docked"] == [True]
    back = _level(env)[0]
    assert back < 0.7
    env.step([TURN_LEFT])
    env.step([TURN_LEFT])
    assert _level(env)[0] > back


def _out_and_back(config):
    env, _ = _env(config)
    bonuses = []
    for action in (FORWARD, TURN_LEFT, TURN_LEFT, FORWARD):
        timestep = env.step([action])
        bonuses.append(env.task.rewards.last_components["return_bonus"][0])
    return env, timestep, bonuses


def test_the_return_bonus_needs_a_return_with_low_battery_or_the_work_done():
    cheap = BatteryConfig(per_metre=1.0, per_radian=0.0, idle_per_second=0.0, charge_per_second=0.0)
    env, timestep, bonuses = _out_and_back(cheap)  # back with 60 % left and 1 of 4 tiles clean
    assert bonuses == [0.0] * 4 and not timestep.last()
    assert env.task.stats()["battery"]["returned"] == [False]

    costly = BatteryConfig(per_metre=2.1, per_radian=0.0, idle_per_second=0.0, charge_per_second=0.0)
    env, timestep, bonuses = _out_and_back(costly)  # back with 16 % left
    assert bonuses[:3] == [0.0] * 3 and bonuses[3] == pytest.approx(10.0 * 0.25)
    assert env.task.stats()["battery"]["returned"] == [True]
    assert timestep.last() and timestep.discount == 0.0

    turning = BatteryConfig(per_metre=0.0, per_radian=0.135, idle_per_second=0.0, charge_per_second=0.0)
    env, _ = _env(turning)  # low battery on the base without ever leaving it: not a return
    for _ in range(4):
        env.step([TURN_LEFT])
    assert _level(env)[0] < 0.2
    assert env.task.rewards.totals["return_bonus"][0] == 0.0 and env.task.stats()["battery"]["returned"] == [False]


def test_work_done_and_docked_is_a_return():
    env, _ = _env(BatteryConfig(), text="Bd")
    env.step([FORWARD])
    env.step([TURN_LEFT])
    env.step([TURN_LEFT])
    timestep = env.step([FORWARD])
    assert env.task.rewards.last_components["return_bonus"][0] == pytest.approx(10.0)
    assert timestep.last() and timestep.discount == 0.0


def test_cleaning_everything_does_not_end_the_episode_until_the_robot_is_home():
    env, _ = _env(BatteryConfig(), text="Bd")
    timestep = env.step([FORWARD])
    assert env.task.maps.dirty_remaining == 0 and not timestep.last()


def test_nudge_home_and_linger_when_due():
    env, _ = _env(BatteryConfig(), text="Bddd")
    env.step([FORWARD])
    env.step([FORWARD])
    env.step([FORWARD])  # all clean: from now on it should head home
    components = env.task.rewards.last_components
    assert components["linger"][0] == -0.25 and components["base_nudge"][0] == pytest.approx(-1.0)
    env.step([TURN_LEFT])
    env.step([TURN_LEFT])
    env.step([FORWARD])
    assert env.task.rewards.last_components["base_nudge"][0] == pytest.approx(1.0)


def test_depletion_is_paid_once_and_a_depleted_team_ends_the_episode():
    env, _ = _env(BatteryConfig(capacity=0.001), text="B...\n....", n_robots=2)
    timestep = env.step([FORWARD, FORWARD])
    assert env.task.rewards.last_components["depletion"].tolist() == [-10.0, -10.0]
    assert timestep.last() and timestep.discount == 0.0


def test_bad_battery_configs_name_the_field():
    with pytest.raises(ValueError, match="per_metre"):
        BatteryConfig(per_metre=-1)
    with pytest.raises(ValueError, match="low_battery"):
        BatteryConfig(low_battery=2)
    with pytest.raises(ValueError, match="wattage"):
        BatteryConfig.from_dict({"wattage": 3})
    with pytest.raises(ValueError, match="charging base"):
        sc.make_env(sc.ArenaSpec(), 1, battery=BatteryConfig())


def test_battery_on_generated_rooms_flattens_through_the_adapter():
    env = sc.gym_env(arena=rooms.generate(2, 0), battery=BatteryConfig(), lidar=sc.LidarConfig(beams=12), seed=0)
    observation, _ = env.reset(seed=0)
    assert env.observation_space.contains(observation)


# --- in a batch of tile arenas ------------------------------------------------------------------
BASED = {2: sc.ArenaSpec.from_map("#######\n#B.d..#\n#.d.o.#\n#..dd.#\n#B..d.#\n#######"),
         6: sc.ArenaSpec.from_map("########\n#B.d...#\n#.d.o.d#\n#..dd..#\n#B..d..#\n#.d...B#\n########")}


@pytest.mark.parametrize("n_robots", [2, 6])
@pytest.mark.parametrize("config, options", [
    (BatteryConfig(per_metre=3.0, per_radian=1.0), {}),  # they run out within a few steps: depletion ends it
    (BatteryConfig(return_threshold=0.0, charge_per_second=0.05), {"compass": True}),  # out and back: returned
    (BatteryConfig(per_metre=1.0, low_battery=0.6), {"comm": {"mode": "ideal", "range": 3.0}, "ego_map": True,
                                                     "marks": {"kind": "visited"}, "reward": sc.RewardConfig.vacuum()}),
])
def test_batched_battery_equals_separate_tile_envs_step_by_step_through_autoreset(n_robots, config, options):
    from tests.batch_checks import play
    happened = (lambda stats: sum(stats["battery"]["depleted"]) + sum(stats["battery"]["returned"]))
    play(BASED[n_robots], n_robots, dict(options, battery=config), happened, max_steps=14)


def test_same_step_autoreset_and_begin_with_the_battery():
    from tests.batch_checks import begin_against_singles, same_step_against_next_step
    config = BatteryConfig(per_metre=1.0, low_battery=0.6)
    kwargs = {"arena": BASED[2], "n_robots": 2, "n_arenas": 2, "seed": 3, "max_steps": 6, "battery": config}
    _, same, _ = same_step_against_next_step(kwargs, np.array([[0, 1], [2, 0]]), 6)
    assert same.final_stats[0]["battery"]["level"] != [1.0, 1.0] and same.stats(0)["battery"]["level"] == [1.0, 1.0]
    begin_against_singles(BASED[6], 6, {"battery": config}, [5, 9], np.array([[0, 0, 1, 2, 0, 0], [1, 0, 0, 0, 2, 0]]),
                          10)


def test_a_batch_with_a_battery_needs_a_base():
    with pytest.raises(ValueError, match="charging base") as error:
        sc.make_batch_env(n_robots=2, n_arenas=2, battery={})
    assert "\n" not in str(error.value)
