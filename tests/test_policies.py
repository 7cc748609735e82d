"""Built-in baselines do their job, and every --policy spec form loads or fails with a clear message."""

import dataclasses

import numpy as np
import pytest

import swarm_clean as sc
from swarm_clean.analysis.evaluate import run_episode
from swarm_clean.analysis.registry import BUILTIN_POLICIES, load_policy, load_team, register_policy
from swarm_clean.policies import BoustrophedonPolicy, BraitenbergPolicy, EnvSpec, GrassfirePolicy, RandomPolicy
from swarm_clean.policies.planning import heading_index, plan_first_action
from swarm_clean.task.tilemaps import TileState


def _observation(shape, tile, heading_deg, known=None):
    """A local observation with a hand-made private map (everything CLEAN unless ``known`` says)."""
    private_map = np.full(shape, int(TileState.CLEAN), dtype=np.int8)
    for state, tiles in (known or {}).items():
        for t in tiles:
            private_map[t] = int(state)
    yaw = np.radians(heading_deg)
    return {"tile": np.array(tile), "heading": np.array([np.sin(yaw), np.cos(yaw)]), "private_map": private_map,
            "proximity": np.full(8, 67.0)}


def _spec(env, seed=0):
    return EnvSpec.from_env(env, seed=seed)


@pytest.fixture(scope="module")
def env_5x5():
    return sc.make_env(sc.ArenaSpec(5, 5, dirt="all", obstacles="none"), 1, max_steps=10, seed=0)


# --- grassfire -----------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", [0, 1])
def test_grassfire_cleans_an_open_10x10_floor_in_at_most_two_steps_per_tile(seed):
    arena = sc.ArenaSpec(10, 10, dirt="all", obstacles="none")
    env = sc.make_env(arena, 1, max_steps=200, seed=seed)
    result = run_episode(env, [GrassfirePolicy()], seed=seed)
    assert result.cleaned_fraction[-1] == 1.0
    assert result.steps <= 2 * 100  # every primitive counts, turns included


def test_grassfire_heads_for_the_nearest_tile_it_believes_dirty(env_5x5):
    policy = GrassfirePolicy()
    policy.reset(0, _spec(env_5x5))
    # Facing +x at (0, 0); the only dirt it knows of is straight north: turn left first.
    assert policy.act(_observation((5, 5), (0, 0), 0, {TileState.DIRTY: [(0, 3)]})) == sc.TURN_LEFT
    policy.reset(0, _spec(env_5x5))
    assert policy.act(_observation((5, 5), (0, 0), 0, {TileState.DIRTY: [(3, 0), (0, 4)]})) == sc.FORWARD


def test_grassfire_uses_only_the_private_map(env_5x5):
    """Dirt the robot heard is clean is ignored; with no dirt known it explores the nearest unknown tile."""
    policy = GrassfirePolicy()
    policy.reset(0, _spec(env_5x5))
    heard_clean = _observation((5, 5), (2, 2), 0, {TileState.UNKNOWN: [(2, 4)]})
    assert policy.act(heard_clean) == sc.TURN_LEFT  # towards (2, 4), not east where truth has dirt
    policy.reset(0, _spec(env_5x5))
    blocked = _observation((5, 5), (2, 2), 0, {TileState.OBSTACLE: [(3, 2)], TileState.DIRTY: [(4, 2)]})
    assert policy.act(blocked) != sc.FORWARD  # never into a known obstacle


def test_grassfire_replans_around_a_blocked_move(env_5x5):
    """A FORWARD that did not change the tile (another robot in the way) is not repeated at once."""
    policy = GrassfirePolicy()
    policy.reset(0, _spec(env_5x5))
    observation = _observation((5, 5), (0, 2), 0, {TileState.DIRTY: [(4, 2)]})
    assert policy.act(observation) == sc.FORWARD
    assert policy.act(observation) != sc.FORWARD


def test_plan_returns_none_when_no_target_is_reachable():
    passable = np.ones((4, 4), bool)
    passable[1, :] = False
    targets = np.zeros((4, 4), bool)
    targets[3, 3] = True
    assert plan_first_action(passable, (0, 0), 0, targets) is None


def test_heading_index_matches_the_cardinal_headings():
    for index, degrees in enumerate((0, 90, 180, 270)):
        yaw = np.radians(degrees + 3)
        assert heading_index(np.array([np.sin(yaw), np.cos(yaw)])) == index


def test_grassfire_refuses_the_paper_observation():
    env = sc.make_env(sc.ArenaSpec(5, 5), 1, observation="paper", seed=0)
    with pytest.raises(ValueError, match="observation='local'"):
        GrassfirePolicy().reset(0, _spec(env))


# --- boustrophedon, random, braitenberg ----------------------------------------------------------

def test_boustrophedon_covers_every_free_tile_around_obstacles():
    arena = sc.ArenaSpec(6, 6, dirt="all", obstacles=[(2, 2), (3, 4)])
    env = sc.make_env(arena, 1, max_steps=150, seed=3)
    result = run_episode(env, [BoustrophedonPolicy()], seed=3)
    assert result.cleaned_fraction[-1] == 1.0
    assert result.coverage[-1] == 1.0


def test_boustrophedon_gives_each_robot_its_own_band_first(env_5x5):
    spec = EnvSpec.from_env(sc.make_env(sc.ArenaSpec(4, 4, dirt="all", obstacles="none"), 2, seed=0))
    first, second = BoustrophedonPolicy(), BoustrophedonPolicy()
    first.reset(0, spec)
    second.reset(1, spec)
    assert {t[1] for t in first.sweep_order((0, 0))[:8]} == {0, 1}
    assert {t[1] for t in second.sweep_order((0, 3))[:8]} == {2, 3}


def test_random_policy_repeats_with_the_seed_and_differs_between_robots(env_5x5):
    def actions(robot, seed):
        policy = RandomPolicy()
        policy.reset(robot, _spec(env_5x5, seed))
        return [policy.act({}) for _ in range(30)]

    assert actions(0, 5) == actions(0, 5)
    assert actions(0, 5) != actions(1, 5)
    assert actions(0, 5) != actions(0, 6)
    assert set(actions(0, 5)) == {0, 1, 2}


def test_braitenberg_veers_away_from_the_side_that_sees_an_obstacle():
    policy = BraitenbergPolicy()
    far = np.full(8, 67.0)
    right_close = far.copy()
    right_close[[0, 1]] = 800.0
    left_close = far.copy()
    left_close[[6, 7]] = 800.0
    cruise_left, cruise_right = policy.act({"proximity": far})
    assert cruise_left == cruise_right > 0
    left, right = policy.act({"proximity": right_close})
    assert left < right  # turns left, away from the right
    left, right = policy.act({"proximity": left_close})
    assert left > right


def test_braitenberg_collides_less_than_driving_straight():
    class Straight:
        action_mode = "wheels"

        def reset(self, robot_id, env_spec):
            pass

        def act(self, observation):
            return [5.0, 5.0]

    arena = sc.ArenaSpec(5, 5, dirt=[(4, 4)], obstacles="none")
    collisions = {}
    for name, policy in (("braitenberg", BraitenbergPolicy()), ("straight", Straight())):
        env = sc.make_env(arena, 1, action_mode="wheels", max_steps=300, seed=0)
        collisions[name] = run_episode(env, [policy]).stats["collisions_per_robot"][0]
    assert collisions["braitenberg"] < collisions["straight"] / 2


# --- specs ---------------------------------------------------------------------------------------

POLICY_FILE = '''
import swarm_clean as sc

class AlwaysForward:
    def reset(self, robot_id, env_spec):
        self.robot_id = robot_id

    def act(self, observation):
        return sc.FORWARD

class NoAct:
    def reset(self, robot_id, env_spec):
        pass

class Fussy:
    def __init__(self):
        raise RuntimeError("needs a config")
'''


@pytest.fixture
def policy_file(tmp_path):
    path = tmp_path / "my_policies.py"
    path.write_text(POLICY_FILE)
    return path


def test_builtin_names_load_fresh_instances():
    assert set(BUILTIN_POLICIES) >= {"random", "braitenberg", "grassfire", "boustrophedon"}
    first, second = load_team("grassfire", 2)
    assert isinstance(first, GrassfirePolicy) and first is not second
    assert isinstance(sc.load_policy("boustrophedon"), BoustrophedonPolicy)


def test_module_and_file_specs_load_classes(policy_file):
    assert isinstance(load_policy("swarm_clean.policies.baselines:RandomPolicy"), RandomPolicy)
    policy = load_policy(f"{policy_file}:AlwaysForward")
    assert type(policy).__name__ == "AlwaysForward"


def test_a_policy_file_may_import_its_neighbours(tmp_path):
    (tmp_path / "helpers_for_policy.py").write_text("CHOICE = 2\n")
    (tmp_path / "uses_helper.py").write_text(
        "from helpers_for_policy import CHOICE\n\n"
        "class TurnRight:\n"
        "    def reset(self, robot_id, env_spec):\n        pass\n\n"
        "    def act(self, observation):\n        return CHOICE\n")
    assert load_policy(f"{tmp_path / 'uses_helper.py'}:TurnRight").act({}) == sc.TURN_RIGHT


def test_a_mixed_team_gives_each_robot_its_policy():
    team = load_team("0=grassfire,1-2=boustrophedon", 3)
    assert [type(p) for p in team] == [GrassfirePolicy, BoustrophedonPolicy, BoustrophedonPolicy]
    assert isinstance(load_policy("0=grassfire,1=random", robot_id=1), RandomPolicy)


@pytest.mark.parametrize("spec, message", [
    ("nosuch", "not a built-in"),
    ("ppo", "ppo:RUN_DIR"),
    ("ppo:/no/such/run", "run folder '/no/such/run' not found"),
    ("/no/such/file.py:Cls", "file '/no/such/file.py' not found"),
    ("no_such_module_xyz:Cls", "module 'no_such_module_xyz' not found"),
    ("swarm_clean.policies.baselines:Nope", "has no 'Nope'"),
    ("swarm_clean.policies.baselines:heading_index", "creating it failed"),
    ("0=grassfire,0=random", "assigned twice"),
    ("0=grassfire,1=", "ID=SPEC"),
])
def test_bad_specs_say_which_part_failed(spec, message):
    with pytest.raises(ValueError, match=message):
        load_team(spec, 2)


def test_bad_file_policies_say_what_is_wrong(policy_file, tmp_path):
    with pytest.raises(ValueError, match=r"lacks act\(\)"):
        load_policy(f"{policy_file}:NoAct")
    with pytest.raises(ValueError, match="creating it failed: RuntimeError: needs a config"):
        load_policy(f"{policy_file}:Fussy")
    broken = tmp_path / "broken.py"
    broken.write_text("import no_such_dependency_xyz\n")
    with pytest.raises(ValueError, match="importing .*broken.py failed: ModuleNotFoundError"):
        load_policy(f"{broken}:Anything")


def test_a_team_must_cover_every_robot_and_agree_on_the_action_mode():
    with pytest.raises(ValueError, match=r"no policy to robot\(s\) \[2\]"):
        load_team("0-1=grassfire", 3)
    with pytest.raises(ValueError, match=r"assigns robot\(s\) \[2, 3\]"):
        load_team("0-3=grassfire", 2)
    with pytest.raises(ValueError, match="mixes action modes"):
        load_team("0=grassfire,1=braitenberg", 2)


def test_register_policy_adds_a_builtin_name():
    register_policy("lawnmower_test", BoustrophedonPolicy)
    try:
        assert isinstance(load_policy("lawnmower_test"), BoustrophedonPolicy)
    finally:
        del BUILTIN_POLICIES["lawnmower_test"]
    with pytest.raises(ValueError, match="plain word"):
        register_policy("ppo", RandomPolicy)


# --- grassfire with marks on the floor ---------------------------------------------------------

def _marks_spec(shape, kind, n_robots=2):
    layout = sc.ArenaSpec(rows=shape[1], cols=shape[0], dirt="all", obstacles="none").layout()
    return EnvSpec(n_robots=n_robots, action_mode="discrete", observation="local", layout=layout, max_steps=100,
                   observation_spec=None, action_spec=None, seed=0, marks=sc.MarkConfig(kind=kind, decay=0.05))


def _with_marks(observation, marks=()):
    """``observation`` plus mark windows (radius 2) holding ``marks``: [((dx, dy), writer, named tile)]."""
    strength = np.zeros((5, 5), dtype=np.float32)
    writers = np.full((5, 5), -1, dtype=np.int32)
    tiles = np.full((5, 5, 2), -1, dtype=np.int32)
    for (dx, dy), writer, named in marks:
        strength[dx + 2, dy + 2] = 1.0
        writers[dx + 2, dy + 2] = writer
        tiles[dx + 2, dy + 2] = named if named is not None else (-1, -1)
    return {**observation, "marks": strength, "mark_writers": writers, "mark_tiles": tiles}


def test_grassfire_target_marks_make_two_robots_pick_different_targets():
    # a corridor; dirt at (3, 0) and (8, 0). Both robots are 2 moves from (3, 0): without marks both go there.
    shape, dirt = (9, 1), {TileState.DIRTY: [(3, 0), (8, 0)]}
    robots = [GrassfirePolicy(), GrassfirePolicy()]
    for robot_id, policy in enumerate(robots):
        policy.reset(robot_id, _marks_spec(shape, "target"))
    first = [_observation(shape, (1, 0), 0, dirt), _observation(shape, (5, 0), 180, dirt)]
    for policy, observation in zip(robots, first):
        policy.act(_with_marks(observation))
    assert robots[0].target() == robots[1].target() == (3, 0)
    # one tile on, each reads the other's mark (on its own tile) naming (3, 0): the tie rule leaves it to robot 0
    robots[0].act(_with_marks(_observation(shape, (2, 0), 0, dirt), [((0, 0), 1, (3, 0))]))
    robots[1].act(_with_marks(_observation(shape, (4, 0), 180, dirt), [((0, 0), 0, (3, 0))]))
    assert robots[0].target() == (3, 0)
    assert robots[1].target() == (8, 0)


def test_grassfire_ignores_its_own_target_marks_and_claims_when_nothing_else_is_left():
    shape = (9, 1)
    policy = GrassfirePolicy()
    policy.reset(1, _marks_spec(shape, "target"))
    dirt = {TileState.DIRTY: [(3, 0)]}
    policy.act(_with_marks(_observation(shape, (6, 0), 180, dirt), [((0, 0), 1, (3, 0))]))  # its own mark
    assert policy.target() == (3, 0)
    # one tile on, robot 0's mark claims the only dirty tile
    policy.act(_with_marks(_observation(shape, (5, 0), 180, dirt), [((0, 0), 0, (3, 0))]))
    assert policy.target() == (3, 0)


def test_grassfire_prefers_unknown_tiles_away_from_other_robots_visited_marks():
    # unknown tiles at (0, 0) and (4, 0), both 2 moves away (after a turn either way: facing +y)
    shape = (5, 3)
    known = {TileState.UNKNOWN: [(0, 0), (4, 0)]}
    plain, marked = GrassfirePolicy(), GrassfirePolicy()
    plain.reset(0, _marks_spec(shape, "visited"))
    marked.reset(0, _marks_spec(shape, "visited"))
    observation = _observation(shape, (2, 0), 90, known)
    plain.act(_with_marks(observation))
    # robot 1 left a mark on (1, 0), next to (0, 0): prefer (4, 0)
    marked.act(_with_marks(observation, [((-1, 0), 1, None)]))
    assert plain.target() == (0, 0)
    assert marked.target() == (4, 0)


def test_grassfire_goes_for_dirt_another_robot_marked_as_seen():
    shape = (9, 1)
    policy = GrassfirePolicy()
    policy.reset(0, _marks_spec(shape, "dirt_seen"))
    observation = _observation(shape, (4, 0), 0, {TileState.UNKNOWN: [(0, 0), (8, 0)]})
    policy.act(_with_marks(observation))
    assert policy.target() == (8, 0)  # nearest unknown, straight ahead
    policy.act(_with_marks(observation, [((0, 0), 1, (0, 0))]))  # robot 1 saw dirt on (0, 0)
    assert policy.target() == (0, 0)


def test_grassfire_without_marks_in_the_env_ignores_mark_entries():
    shape = (9, 1)
    policy = GrassfirePolicy()
    policy.reset(1, dataclasses.replace(_marks_spec(shape, "target"), marks=None))
    observation = _observation(shape, (5, 0), 180, {TileState.DIRTY: [(3, 0), (8, 0)]})
    policy.act(_with_marks(observation, [((0, 0), 0, (3, 0))]))
    assert policy.target() == (3, 0)


def test_grassfire_takes_no_long_detour_to_avoid_visited_marks():
    # the only unknown tile away from robot 1's mark is 6 tiles farther than the nearest: go to the nearest
    shape = (12, 1)
    policy = GrassfirePolicy(detour=2)
    policy.reset(0, _marks_spec(shape, "visited"))
    observation = _observation(shape, (3, 0), 180, {TileState.UNKNOWN: [(1, 0), (11, 0)]})
    policy.act(_with_marks(observation, [((-1, 0), 1, None)]))  # robot 1 marked (2, 0), next to (1, 0)
    assert policy.target() == (1, 0)
