"""The radio: channel statistics, the private-map merge, and what a robot learns through make_env."""

import math

import numpy as np
import pytest

import swarm_clean as sc
from swarm_clean.task.features.radio import CommConfig, RadioChannel
from swarm_clean.task.tilemaps import TileState

UNKNOWN, DIRTY, CLEAN, OBSTACLE = (int(s) for s in (TileState.UNKNOWN, TileState.DIRTY, TileState.CLEAN, TileState.OBSTACLE))


def _channel(config, tiles, shape=(6, 6), seed=0):
    layout = sc.ArenaSpec(rows=shape[1], cols=shape[0], dirt="none", obstacles="none").layout()
    channel = RadioChannel(config, len(tiles), layout, np.random.RandomState(seed))
    maps = np.zeros((len(tiles),) + shape, dtype=np.int8)
    learned_at = np.full((len(tiles),) + shape, -1, dtype=np.int32)
    return channel, np.array(tiles), maps, learned_at


def _run(channel, tiles, maps, learned_at, slots):
    for step in range(1, slots + 1):
        channel.exchange(step, tiles, maps, learned_at)
    return channel.stats()


# --- configuration ------------------------------------------------------------------------------
@pytest.mark.parametrize("field, value", [("p", 1.5), ("p", -0.1), ("range", -1.0), ("mode", "csma"),
                                          ("error", 2.0), ("max_age", -3), ("slots_per_step", 0)])
def test_bad_config_names_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        CommConfig(**{field: value})


def test_random_error_mode_needs_an_error():
    with pytest.raises(ValueError, match="error"):
        CommConfig(mode="random_error", error=0.0)


def test_from_dict_rejects_unknown_keys_and_reads_inf_range():
    with pytest.raises(ValueError, match="bandwidth"):
        CommConfig.from_dict({"mode": "ideal", "bandwidth": 3})
    config = CommConfig.from_dict({"mode": "rt_aloha", "range": "inf", "p": 0.1})
    assert config.range == math.inf and config.p == 0.1
    assert CommConfig.from_dict(config.to_dict()) == config


def test_make_env_rejects_a_bad_comm_config():
    with pytest.raises(ValueError, match="unknown comm key"):
        sc.make_env(sc.ArenaSpec(rows=5, cols=5), 2, comm={"mode": "ideal", "radius": 2})
    with pytest.raises(ValueError, match="comm must be"):
        sc.make_env(sc.ArenaSpec(rows=5, cols=5), 2, comm="ideal")


# --- the channel --------------------------------------------------------------------------------
@pytest.mark.parametrize("n", [2, 5, 10])
@pytest.mark.parametrize("p", [0.1, 0.3, 0.5])
def test_rt_aloha_slot_success_matches_slotted_aloha(n, p):
    """All in range, no carrier sense, no error: a slot succeeds with probability N p (1-p)^(N-1)."""
    slots = 6000
    tiles = [(i % 6, i // 6) for i in range(n)]
    config = CommConfig(mode="rt_aloha", range=math.inf, p=p, carrier_sense=False)
    stats = _run(*_channel(config, tiles), slots)
    success = stats["deliveries"] / ((n - 1) * slots)  # a success reaches the other n - 1 robots
    expected = n * p * (1 - p) ** (n - 1)
    assert abs(success - expected) < 4 * math.sqrt(expected * (1 - expected) / slots) + 1e-3
    assert abs(stats["attempts"] / slots - n * p) < 4 * math.sqrt(n * p * (1 - p) / slots)
    # A listener collides when two or more of the other n - 1 robots transmit.
    two_or_more = 1 - (1 - p) ** (n - 1) - (n - 1) * p * (1 - p) ** (n - 2)
    expected_collisions = n * (1 - p) * two_or_more
    assert abs(stats["collisions"] / slots - expected_collisions) < 4 * (n / 2) / math.sqrt(slots)


def test_carrier_sense_keeps_a_robot_quiet_after_its_neighbour_spoke():
    tiles = [(0, 0), (1, 0)]
    with_sense = _run(*_channel(CommConfig(mode="rt_aloha", p=1.0, carrier_sense=True), tiles), 10)
    without = _run(*_channel(CommConfig(mode="rt_aloha", p=1.0, carrier_sense=False), tiles), 10)
    assert without["attempts"] == 20 and without["deliveries"] == 0  # both talk every slot: half duplex
    assert with_sense["attempts"] == 10  # both talk, then both hear a busy channel, and so on


def test_rt_aloha_is_silent_without_neighbours():
    stats = _run(*_channel(CommConfig(mode="rt_aloha", range=2.0, p=1.0), [(0, 0), (5, 5)]), 50)
    assert stats["attempts"] == 0 and stats["deliveries"] == 0


def test_random_error_delivers_one_minus_e_in_range_and_nothing_out_of_range():
    # Robots 0-1-2 within 2 tiles of their neighbours (0 and 2 are 3 apart), robot 3 far away.
    tiles = [(0, 0), (2, 0), (3, 0), (5, 5)]
    links_in_range = 4  # 0<->1 and 1<->2, both directions
    slots, e = 4000, 0.3
    channel, tiles, maps, learned_at = _channel(CommConfig(mode="random_error", range=2.0, error=e), tiles)
    stats = _run(channel, tiles, maps, learned_at, slots)
    assert stats["deliveries"] + stats["link_errors"] == links_in_range * slots
    fraction = stats["deliveries"] / (links_in_range * slots)
    assert abs(fraction - (1 - e)) < 4 * math.sqrt(e * (1 - e) / (links_in_range * slots))
    _, heard_at = channel.last_heard(0)
    assert heard_at[1] > 0 and heard_at[2] == -1 and heard_at[3] == -1
    assert (channel.last_heard(3)[1] == -1).all()


def test_ideal_delivers_every_link_in_range_every_slot_and_ages_stay_zero():
    channel, tiles, maps, learned_at = _channel(CommConfig(mode="ideal", range=math.inf), [(0, 0), (5, 5), (2, 3)])
    stats = _run(channel, tiles, maps, learned_at, 20)
    assert stats["deliveries"] == 6 * 20 and stats["collisions"] == 0 and stats["link_errors"] == 0
    assert stats["mean_age"] == 0.0
    heard_tiles, _ = channel.last_heard(0)
    assert heard_tiles[1].tolist() == [5, 5] and heard_tiles[2].tolist() == [2, 3]


def test_mean_age_grows_when_robots_never_hear_each_other():
    stats = _run(*_channel(CommConfig(mode="ideal", range=1.0), [(0, 0), (5, 5)]), 10)
    assert stats["mean_age"] == pytest.approx(np.mean(np.arange(1, 11)))


def test_same_seed_same_channel():
    config = CommConfig(mode="rt_aloha", range=3.0, p=0.3, error=0.1)
    tiles = [(0, 0), (1, 1), (2, 2), (3, 1)]
    first = _run(*_channel(config, tiles, seed=7), 300)
    again = _run(*_channel(config, tiles, seed=7), 300)
    other = _run(*_channel(config, tiles, seed=8), 300)
    assert first == again and first != other


# --- the merge ---------------------------------------------------------------------------------
def test_merge_clean_wins_unknown_fills_obstacles_join():
    channel, tiles, maps, learned_at = _channel(CommConfig(mode="ideal"), [(0, 0), (1, 0)])
    maps[0, 3, 3], learned_at[0, 3, 3] = DIRTY, 5     # receiver saw dirt ...
    maps[1, 3, 3], learned_at[1, 3, 3] = CLEAN, 2     # ... the sender cleaned it (the dirt is gone for good)
    maps[0, 4, 4], learned_at[0, 4, 4] = CLEAN, 1     # receiver's own clean tile ...
    maps[1, 4, 4], learned_at[1, 4, 4] = DIRTY, 3     # ... a stale DIRTY report must not undo it
    maps[1, 5, 0], learned_at[1, 5, 0] = OBSTACLE, 4  # new to the receiver
    maps[1, 2, 5], learned_at[1, 2, 5] = DIRTY, 6
    channel.exchange(7, tiles, maps, learned_at)
    assert maps[0, 3, 3] == CLEAN and learned_at[0, 3, 3] == 2
    assert maps[0, 4, 4] == CLEAN and maps[1, 4, 4] == CLEAN
    assert maps[0, 5, 0] == OBSTACLE and learned_at[0, 5, 0] == 4
    assert maps[0, 2, 5] == DIRTY and learned_at[0, 2, 5] == 6
    assert maps[0, 0, 5] == UNKNOWN and learned_at[0, 0, 5] == -1
    assert (maps[0] == maps[1]).all()


def test_max_age_ignores_old_content():
    channel, tiles, maps, learned_at = _channel(CommConfig(mode="ideal", max_age=10), [(0, 0), (1, 0)])
    maps[1, 3, 3], learned_at[1, 3, 3] = CLEAN, 2    # 18 slots old at step 20
    maps[1, 4, 4], learned_at[1, 4, 4] = CLEAN, 15   # 5 slots old
    channel.exchange(20, tiles, maps, learned_at)
    assert maps[0, 3, 3] == UNKNOWN and maps[0, 4, 4] == CLEAN


def test_slots_per_step_relays_within_a_step():
    # 0 and 2 are out of each other's range; with two slots 1 passes 2's news on to 0 in one step.
    tiles = [(0, 0), (2, 0), (4, 0)]
    one = _channel(CommConfig(mode="ideal", range=2.0), tiles)
    two = _channel(CommConfig(mode="ideal", range=2.0, slots_per_step=2), tiles)
    for channel, tiles, maps, learned_at in (one, two):
        maps[2, 5, 5], learned_at[2, 5, 5] = CLEAN, 1
        channel.exchange(1, tiles, maps, learned_at)
    assert one[2][0, 5, 5] == UNKNOWN and one[2][1, 5, 5] == CLEAN
    assert two[2][0, 5, 5] == CLEAN and two[0].stats()["slots"] == 2


# --- through make_env ---------------------------------------------------------------------------
ARENA = sc.ArenaSpec(rows=6, cols=6, dirt=[(3, 2), (5, 5)], obstacles="none")
POSES = [(0, 0, 0.0), (3, 0, 90.0)]  # robot 1 faces the dirty tile (3, 2), two tiles ahead


def _drive_robot_1_onto_the_dirt(comm):
    env = sc.make_env(ARENA, 2, comm=comm, start_poses=POSES, seed=3, max_steps=20)
    env.reset()
    for _ in range(2):
        env.step(np.array([sc.TURN_LEFT, sc.FORWARD]))
    return env


def test_a_delivery_puts_the_senders_cleaned_tiles_on_the_receivers_map():
    env = _drive_robot_1_onto_the_dirt(CommConfig(mode="ideal", range=4.0))
    assert env.task.tiles[1].tolist() == [3, 2]
    assert env.task.private_map(1)[3, 2] == CLEAN
    assert env.task.private_map(0)[3, 2] == CLEAN  # robot 0 never went near (3, 2)
    assert env.task.stats()["comm"]["deliveries"] > 0


def test_without_comm_or_out_of_range_the_receiver_never_learns_it():
    for comm in (None, CommConfig(mode="ideal", range=2.0)):
        env = _drive_robot_1_onto_the_dirt(comm)
        assert env.task.private_map(1)[3, 2] == CLEAN
        assert env.task.private_map(0)[3, 2] == UNKNOWN
    assert "comm" not in _drive_robot_1_onto_the_dirt(None).task.stats()


def test_observation_shows_what_the_robot_heard():
    env = sc.make_env(ARENA, 2, comm=CommConfig(mode="ideal", range=4.0), start_poses=POSES, seed=3)
    env.reset()
    timestep = env.step(np.array([sc.TURN_LEFT, sc.FORWARD]))
    # Robot 1, now on (3, 1), saw (3, 2) dirty and (2, 1) clean; robot 0 on (0, 0) heard both.
    assert timestep.observation[0]["private_map"][3, 2] == DIRTY
    assert timestep.observation[0]["local_map"][2 + 2, 2 + 1] == CLEAN  # [dx, dy] = [2, 1]


def test_turning_the_radio_on_keeps_the_seeded_start():
    plain = sc.make_env(ARENA, 3, seed=11)
    radio = sc.make_env(ARENA, 3, seed=11, comm=CommConfig(mode="rt_aloha", range=math.inf))
    plain.reset()
    radio.reset()
    assert plain.task.tiles.tolist() == radio.task.tiles.tolist()


def test_the_radio_changes_maps_only_not_motion_or_rewards():
    actions = np.random.RandomState(0).randint(0, 3, size=(6, 3))
    runs = []
    for comm in (None, CommConfig(mode="rt_aloha", range=math.inf, p=0.5)):
        env = sc.make_env(ARENA, 3, seed=5, comm=comm)
        env.reset()
        rewards = [env.step(a).reward for a in actions]
        runs.append((np.array(rewards), env.physics.robot_poses(), env.task.maps.knowledge.copy()))
    (plain_rewards, plain_poses, plain_maps), (radio_rewards, radio_poses, radio_maps) = runs
    np.testing.assert_array_equal(plain_rewards, radio_rewards)
    np.testing.assert_array_equal(plain_poses, radio_poses)
    assert (radio_maps >= plain_maps).all() and (radio_maps > plain_maps).any()


@pytest.mark.parametrize("oldest", [None, 4.5])
def test_the_batched_merge_is_the_tile_maps_merge_in_every_arena(oldest):
    from swarm_clean.task.features.radio import merge_batched
    from swarm_clean.task.tilemaps import merge_maps
    rng = np.random.default_rng(3)
    B, n, shape = 5, 4, (6, 5)
    knowledge = rng.integers(0, 5, size=(B, n) + shape).astype(np.int8)
    learned_at = np.where(knowledge == UNKNOWN, -1, rng.integers(0, 9, size=knowledge.shape)).astype(np.int32)
    received = rng.random((B, n, n)) < 0.4
    received[:, np.arange(n), np.arange(n)] = False
    received[1] = False  # an arena where nobody hears anything
    expected_maps, expected_times = knowledge.copy(), learned_at.copy()
    for b in range(B):
        merge_maps(expected_maps[b], expected_times[b], received[b], oldest)
    merge_batched(knowledge, learned_at, received, None if oldest is None else np.full(B, oldest))
    np.testing.assert_array_equal(knowledge, expected_maps)
    np.testing.assert_array_equal(learned_at, expected_times)
