"""The +return planners clean, then come home before their battery runs out, on every level-0-2 room."""

import pytest

import swarm_clean as sc
from swarm_clean.analysis.registry import load_policy
from swarm_clean.maps import rooms
from swarm_clean.policies import EnvSpec


def _episode(spec, name, capacity=1.0, n_robots=1, seed=0):
    env = sc.make_env(spec, n_robots, battery=sc.BatteryConfig(capacity=capacity),
                      reward=sc.RewardConfig.vacuum(), seed=seed, max_steps=1500)
    timestep = env.reset()
    policies = [load_policy(name, i) for i in range(n_robots)]
    for i, policy in enumerate(policies):
        policy.reset(i, EnvSpec.from_env(env, seed))
    while not timestep.last():
        timestep = env.step([p.act(o) for p, o in zip(policies, timestep.observation)])
    return env.task.stats(), timestep


@pytest.mark.parametrize("name", ["grassfire+return", "boustrophedon+return"])
@pytest.mark.parametrize("level", [0, 1, 2])
def test_planners_clean_and_return_on_levels_0_to_2(name, level):
    for seed in range(3):
        stats, timestep = _episode(rooms.generate(level, seed), name)
        assert timestep.discount == 0.0  # ended by the return, not truncated
        assert stats["battery"]["returned"] == [True] and stats["battery"]["depleted"] == [False]
        assert stats["dirty_remaining"] == 0


@pytest.mark.parametrize("name", ["grassfire+return", "boustrophedon+return"])
def test_planners_come_home_before_a_small_battery_runs_out(name):
    for seed in range(3):
        stats, timestep = _episode(rooms.generate(2, seed), name, capacity=0.35)
        assert timestep.discount == 0.0
        assert stats["battery"]["returned"] == [True] and stats["battery"]["depleted"] == [False]


# Three bases side by side (an older rooms.generate(2, 5002, bases=3)): robot 0, hemmed in on its
# base by the other two, called its work done there, never left, so never returned, and the
# episode ran to its step limit.
CROWDED_BASES = """
ddddddd
ddddddd
ddddddd
ddodddd
doddddd
dddB###
ddBB#
"""


@pytest.mark.parametrize("name, spec, seed", [
    ("grassfire+return", lambda: sc.ArenaSpec.from_map(CROWDED_BASES), 2),
    # Two robots meeting head on used to turn to the same side and meet again until both ran flat.
    ("boustrophedon+return", lambda: rooms.generate(4, 100, bases=3), 0),
], ids=["crowded-bases", "head-on"])
def test_a_team_of_three_comes_home_where_it_used_to_jam(name, spec, seed):
    stats, timestep = _episode(spec(), name, n_robots=3, seed=seed)
    assert timestep.discount == 0.0
    assert stats["battery"]["returned"] == [True] * 3 and stats["battery"]["depleted"] == [False] * 3


def test_return_planners_need_a_battery():
    env = sc.make_env(sc.ArenaSpec(), 1, seed=0)
    with pytest.raises(ValueError, match="needs a battery"):
        load_policy("grassfire+return").reset(0, EnvSpec.from_env(env, 0))
