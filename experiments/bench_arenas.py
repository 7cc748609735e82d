"""K arenas in lock-step: env steps per wall second for K = 1, and K = 2 in threads or in worker processes.

    python experiments/bench_arenas.py [--robots 2] [--steps 500]

The comparison behind ``swarm_clean.ippo.Arenas`` (threads around ``mj_step``, which releases
the GIL): the same seeded episodes with random actions, stepped one arena at a time, two at a
time in a thread pool, and two at a time in two worker processes fed through pipes. Wall time
is what parallelism buys, so the machine's load average is printed with each figure.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import time

import numpy as np

from swarm_clean.arena import ArenaSpec
from swarm_clean.ippo import Arenas
from swarm_clean.config import TrainConfig


def _worker(connection, config: TrainConfig) -> None:
    env = None
    while True:
        command, value = connection.recv()
        if command == "build":
            env = config.make_env(seed=value)
            connection.send(env.reset().last())
        elif command == "step":
            timestep = env.step(value)
            connection.send(timestep.last())
        else:
            return


def run(config: TrainConfig, n_envs: int, mode: str, rounds: int) -> float:
    """Env steps per wall second over ``rounds`` rounds of ``n_envs`` episodes."""
    rng = np.random.default_rng(0)
    steps = 0
    if mode == "processes":
        pipes = [multiprocessing.Pipe() for _ in range(n_envs)]
        workers = [multiprocessing.Process(target=_worker, args=(child, config)) for _, child in pipes]
        for worker in workers:
            worker.start()
    else:
        arenas = Arenas(n_envs if mode == "threads" else 1)
    start = time.perf_counter()
    for r in range(rounds):
        seeds = [config.episode_seed(r * n_envs + k + 1) for k in range(n_envs)]
        if mode == "processes":
            for (parent, _), seed in zip(pipes, seeds):
                parent.send(("build", seed))
            for parent, _ in pipes:
                parent.recv()
            for _ in range(config.steps):
                actions = rng.integers(3, size=(n_envs, config.robots))
                for (parent, _), action in zip(pipes, actions):
                    parent.send(("step", action))
                for parent, _ in pipes:
                    parent.recv()
                steps += n_envs
        else:
            arenas.build(config.make_env, seeds)
            arenas.reset()
            for _ in range(config.steps):
                arenas.step(list(range(n_envs)), rng.integers(3, size=(n_envs, config.robots)))
                steps += n_envs
    wall = time.perf_counter() - start
    if mode == "processes":
        for parent, _ in pipes:
            parent.send(("stop", None))
        for worker in workers:
            worker.join()
    else:
        arenas.close()
    return steps / wall


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=2)
    parser.add_argument("--steps", type=int, default=500, help="env steps per episode")
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    config = TrainConfig(robots=args.robots, arena=ArenaSpec(rows=20, cols=20) if args.robots > 2 else ArenaSpec(),
                         steps=args.steps)
    base = run(config, 1, "sequential", 2 * args.rounds)
    print(f"robots {args.robots}: K=1 {base:.0f} env steps/s (load {os.getloadavg()[0]:.2f})")
    for mode in ("threads", "processes"):
        rate = run(config, 2, mode, args.rounds)
        print(f"robots {args.robots}: K=2 {mode:<9} {rate:.0f} env steps/s = {rate / base:.2f}x "
              f"(load {os.getloadavg()[0]:.2f})", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
