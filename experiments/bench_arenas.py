"""Several arenas per learner: env steps per wall second of K = 1 in-process against K arenas in worker processes.

    python experiments/bench_arenas.py [--robots 2] [--steps 500] [--rounds 4] [--envs 2] [--segment episode 100 1]

The rollout alone (``swarm_clean.learn.rollout``: physics and the team's batched acting, no learner
update): K = 1 plays its episodes one after another in this process; K arenas play a round of
K episodes at once, each in its own worker process, in segments of ``--segment`` env steps
("episode": whole episodes, as ``update: episode`` trains; 100: ``every:100``; 1: ``update:
step``, a round trip per env step) with the team's weights sent with every segment. Both play
the same seeded episodes. Printed per case: env steps per wall second and the speed-up over
K = 1, and env steps per CPU second of all processes (this one and the workers, from the CPU
time each segment reports), with the load average: wall time is what the parallelism buys, and
it needs free cores.
"""

from __future__ import annotations

import argparse
import os
import time

from swarm_clean.learn.acting import TeamActor
from swarm_clean.learn.config import TrainConfig
from swarm_clean.learn.learner import create_learners
from swarm_clean.learn.rollout import ArenaWorkers
from swarm_clean.maps.arena import ArenaSpec


def run(config: TrainConfig, actor, n_envs: int, processes: bool, segment: int | None, rounds: int) -> dict:
    """Plays ``rounds`` rounds of ``n_envs`` episodes in segments of ``segment`` steps; env steps, wall and CPU s."""
    with ArenaWorkers(config, n_envs, actor, processes=processes) as workers:
        steps, cpu_elsewhere = 0, 0.0
        wall, cpu = time.perf_counter(), time.process_time()
        for r in range(rounds):
            workers.start([r * n_envs + k + 1 for k in range(n_envs)], [{}] * n_envs)
            running = list(range(n_envs))
            while running:
                segments = workers.play(running, segment)
                steps += sum(len(s.actions) for s in segments)
                cpu_elsewhere += sum(s.cpu["total"] for s in segments) if processes else 0.0
                running = [k for k, s in zip(running, segments) if not s.done]
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu + cpu_elsewhere
    return {"env_steps": steps, "wall_s": wall, "cpu_s": cpu}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=2)
    parser.add_argument("--steps", type=int, default=500, help="env steps per episode")
    parser.add_argument("--rounds", type=int, default=4, help="rounds of K episodes (K = 1 plays K times as many)")
    parser.add_argument("--envs", type=int, default=2, help="K, arenas in worker processes")
    parser.add_argument("--segment", nargs="+", default=["episode", "100", "1"],
                        help="segment lengths in env steps ('episode': whole episodes), one case each")
    args = parser.parse_args()
    config = TrainConfig(robots=args.robots, arena=ArenaSpec(rows=20, cols=20) if args.robots > 2 else ArenaSpec(),
                         steps=args.steps, epsilon=None)
    actor = TeamActor([learner.model.policy for learner in create_learners(config)])
    base = run(config, actor, 1, False, None, args.envs * args.rounds)
    base_rate = base["env_steps"] / base["wall_s"]
    print(f"robots {args.robots}, {args.steps}-step episodes: K=1 in-process {base_rate:.0f} env steps/wall s, "
          f"{base['env_steps'] / base['cpu_s']:.0f}/CPU s (load {os.getloadavg()[0]:.2f})", flush=True)
    for segment in args.segment:
        length = None if segment == "episode" else int(segment)
        result = run(config, actor, args.envs, True, length, args.rounds)
        rate = result["env_steps"] / result["wall_s"]
        print(f"robots {args.robots}: K={args.envs} processes, segments of {segment:>7}: {rate:.0f} env steps/wall s "
              f"= {rate / base_rate:.2f}x, {result['env_steps'] / result['cpu_s']:.0f}/CPU s "
              f"(load {os.getloadavg()[0]:.2f})", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
