"""The tile backend checked step by step against the physics (``swarm-clean validate-backends``).

Seeded MuJoCo episodes with random actions; at every step, from the physics' state before it (the
tile under each robot's centre, the nearest cardinal heading), the tile rules
(``sim.tiles.resolve_step``) predict each robot's next tile, heading quarter, blocked flag (a
FORWARD that did not move) and contacts (wall, obstacle, robot); the physics then steps and the two
are compared. The same step is also run by the task on a ``TilePhysics`` placed in that state (a
copy of the physics env's task), so its rewards, stats and simulated duration are compared with
the physics'. After every step the physics' noiseless IR readings are compared with the tile
table's for the tiles and headings the physics reached, against the noise's standard deviation.
A 1-robot episode run in both backends from the same seed checks that they agree step for step.
Everything returned is plain data (JSON-ready).
"""

from __future__ import annotations

import copy
import math
from collections import Counter

import numpy as np

from swarm_clean.core import epuck
from swarm_clean.maps import rooms
from swarm_clean.maps.arena import ArenaSpec
from swarm_clean.sim import tile_model, tiles
from swarm_clean.sim.motion import FORWARD
from swarm_clean.sim.tile_physics import TilePhysics
from swarm_clean.task.environment import make_env

KIND_NAMES = ("idle", "turn", "move", "blocked_static", "blocked_robot", "head_on", "contested")
ACTION_NAMES = ("FORWARD", "TURN_LEFT", "TURN_RIGHT")
CELL_NAMES = ("free", "wall", "obstacle")
CONTACTS = ("wall", "obstacle", "robot")
CONTACT_BITS = (tiles.CONTACT_WALL, tiles.CONTACT_OBSTACLE, tiles.CONTACT_ROBOT)
# The targets for the one-step agreement (tile, heading and blocked all right), by team size.
ONE_STEP_TARGETS = {2: 0.995, 6: 0.99}
FORWARD_SHARE = 0.5  # random actions: FORWARD half the time, each turn a quarter (more moves, more contacts)
_HALF_PI = math.pi / 2
_MAX_EXAMPLES = 12


def _share(count: int, total: int) -> float | None:
    return count / total if total else None


def floors(n_robots: int, seed: int = 0) -> dict[str, ArenaSpec]:
    """The floors a team is validated on: the reference 10 x 10 and a generated level-4 room for
    1 and 2 robots; a 20 x 20 floor (30 % dirt, 12 obstacles) and a crowded 8 x 8 one for larger
    teams (the crowded one tests the robot-robot rules: queues, contests, head-on pairs)."""
    if n_robots <= 2:
        return {"reference 10x10": ArenaSpec(), f"room level 4 (seed {seed})": rooms.generate(4, seed)}
    return {"20x20, 12 obstacles": ArenaSpec(rows=20, cols=20, dirt=0.3, obstacles=12, seed=seed),
            "8x8, 4 obstacles (crowded)": ArenaSpec(rows=8, cols=8, dirt=0.3, obstacles=4, seed=seed)}


def _quarters(env) -> np.ndarray:
    return np.round(env.physics.robot_poses()[:, 2] / _HALF_PI).astype(np.int64) % 4


def _predict(grid: np.ndarray, tile_list, quarter: np.ndarray, actions: np.ndarray) -> dict:
    """The tile rules' outcome of one step from (tiles, quarters), one arena."""
    n = len(quarter)
    new_tiles, new_quarter = np.empty((1, n, 2), np.int64), np.empty((1, n), np.int64)
    contact, entered, kind = np.empty((1, n), np.int8), np.empty((1, n, 2), np.int64), np.empty((1, n), np.int8)
    tiles.resolve_step(grid[None], np.array(tile_list, dtype=np.int64).reshape(1, n, 2), quarter[None],
                       actions[None].astype(np.int64), np.zeros((1, n), bool),
                       new_tiles, new_quarter, contact, entered, kind)
    return {"tiles": new_tiles[0], "quarter": new_quarter[0], "contact": contact[0], "kind": kind[0]}


def _ir(env, model, grid) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(physics raw, table raw, the noise's std at the physics' readings), each (n, 8), no noise drawn."""
    distances = env.physics.proximity_distances()
    physics_raw = epuck.ir_raw(distances)
    codes = tiles.neighbourhood_codes(grid[None], np.array(env.task.tile_list, dtype=np.int64)[None],
                                      _quarters(env)[None])[0]
    table_raw = epuck.ir_raw(tile_model.ir_distances(model, codes))
    d = np.where((distances < 0) | (distances > epuck.IR_RANGE), epuck.IR_RANGE, distances)
    return physics_raw, table_raw, physics_raw * np.interp(d, epuck.IR_DISTANCE, epuck.IR_SIGMA)


def _tile_step(env, layout, actions: np.ndarray):
    """The task's step on a TilePhysics placed where the physics' robots are: (rewards, stats, duration s)."""
    task = copy.deepcopy(env.task)
    physics = TilePhysics(layout, task.n_robots)
    for i, (x, y, yaw) in enumerate(env.physics.pose_list()):
        physics.place_robot(i, x, y, yaw)
    task.before_step(actions, physics)
    task.run_motion(physics)
    task.after_step(physics)
    return task.get_reward(physics), task.stats(), physics.time()


def _situation(grid, tile_list, quarter, actions, predicted, i: int) -> dict:
    """What robot ``i`` faced: the cell ahead, the others nearby and every robot's predicted kind."""
    ix, iy = tile_list[i]
    dx, dy = tiles.DIRECTIONS[quarter[i]]
    ahead = (ix + int(dx), iy + int(dy))
    others = [{"robot": j, "tile": list(tile_list[j]), "quarter": int(quarter[j]),
               "action": ACTION_NAMES[int(actions[j])], "kind": KIND_NAMES[int(predicted["kind"][j])]}
              for j in range(len(tile_list)) if j != i
              and abs(tile_list[j][0] - ix) + abs(tile_list[j][1] - iy) <= 2]
    return {"cell_ahead": CELL_NAMES[int(grid[ahead[0] + 1, ahead[1] + 1])], "robots_within_2": others}


def _example(env, grid, tile_list, quarter, actions, predicted, i: int) -> dict:
    """One disagreeing robot-step: the state before, the prediction, what the physics did and the situation."""
    events, pose = env.task.tracker.events, env.physics.pose_list()[i]
    after = env.task.tile_list[i]
    return {"robot": i, "tile": list(tile_list[i]), "quarter": int(quarter[i]), "action": ACTION_NAMES[actions[i]],
            "start_tiles_shared": len(set(tile_list)) < len(tile_list),
            "predicted": {"kind": KIND_NAMES[int(predicted["kind"][i])], "tile": predicted["tiles"][i].tolist(),
                          "quarter": int(predicted["quarter"][i]),
                          "contacts": [c for c, b in zip(CONTACTS, CONTACT_BITS) if predicted["contact"][i] & b]},
            "physics": {"tile": list(after), "quarter": int(_quarters(env)[i]),
                        "contacts": [c for c in CONTACTS if getattr(events, c)[i]],
                        "pose": [round(v, 4) for v in pose]},
            **_situation(grid, tile_list, quarter, actions, predicted, i)}


def _validate_case(arena: ArenaSpec, n_robots: int, *, episodes: int, steps: int, seed: int,
                   model: tile_model.TileModel) -> dict:
    """Agreement figures for one team size on one floor."""
    layout = arena.layout()
    grid = TilePhysics(layout, n_robots).grid
    rng = np.random.default_rng([seed, n_robots])
    probabilities = [FORWARD_SHARE, (1 - FORWARD_SHARE) / 2, (1 - FORWARD_SHARE) / 2]
    right = Counter()  # quantity -> robot-steps (or steps) it was right
    by_kind, by_kind_right = Counter(), Counter()
    errors = {"ir_abs": [], "ir_sigma": [], "ir_abs_near": [], "ir_sigma_near": [], "duration": []}
    robot_steps = env_steps = outcome_steps = reward_right = stats_right = 0
    examples = []
    for episode in range(episodes):
        env = make_env(arena, n_robots, seed=seed + episode, max_steps=steps)
        timestep = env.reset()
        while not timestep.last():
            tile_list, quarter = env.task.tile_list, _quarters(env)
            actions = rng.choice(3, size=n_robots, p=probabilities)
            predicted = _predict(grid, tile_list, quarter, actions)
            tile_reward, tile_stats, tile_duration = _tile_step(env, layout, actions)
            time_before = env.physics.time()
            timestep = env.step(actions)
            after_tiles, after_quarter = np.array(env.task.tile_list), _quarters(env)
            events = env.task.tracker.events
            moved = (after_tiles != np.array(tile_list)).any(axis=1)
            blocked = (actions == FORWARD) & ~moved
            predicted_blocked = (actions == FORWARD) & (predicted["tiles"] == np.array(tile_list)).all(axis=1)
            checks = {"tile": (after_tiles == predicted["tiles"]).all(axis=1),
                      "heading": after_quarter == predicted["quarter"],
                      "blocked": blocked == predicted_blocked}
            for name, bit in zip(CONTACTS, CONTACT_BITS):
                checks[f"contact_{name}"] = np.array(getattr(events, name)) == ((predicted["contact"] & bit) > 0)
            one_step = checks["tile"] & checks["heading"] & checks["blocked"]
            contacts = checks["contact_wall"] & checks["contact_obstacle"] & checks["contact_robot"]
            for name, ok in checks.items():
                right[name] += int(ok.sum())
            right["one_step"] += int(one_step.sum())
            right["contacts"] += int(contacts.sum())
            for i, k in enumerate(predicted["kind"].tolist()):
                by_kind[KIND_NAMES[k]] += 1
                by_kind_right[KIND_NAMES[k]] += bool(one_step[i] and contacts[i])
            robot_steps += n_robots
            env_steps += 1
            if len(set(tile_list)) == n_robots:  # the tile world's premise: one robot per tile
                right["distinct_steps"] += n_robots
                right["distinct_one_step"] += int(one_step.sum())
            outcomes_agree = bool(one_step.all() and contacts.all())
            rewards_equal = bool(np.array_equal(tile_reward, np.asarray(timestep.reward)))
            outcome_steps += outcomes_agree
            reward_right += outcomes_agree and rewards_equal
            stats_right += outcomes_agree and tile_stats == env.task.stats()
            errors["duration"].append(tile_duration - (env.physics.time() - time_before))
            physics_raw, table_raw, sigma = _ir(env, model, grid)
            near = (physics_raw > epuck.IR_RAW[-1]) | (table_raw > epuck.IR_RAW[-1])
            errors["ir_abs"].append(np.abs(physics_raw - table_raw).ravel())
            errors["ir_sigma"].append(sigma.ravel())
            errors["ir_abs_near"].append(np.abs(physics_raw - table_raw)[near])
            errors["ir_sigma_near"].append(sigma[near])
            for i in np.flatnonzero(~(one_step & contacts))[:max(0, _MAX_EXAMPLES - len(examples))]:
                examples.append({"episode": episode, "step": env.task.step_index,
                                 **_example(env, grid, tile_list, quarter, actions, predicted, int(i))})
        env.close()
    ir = {name: np.concatenate(values) for name, values in errors.items() if name.startswith("ir")}
    durations = np.abs(np.array(errors["duration"]))
    return {
        "team_size": n_robots, "floor_spec": arena.to_dict(), "episodes": episodes, "steps": env_steps,
        "robot_steps": robot_steps,
        "one_step_agreement": _share(right["one_step"], robot_steps),
        "agreement": {name: _share(right[name], robot_steps) for name in ("tile", "heading", "blocked")},
        "contacts_agreement": _share(right["contacts"], robot_steps),
        "steps_from_shared_tiles": (robot_steps - right["distinct_steps"]) // n_robots,
        "one_step_agreement_from_distinct_tiles": _share(right["distinct_one_step"], right["distinct_steps"]),
        "contacts": {name: _share(right[f"contact_{name}"], robot_steps) for name in CONTACTS},
        "outcomes_agreement_steps": _share(outcome_steps, env_steps),
        "reward_agreement": _share(reward_right, outcome_steps),
        "reward_and_outcomes_agreement": _share(reward_right, env_steps),
        "stats_agreement": _share(stats_right, outcome_steps),
        "duration": {"mean_abs_error_s": float(durations.mean()) if durations.size else None,
                     "within_one_control_period": _share(int((durations <= model.control_period + 1e-9).sum()),
                                                        durations.size)},
        "ir": {"readings": int(ir["ir_abs"].size), "mae_raw": float(ir["ir_abs"].mean()),
               "noise_std_raw": float(ir["ir_sigma"].mean()),
               "readings_in_range": int(ir["ir_abs_near"].size),
               "mae_raw_in_range": float(ir["ir_abs_near"].mean()) if ir["ir_abs_near"].size else None,
               "noise_std_raw_in_range": float(ir["ir_sigma_near"].mean()) if ir["ir_sigma_near"].size else None},
        "by_kind": {k: {"robot_steps": by_kind[k], "agreement": _share(by_kind_right[k], by_kind[k])}
                    for k in KIND_NAMES if by_kind[k]},
        "disagreements": robot_steps - right["one_step"], "contact_disagreements": robot_steps - right["contacts"],
        "examples": examples,
    }


def identity_check(arena: ArenaSpec | None = None, *, steps: int = 200, seed: int = 0) -> dict:
    """A 1-robot episode with seeded actions on both backends from the same seed: identical tiles,
    headings, rewards and stats step for step? Returns the verdict and the first step that differs."""
    arena = ArenaSpec() if arena is None else arena
    envs = {b: make_env(arena, 1, seed=seed, max_steps=steps, backend=b) for b in ("physics", "tiles")}
    rng = np.random.default_rng([seed, 1, 1])
    probabilities = [FORWARD_SHARE, (1 - FORWARD_SHARE) / 2, (1 - FORWARD_SHARE) / 2]
    steps_run, first, what = 0, None, []
    stamps = {b: env.reset() for b, env in envs.items()}
    while True:
        seen = {b: (env.task.tile_list, _quarters(env).tolist(), np.asarray(stamps[b].reward).tolist(),
                    env.task.stats(), stamps[b].step_type) for b, env in envs.items()}
        what = [name for name, p, t in zip(("tiles", "headings", "rewards", "stats", "step type"),
                                           seen["physics"], seen["tiles"]) if p != t]
        if what:
            first = steps_run
            break
        if stamps["physics"].last():
            break
        actions = rng.choice(3, size=1, p=probabilities)
        stamps = {b: env.step(actions) for b, env in envs.items()}
        steps_run += 1
    for env in envs.values():
        env.close()
    return {"floor_spec": arena.to_dict(), "seed": seed, "steps": steps_run, "identical": first is None,
            "first_difference_step": first, "differs_in": what}


def validate_backends(team_sizes=(1, 2, 6), floors_for=floors, episodes: int = 10, steps: int = 300,
                      seed: int = 0, identity_steps: int = 300) -> dict:
    """Agreement of the tile backend with the physics, per team size and floor (see the module).

    Args:
      team_sizes: robots per arena; ``floors_for(n, seed)`` gives each size's floors by name.
      episodes, steps: physics episodes per (team size, floor) and the most steps in each
        (an episode also ends when no dirt is left).
      identity_steps: the length of the 1-robot identity episode (0: skip it).
    """
    if not team_sizes or any(isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1
                             for n in team_sizes):
        raise ValueError(f"team_sizes must be positive robot counts, e.g. (1, 2, 6); got {team_sizes!r}")
    for name, value in (("episodes", episodes), ("steps", steps)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
            raise ValueError(f"{name} must be a positive integer, got {value!r}")
    model = tile_model.load()
    cases = []
    for n in team_sizes:
        for name, arena in floors_for(int(n), seed).items():
            case = _validate_case(arena, int(n), episodes=int(episodes), steps=int(steps), seed=seed, model=model)
            target = ONE_STEP_TARGETS.get(int(n))
            case["floor"] = name
            case["target"] = target
            case["target_met"] = None if target is None else case["one_step_agreement"] >= target
            case["ir"]["below_noise"] = case["ir"]["mae_raw"] < case["ir"]["noise_std_raw"]
            cases.append(case)
    result = {"settings": {"team_sizes": [int(n) for n in team_sizes], "episodes": int(episodes), "steps": int(steps),
                           "seed": seed, "forward_share": FORWARD_SHARE, "tile_model": model.source},
              "cases": cases}
    if identity_steps:
        result["identity"] = identity_check(steps=identity_steps, seed=seed)
    return result
