"""Cost of the radio and of the marks: one env step with 10 robots, without and with them.

Prints the CPU time of this process per env step (process time, so other processes on a shared
CPU barely matter; the best of ``--repeats`` alternating runs) without communication, with
rt-ALOHA and with marks of each kind; the radio's ratio (target <= 1.2) and the cost of
``exchange`` alone next to a step; and for the marks (target <= 5 % of a step) the cost of the
feature's own per-step work, ``after_motion`` plus one ``observe`` per robot, called on the live
task after the timed runs. All envs replay the same random actions from the same start, so they
do the same physics.

    python experiments/bench_comm.py [--robots 10] [--steps 60] [--grid 10x10] [--repeats 7]
"""

from __future__ import annotations

import argparse
import math
import platform
import time

import numpy as np

import swarm_clean as sc
from swarm_clean.maps.arena import parse_grid_arg
from swarm_clean.task.features.marks import KINDS, MarkConfig
from swarm_clean.task.features.radio import CommConfig, RadioChannel


def time_steps(env, actions: np.ndarray) -> float:
    """Mean CPU seconds per env step over ``actions`` (one row per step), after a reset."""
    env.reset()
    start = time.process_time()
    for action in actions:
        env.step(action)
    return (time.process_time() - start) / len(actions)


def time_exchange(config: CommConfig, layout, n_robots: int, calls: int, seed: int = 0) -> float:
    """Mean CPU seconds of one ``exchange`` call on random tiles and partly known maps."""
    rng = np.random.RandomState(seed)
    channel = RadioChannel(config, n_robots, layout, np.random.RandomState(seed))
    cols, rows = layout.shape
    knowledge = rng.randint(0, 4, size=(n_robots, cols, rows)).astype(np.int8)
    learned_at = np.where(knowledge > 0, rng.randint(0, 100, size=knowledge.shape), -1).astype(np.int32)
    tiles = np.stack([rng.randint(0, cols, n_robots), rng.randint(0, rows, n_robots)], axis=1)
    start = time.process_time()
    for step in range(1, calls + 1):
        channel.exchange(step, tiles, knowledge, learned_at)
    return (time.process_time() - start) / calls


def time_marks_hooks(env, calls: int) -> float:
    """Mean CPU seconds of the marks' per-step work on ``env``'s task as it is: after_motion and every observe."""
    task, physics = env.task, env.physics
    marks = task.feature("marks")
    start = time.process_time()
    for _ in range(calls):
        marks.after_motion(task, physics)
        for robot in range(task.n_robots):
            marks.observe(task, physics, robot)
    return (time.process_time() - start) / calls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=10)
    parser.add_argument("--steps", type=int, default=60)
    parser.add_argument("--grid", default="10x10", help="RxC tiles")
    parser.add_argument("--repeats", type=int, default=7, help="alternating timed runs of each env")
    args = parser.parse_args()
    rows, cols = parse_grid_arg(args.grid)
    arena = sc.ArenaSpec(rows=rows, cols=cols, dirt="all", obstacles="none")  # never clean: no early end
    config = CommConfig(mode="rt_aloha", range=math.inf, p=0.3)
    actions = np.random.RandomState(0).randint(0, 3, size=(args.steps, args.robots))
    envs = {"no comm": sc.make_env(arena, args.robots, seed=0, max_steps=args.steps + 1),
            "rt_aloha": sc.make_env(arena, args.robots, seed=0, max_steps=args.steps + 1, comm=config)}
    for kind in KINDS:
        envs[f"marks {kind}"] = sc.make_env(arena, args.robots, seed=0, max_steps=args.steps + 1,
                                            marks=MarkConfig(kind=kind, decay=0.01))
    best = {name: math.inf for name in envs}
    for _ in range(args.repeats):
        for name, env in envs.items():
            best[name] = min(best[name], time_steps(env, actions))
    exchange = time_exchange(config, arena.layout(), args.robots, calls=2000)
    print(f"machine: {platform.processor() or platform.machine()}, {platform.python_implementation()} "
          f"{platform.python_version()}")
    print(f"{args.robots} robots, {rows}x{cols} tiles, {args.steps} discrete steps, best of {args.repeats}")
    for name, seconds in best.items():
        print(f"  {name:17s} {seconds * 1e3:8.2f} CPU ms/step")
    print(f"  ratio     {best['rt_aloha'] / best['no comm']:8.3f}  (target <= 1.2)")
    print(f"  exchange  {exchange * 1e6:8.1f} us/call ({config.mode}, everyone in range, p={config.p}), "
          f"{exchange / best['no comm']:.2%} of a step")
    print(f"  comm stats of the last run: {envs['rt_aloha'].task.stats()['comm']}")
    for kind in KINDS:
        name = f"marks {kind}"
        hooks = time_marks_hooks(envs[name], calls=500)
        print(f"  {name:17s} step ratio {best[name] / best['no comm']:6.3f}; its hooks {hooks * 1e6:7.1f} us/step = "
              f"{hooks / best['no comm']:.2%} of a step (target <= 5 %)")


if __name__ == "__main__":
    main()
