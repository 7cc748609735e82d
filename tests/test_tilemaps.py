"""What robots know: perception footprints, private maps, patches and the merge."""

import numpy as np
import pytest

import swarm_clean as sc
from swarm_clean import FORWARD, TileState
from swarm_clean.task.tilemaps import TileMaps, window


def _known_tiles(env, robot=0):
    return {tuple(t) for t in np.argwhere(env.task.private_map(robot) != TileState.UNKNOWN)}


def test_cross_perception_reveals_the_robot_tile_and_its_four_neighbours():
    env = sc.make_env(sc.ArenaSpec(rows=6, cols=6, dirt="all", obstacles="none"), 1, start_poses=[(2, 2, 0)], seed=0)
    env.reset()
    assert _known_tiles(env) == {(2, 2), (3, 2), (1, 2), (2, 3), (2, 1)}


def test_tile_perception_reveals_only_the_robot_own_tile():
    env = sc.make_env(sc.ArenaSpec(rows=6, cols=6, dirt="all", obstacles="none"), 1, start_poses=[(2, 2, 0)],
                      perception="tile", seed=0)
    env.reset()
    assert _known_tiles(env) == {(2, 2)}
    env.step([FORWARD])
    assert _known_tiles(env) == {(2, 2), (3, 2)}
    assert env.task.private_map(0)[3, 2] == TileState.CLEAN  # it cleaned the tile it entered


def test_bad_perception_is_refused_by_name():
    with pytest.raises(ValueError, match="perception='ring'"):
        sc.make_env(perception="ring")


def test_private_maps_are_timestamped_with_the_step_they_were_observed():
    env = sc.make_env(sc.ArenaSpec(rows=6, cols=6, dirt=[(5, 5)], obstacles="none"), 1, start_poses=[(1, 1, 0)], seed=0)
    env.reset()
    env.step([FORWARD])
    learned_at = env.task.maps.learned_at[0]
    assert learned_at[1, 1] == 1 and learned_at[3, 1] == 1 and learned_at[0, 1] == 0 and learned_at[5, 5] == -1


def test_local_patch_is_centred_on_the_robot_and_off_grid_is_obstacle():
    grid = np.arange(16, dtype=np.int8).reshape(4, 4)
    patch = window(grid, (0, 1), 1, -1)
    assert patch[1, 1] == grid[0, 1] and patch[2, 1] == grid[1, 1] and patch[1, 2] == grid[0, 2]
    assert (patch[0] == -1).all()


def test_entering_a_dirty_tile_cleans_it_once_and_counts_the_first_visit():
    layout = sc.ArenaSpec(rows=3, cols=3, dirt=[(1, 1)], obstacles="none").layout()
    maps = TileMaps(layout, 2)
    assert maps.enter(0, (1, 1)) == (True, True)
    assert maps.enter(0, (1, 1)) == (False, False)  # still there: nothing new
    assert maps.enter(1, (1, 1)) == (False, True)  # already clean for the second robot
    assert maps.dirty_remaining == 0 and maps.cleaned.tolist() == [1, 0]
    maps.reset()
    assert maps.dirty_remaining == 1 and maps.visit_counts().sum() == 0
