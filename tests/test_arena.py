"""Arena specs resolve to the floors users ask for, and bad specs say what is wrong."""

import subprocess
import sys

import mujoco
import pytest

import swarm_clean as sc
from swarm_clean.maps.arena import parse_grid_arg, parse_tiles_arg
from swarm_clean.sim.mjcf import build_mjcf


def test_reference_layout_matches_the_paper():
    layout = sc.ArenaSpec().layout()
    assert len(layout.dirt) == 32
    assert layout.obstacles == {(2, 2), (7, 7)}
    assert all((x + y) % 3 == 0 and not (4 <= x <= 5 and 4 <= y <= 5) for x, y in layout.dirt)


def test_reference_20x20_uses_the_eight_obstacles_and_drops_dirt_under_them():
    layout = sc.ArenaSpec(rows=20, cols=20).layout()
    assert len(layout.obstacles) == 8
    assert (7, 17) in layout.obstacles and (7, 17) not in layout.dirt
    assert len(layout.dirt) == 129  # the rule's 131 tiles less the 2 under obstacles


def test_counts_fractions_and_lists():
    assert len(sc.ArenaSpec(rows=4, cols=5, dirt=7, obstacles=3).layout().dirt) == 7
    assert len(sc.ArenaSpec(rows=4, cols=5, dirt=0.5, obstacles="none").layout().dirt) == 10
    layout = sc.ArenaSpec(rows=3, cols=3, dirt=[(0, 0), (2, 1)], obstacles=[(1, 1)]).layout()
    assert layout.dirt == {(0, 0), (2, 1)} and layout.obstacles == {(1, 1)}
    assert len(sc.ArenaSpec(rows=3, cols=4, dirt="all", obstacles=[(0, 0)]).layout().dirt) == 11


def test_same_seed_same_random_floor():
    a = sc.ArenaSpec(dirt=20, obstacles=5, seed=3).layout()
    b = sc.ArenaSpec(dirt=20, obstacles=5, seed=3).layout()
    c = sc.ArenaSpec(dirt=20, obstacles=5, seed=4).layout()
    assert a == b and a.dirt != c.dirt


@pytest.mark.parametrize("kwargs, message", [
    (dict(rows=0), "rows"),
    (dict(cols=-3), "cols"),
    (dict(tile_size=0), "tile_size"),
    (dict(rows=2, cols=2, obstacles=2, dirt=3), "dirt"),
    (dict(dirt=[(10, 0)]), "outside"),
    (dict(obstacles=[(0, -1)]), "outside"),
    (dict(dirt="lots"), "keyword"),
    (dict(dirt=[(2, 2)]), "obstacle"),
    (dict(dirt=1.5), "fraction"),
])
def test_bad_specs_name_the_field(kwargs, message):
    with pytest.raises(ValueError, match=message):
        sc.ArenaSpec(**kwargs)


def test_from_dict_rejects_unknown_keys():
    with pytest.raises(ValueError, match="dirty"):
        sc.ArenaSpec.from_dict({"rows": 5, "dirty": 3})
    spec = sc.ArenaSpec.from_dict({"rows": 5, "cols": 6, "dirt": [[1, 1]], "obstacles": "none"})
    assert sc.ArenaSpec.from_dict(spec.to_dict()) == spec


def test_generated_model_has_walls_obstacles_and_robots():
    layout = sc.ArenaSpec().layout()
    model = build_mjcf(layout, n_robots=3)
    m = mujoco.MjModel.from_xml_string(model.to_xml_string(), model.get_assets())
    names = {m.geom(i).name for i in range(m.ngeom)}
    assert {"wall_north", "wall_south", "wall_east", "wall_west", "obstacle_2_2", "obstacle_7_7"} <= names
    assert m.nu == 6 and m.nsensor == 3 * 10  # 8 IR + 2 encoders per robot
    assert not any(n.startswith("tile_") for n in names)  # dirt is state, not geometry


def test_cli_arena_writes_self_contained_mjcf(tmp_path):
    out = tmp_path / "arena.xml"
    result = subprocess.run([sys.executable, "-m", "swarm_clean.interfaces.cli", "arena", "--rows", "6", "--cols", "8",
                             "--dirt", "5", "--obstacles", "1,1;2,3", "--robots", "2", "--out", str(out)],
                            capture_output=True, text=True, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    m = mujoco.MjModel.from_xml_path(str(out))
    names = {m.geom(i).name for i in range(m.ngeom)}
    assert {"obstacle_1_1", "obstacle_2_3", "epuck_1/shell"} <= names
    assert sum(n.startswith("tile_") for n in names) == 6 * 8 - 2


def test_cli_arena_bad_value_is_one_line_without_traceback(tmp_path):
    result = subprocess.run([sys.executable, "-m", "swarm_clean.interfaces.cli", "arena", "--rows", "4", "--cols", "4",
                             "--dirt", "9,9", "--out", str(tmp_path / "a.xml")], capture_output=True, text=True)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr and "outside" in result.stderr


def test_parse_cli_tile_values():
    assert parse_tiles_arg("reference", "dirt") == "reference"
    assert parse_tiles_arg("12", "dirt") == 12
    assert parse_tiles_arg("0.25", "dirt") == 0.25
    assert parse_tiles_arg("1,2;3,4", "obstacles") == [(1, 2), (3, 4)]
    assert parse_grid_arg("20x20") == (20, 20)
    with pytest.raises(ValueError, match="ROWSxCOLS"):
        parse_grid_arg("ten")


@pytest.mark.parametrize("kwargs, named", [
    (dict(tile_size=float("inf")), "tile_size"),
    (dict(tile_size=float("nan")), "tile_size"),
    (dict(rows=10 ** 6, cols=10 ** 6), "arena 1000000 x 1000000 needs about"),
])
def test_edge_sizes_are_refused_before_building(kwargs, named):
    with pytest.raises(ValueError, match=named):
        sc.ArenaSpec(**kwargs)


def test_numpy_numbers_are_accepted_as_sizes():
    import numpy as np

    spec = sc.ArenaSpec(rows=np.int64(4), cols=4, tile_size=np.float32(0.2))
    assert spec.layout().size == pytest.approx((0.8, 0.8))


def test_reward_values_must_be_finite():
    with pytest.raises(ValueError, match="RewardConfig.step must be a finite number"):
        sc.RewardConfig(step=float("nan"))
