"""The communication paper's agent: Q-learning, the switch to planning after N_B fruitless moves, learning N_B."""

import numpy as np
import pytest

import swarm_clean as sc
from swarm_clean.analysis.evaluate import run_episode
from swarm_clean.analysis.registry import load_policy, load_team
from swarm_clean.policies import CEPPolicy, EnvSpec
from swarm_clean.policies.planning import DIRECTIONS
from swarm_clean.sim.motion import FORWARD, TURN_LEFT, TURN_RIGHT
from swarm_clean.task.tilemaps import TileState


class GridWorld:
    """Exact kinematics on a grid: FORWARD moves one tile (blocked by the edge), turns change the heading.

    The robot's private map is the truth: every tile CLEAN except ``dirty``, cleaned when entered.
    """

    def __init__(self, shape, tile, direction, dirty=()):
        self.shape, self.tile, self.direction = shape, tuple(tile), direction
        self.map = np.full(shape, int(TileState.CLEAN), dtype=np.int8)
        for t in dirty:
            self.map[t] = int(TileState.DIRTY)
        self.moves = 0

    def observation(self):
        yaw = np.radians(90 * self.direction)
        return {"tile": np.array(self.tile), "heading": np.array([np.sin(yaw), np.cos(yaw)]),
                "private_map": self.map.copy()}

    def apply(self, action):
        if action == FORWARD:
            dx, dy = DIRECTIONS[self.direction]
            x, y = self.tile[0] + dx, self.tile[1] + dy
            if 0 <= x < self.shape[0] and 0 <= y < self.shape[1]:
                self.tile = (x, y)
                self.map[x, y] = int(TileState.CLEAN)
                self.moves += 1
        elif action == TURN_LEFT:
            self.direction = (self.direction + 1) % 4
        elif action == TURN_RIGHT:
            self.direction = (self.direction - 1) % 4


def _spec(shape, seed=0):
    layout = sc.ArenaSpec(rows=shape[1], cols=shape[0], dirt="all", obstacles="none").layout()
    return EnvSpec(n_robots=1, action_mode="discrete", observation="local", layout=layout, max_steps=1000,
                   observation_spec=None, action_spec=None, seed=seed)


def _policy(world, **kwargs):
    policy = CEPPolicy(epsilon=0.0, **kwargs)
    policy.reset(0, _spec(world.shape))
    return policy


def test_cep_switches_to_planning_after_more_than_n_b_fruitless_moves():
    world = GridWorld((7, 7), (3, 3), 0, dirty=[(6, 6)])  # all clean around it: every move is fruitless
    policy = _policy(world, n_b_range=(3, 3))
    modes = []
    while world.moves < 6:
        action = policy.act(world.observation())
        modes.append((world.moves, policy.mode))
        world.apply(action)
    explore_moves = {moves for moves, mode in modes if mode == "explore"}
    plan_moves = {moves for moves, mode in modes if mode == "plan"}
    assert explore_moves == {0, 1, 2, 3}  # 3 fruitless moves: still exploring
    assert min(plan_moves) == 4  # the 4th (> N_B = 3) switches to planning
    assert policy.target() == (6, 6)  # towards the nearest uncleaned tile


def test_a_find_resets_the_fruitless_count():
    world = GridWorld((7, 1), (0, 0), 0, dirty=[(2, 0)])  # a corridor: the 2nd move finds dirt
    policy = _policy(world, n_b_range=(5, 5))
    while world.moves < 2:
        world.apply(policy.act(world.observation()))
    policy.act(world.observation())
    assert policy.fruitless == 0 and policy.mode == "explore"


def test_cep_plans_to_the_goal_then_learns_n_b_from_the_return_and_cost():
    world = GridWorld((7, 7), (3, 3), 0, dirty=[(6, 6)])
    policy = _policy(world, n_b_range=(2, 3), alpha=0.1)
    first = policy.n_b
    for _ in range(200):
        world.apply(policy.act(world.observation()))
        if policy.plans:
            break
    assert len(policy.plans) == 1
    plan = policy.plans[0]
    assert plan["goal"] == (6, 6) and plan["n_b"] == first
    start = plan["start"]
    assert plan["cost"] == pytest.approx(0.5 * (abs(start[0] - 6) + abs(start[1] - 6)))  # Eq. 10, E1 = 0.5
    assert plan["return"] == pytest.approx(-0.5 * first)  # Eq. 11: N_B moves over clean tiles after the goal
    k = first - 2
    assert policy.values[k] == pytest.approx(0.1 * (plan["return"] - plan["cost"]))  # Eq. 12 from V = 0
    assert policy.values[1 - k] == 0.0
    assert policy.n_b == 5 - first  # the untried N_B (V = 0) now beats the one that lost


def test_cep_steers_by_its_q_values():
    world = GridWorld((5, 1), (2, 0), 0)  # a corridor, facing +x
    policy = _policy(world, n_b_range=(50, 50))
    policy.q[(2, 0, 2)] = 5.0  # moving -x looks best
    action = policy.act(world.observation())
    assert action == TURN_LEFT and policy.target() == (1, 0)


@pytest.mark.parametrize("kwargs, name", [({"n_b_range": (0, 5)}, "n_b_range"), ({"n_b_range": (6, 5)}, "A <= B"),
                                          ({"epsilon": 1.5}, "epsilon"), ({"r_minus": 0.5}, "r_minus")])
def test_bad_cep_settings_are_refused_by_name(kwargs, name):
    with pytest.raises(ValueError, match=name):
        CEPPolicy(**kwargs)


def _clean_run(seed, comm=None):
    env = sc.make_env(sc.ArenaSpec(rows=6, cols=6, dirt="all", obstacles="none"), 2, max_steps=800, seed=seed,
                      perception="tile", comm=comm)
    return run_episode(env, load_team("cep", 2), seed=seed)


def test_cep_is_a_built_in_that_cleans_a_small_floor_the_same_way_for_the_same_seed():
    assert isinstance(load_policy("cep"), CEPPolicy)
    first, again = _clean_run(4), _clean_run(4)
    assert first.cleaned_fraction[-1] == 1.0
    np.testing.assert_array_equal(first.cleaned_fraction, again.cleaned_fraction)
