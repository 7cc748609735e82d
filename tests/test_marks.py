"""Marks on the floor: deposit, decay, read on the perceived tiles only, reset, reproducible."""

import numpy as np
import pytest

import swarm_clean as sc
from swarm_clean.analysis.evaluate import run_episode
from swarm_clean.analysis.registry import load_team
from swarm_clean.policies import GrassfirePolicy
from swarm_clean.sim.motion import FORWARD, TURN_LEFT, TURN_RIGHT
from swarm_clean.task.features.marks import MarkConfig, Marks
from swarm_clean.task.observations import flat_observation_space, flatten_observation

ARENA = sc.ArenaSpec(rows=6, cols=6, dirt="all", obstacles="none")


def _env(kind="visited", decay=0.1, perception="cross", poses=((1, 1, 0), (2, 1, 0)), **kwargs):
    return sc.make_env(ARENA, len(poses), start_poses=list(poses), perception=perception, seed=0,
                       marks=MarkConfig(kind=kind, decay=decay), max_steps=100, **kwargs)


def _turn_in_place(env, steps=1):
    for _ in range(steps):
        timestep = env.step(np.full(env.n_robots, TURN_LEFT))
    return timestep


def test_each_robot_deposits_a_full_strength_mark_on_its_tile_after_each_step():
    env = _env(decay=0.1)
    env.reset()
    _turn_in_place(env)
    grid = env.task.feature("marks").grid()
    assert grid["strength"][1, 1] == pytest.approx(1.0) and grid["strength"][2, 1] == pytest.approx(1.0)
    assert grid["writer"][1, 1] == 0 and grid["writer"][2, 1] == 1
    assert np.count_nonzero(grid["strength"]) == 2
    stats = env.task.stats()["marks"]
    assert stats["deposits"] == 2 and stats["tiles_marked"] == 2


def test_a_mark_decays_linearly_and_is_gone_after_strength_over_decay_steps():
    marks = Marks(MarkConfig(kind="target", decay=0.25, strength=1.0), 1, (4, 4))
    marks.step([(0, 0)], [(3, 3)])
    strengths = []
    for _ in range(4):
        marks.step([(2, 2)], [None])  # the robot moved on and writes nothing
        strengths.append(float(marks.grid()["strength"][0, 0]))
    assert strengths == pytest.approx([0.75, 0.5, 0.25, 0.0])
    grid = marks.grid()
    assert grid["writer"][0, 0] == -1 and tuple(grid["tiles"][0, 0]) == (-1, -1)
    assert MarkConfig(decay=0.25).lifetime == 4 and MarkConfig(decay=0.0).lifetime == float("inf")


def test_marks_without_decay_last_the_whole_episode_and_none_is_laid_at_reset():
    env = _env(decay=0.0, poses=((1, 1, 0),))
    env.reset()
    for _ in range(3):
        env.step(np.array([0]))  # FORWARD along +x: (2, 1), (3, 1), (4, 1)
    strength = env.task.feature("marks").grid()["strength"]
    assert strength[2, 1] == strength[3, 1] == strength[4, 1] == pytest.approx(1.0)
    assert strength[1, 1] == 0  # the start tile: marks are laid after a step, not at the reset


@pytest.mark.parametrize("perception, visible", [("cross", {(2, 2), (3, 2)}), ("tile", {(2, 2)})])
def test_robots_read_marks_only_on_the_tiles_they_perceive(perception, visible):
    # robot 0 at (1, 1); the others mark its east neighbour and the diagonal (2, 2), inside the window
    env = _env(perception=perception, poses=((1, 1, 0), (2, 1, 0), (2, 2, 0)))
    env.reset()
    timestep = _turn_in_place(env, 2)
    seen = timestep.observation[0]["marks"]  # [dx, dy], centre (2, 2) is robot 0's tile
    nonzero = {tuple(int(v) for v in cell) for cell in np.argwhere(seen > 0)}
    assert nonzero == visible
    writers = timestep.observation[0]["mark_writers"]
    assert writers[2, 2] == 0 and (perception == "tile" or writers[3, 2] == 1)
    assert (writers[seen == 0] == -1).all()


def test_a_robot_reads_the_mark_another_left_on_its_tile_then_overwrites_it():
    env = _env(perception="tile", poses=((1, 1, 0), (2, 1, 0)), decay=0.1)
    env.reset()
    env.step(np.array([TURN_LEFT, TURN_LEFT]))  # robot 1 marks (2, 1) and faces +y
    env.step(np.array([TURN_RIGHT, FORWARD]))  # robot 1 leaves for (2, 2); robot 0 faces +x again
    timestep = env.step(np.array([FORWARD, TURN_LEFT]))  # robot 0 drives onto (2, 1)
    assert env.task.tile_list[0] == (2, 1)
    observation = timestep.observation[0]
    assert observation["mark_writers"][2, 2] == 1
    assert observation["marks"][2, 2] == pytest.approx(0.8, abs=1e-5)  # laid 2 steps ago, decay 0.1 per step
    assert env.task.feature("marks").grid()["writer"][2, 1] == 0  # robot 0's own mark is left


def test_marks_are_cleared_and_counters_zeroed_between_episodes():
    env = _env()
    env.reset()
    _turn_in_place(env, 3)
    assert env.task.stats()["marks"]["deposits"] == 6
    env.reset()
    marks = env.task.feature("marks")
    assert not marks.grid()["strength"].any()
    assert env.task.stats().get("marks", {"deposits": 0, "reads": 0})["deposits"] == 0


def _marks_run(seed):
    env = sc.make_env(sc.ArenaSpec(rows=8, cols=8, dirt="all", obstacles="none"), 3, seed=seed, max_steps=40,
                      marks=MarkConfig(kind="target", decay=0.05))
    result = run_episode(env, load_team("grassfire", 3), seed=seed)
    return env.task.feature("marks").grid(), result.stats["marks"]


def test_the_same_seed_gives_the_same_marks():
    (grid_a, stats_a), (grid_b, stats_b) = _marks_run(3), _marks_run(3)
    for key in grid_a:
        np.testing.assert_array_equal(grid_a[key], grid_b[key])
    assert stats_a == stats_b and stats_a["deposits"] > 0


def test_target_marks_write_the_tile_each_planner_heads_for():
    env = sc.make_env(sc.ArenaSpec(rows=8, cols=8, dirt="all", obstacles="none"), 2, seed=1, max_steps=50,
                      marks=MarkConfig(kind="target", decay=0.05))
    policies = [GrassfirePolicy(), GrassfirePolicy()]
    run_episode(env, policies, seed=1, max_steps=1)
    tiles = env.task.feature("marks").grid()["tiles"]
    for robot, policy in enumerate(policies):
        ix, iy = env.task.tile_list[robot]
        assert policy.target() is not None
        assert tuple(tiles[ix, iy]) == policy.target()


def test_without_a_declared_target_the_mark_names_the_tile_ahead():
    env = _env(kind="target", poses=((1, 1, 90),))
    env.reset()
    env.step(np.array([TURN_LEFT]))  # now facing -x: the tile ahead is (0, 1)
    assert tuple(env.task.feature("marks").grid()["tiles"][1, 1]) == (0, 1)


def test_dirt_seen_marks_name_the_nearest_tile_the_robot_knows_dirty():
    env = _env(kind="dirt_seen", poses=((0, 0, 0),))
    env.reset()
    env.step(np.array([TURN_LEFT]))  # cross perception: (1, 0) and (0, 1) are known dirty
    named = tuple(env.task.feature("marks").grid()["tiles"][0, 0])
    assert named in {(1, 0), (0, 1)} and named == (0, 1)  # equal distance: lowest ix, then iy


def test_observation_spec_matches_what_the_marks_give():
    env = _env(kind="target")
    timestep = env.reset()
    spec = env.observation_spec()[0]
    for key in ("marks", "mark_writers", "mark_tiles"):
        assert timestep.observation[0][key].shape == spec[key].shape
        assert timestep.observation[0][key].dtype == spec[key].dtype
    assert "mark_tiles" not in _env(kind="visited").observation_spec()[0]


def test_adapters_flatten_the_marks_patch():
    plain = sc.make_env(ARENA, 1, seed=0)
    marked = sc.make_env(ARENA, 1, seed=0, marks=MarkConfig())
    assert flat_observation_space(marked).shape[0] == flat_observation_space(plain).shape[0] + 25
    assert flatten_observation(marked.reset().observation[0]).shape == flat_observation_space(marked).shape


def test_marks_cost_no_radio():
    env = _env()
    env.reset()
    _turn_in_place(env)
    assert env.task.feature("comm") is None and "comm" not in env.task.stats()


@pytest.mark.parametrize("kwargs, field", [
    ({"kind": "scent"}, "MarkConfig.kind"),
    ({"decay": -0.1}, "MarkConfig.decay"),
    ({"decay": float("nan")}, "MarkConfig.decay"),
    ({"decay": True}, "MarkConfig.decay"),
    ({"strength": 0.0}, "MarkConfig.strength"),
    ({"strength": "1"}, "MarkConfig.strength"),
])
def test_bad_mark_config_values_are_refused_by_field(kwargs, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        MarkConfig(**kwargs)


def test_make_env_takes_a_marks_mapping_and_refuses_unknown_keys():
    env = sc.make_env(ARENA, 1, marks={"kind": "dirt_seen", "decay": 0.2})
    assert env.task.feature("marks").config == MarkConfig(kind="dirt_seen", decay=0.2)
    with pytest.raises(ValueError, match="unknown marks key"):
        sc.make_env(ARENA, 1, marks={"kind": "visited", "fade": 0.2})
    with pytest.raises(ValueError, match="marks must be a MarkConfig"):
        sc.make_env(ARENA, 1, marks="visited")


def test_the_global_state_ends_with_the_floor_marks():
    env = sc.parallel_env(arena=ARENA, n_robots=2, seed=0, marks=MarkConfig(decay=0.1),
                          start_poses=[(1, 1, 0), (3, 3, 0)])
    env.reset(seed=0)
    env.step({"robot_0": TURN_LEFT, "robot_1": TURN_LEFT})
    state = env.state()
    assert state.shape == env.state_space.shape
    n_tiles = ARENA.cols * ARENA.rows
    np.testing.assert_allclose(state[-n_tiles:], env.env.task.feature("marks").grid()["strength"].ravel())
    assert state[-n_tiles:].sum() == pytest.approx(2.0)
    plain = sc.parallel_env(arena=ARENA, n_robots=2, seed=0)
    assert plain.state_space.shape[0] == env.state_space.shape[0] - n_tiles


def test_robots_sharing_a_tile_deposit_in_robot_order_so_the_highest_id_is_left():
    marks = Marks(MarkConfig(kind="target", decay=0.1), 3, (4, 4))
    marks.step([(1, 1), (1, 1), (2, 2)], [(0, 3), (3, 0), (1, 2)])
    grid = marks.grid()
    assert grid["writer"][1, 1] == 1 and tuple(grid["tiles"][1, 1]) == (3, 0)
    marks.step([(2, 2), (2, 2), (0, 0)], [(3, 3), None, (1, 1)])  # robot 1 names nothing: robot 0's mark stays
    grid = marks.grid()
    assert grid["writer"][2, 2] == 0 and tuple(grid["tiles"][2, 2]) == (3, 3)
    assert marks.stats()["deposits"] == 5
