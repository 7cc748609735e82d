"""Training throughput of independent PPO: env steps/s (updates included) for 1, 2 and 6 robots.

    python experiments/bench_train.py                       # 1 full episode (1000 steps) per team size
    python experiments/bench_train.py --steps 200 --robots 1 2
    python experiments/bench_train.py --robots 2 --side 20 --steps 10000 --update every:1000   # memory, long episode

Each case trains in a fresh process (so its peak RSS is its own) on the reference arenas: 10 x 10
for 1 and 2 robots, 20 x 20 for 6 (as reference runs 1, 6, 7). Printed per case: env steps/s and
robot-steps/s, the share of wall time in simulation (env build, reset, physics), in acting
(policy forward passes) and in learner updates, and the RSS sampled each second.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import threading
import time

from swarm_clean.bench import rss_mb


def one_case(robots: int, steps: int, episodes: int, update: str, side: int | None) -> dict:
    """Trains one team size in this process; returns throughput, time shares and RSS samples."""
    from swarm_clean import ippo
    from swarm_clean.arena import ArenaSpec
    from swarm_clean.config import TrainConfig

    side = side or (20 if robots > 2 else 10)
    config = TrainConfig(name=f"bench_{robots}", robots=robots, arena=ArenaSpec(rows=side, cols=side), steps=steps,
                         episodes=episodes, update=update, checkpoint_every=episodes)
    samples, stop = [], threading.Event()

    def sample() -> None:
        while not stop.wait(1.0):
            samples.append(rss_mb())

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    with tempfile.TemporaryDirectory() as out:
        summary = ippo.train(config, out, progress=False)
    stop.set()
    wall = summary["wall_time_s"]
    times = summary["time_s"]
    return {"robots": robots, "arena": f"{side}x{side}", "steps": summary["env_steps"], "update": update,
            "wall_s": wall, "env_steps_per_s": summary["steps_per_second"],
            "robot_steps_per_s": round(summary["steps_per_second"] * robots, 1),
            "share": {k: round(v / wall, 3) for k, v in times.items()},
            "rss_mb": {"first": round(samples[0], 1) if samples else None,
                       "last": round(samples[-1], 1) if samples else None,
                       "peak": round(max(samples), 1) if samples else None}}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, nargs="+", default=[1, 2, 6])
    parser.add_argument("--steps", type=int, default=1000, help="env steps per episode")
    parser.add_argument("--episodes", type=int, default=1)
    parser.add_argument("--update", default="episode", help="episode, step or every:N")
    parser.add_argument("--side", type=int, help="arena side in tiles (default 10, 20 for more than 2 robots)")
    parser.add_argument("--one", action="store_true", help=argparse.SUPPRESS)  # child process
    args = parser.parse_args()
    if args.one:
        print(json.dumps(one_case(args.robots[0], args.steps, args.episodes, args.update, args.side)))
        return 0
    print(f"{'robots':>6} {'arena':>6} {'steps':>6} {'update':>11} {'wall s':>7} {'env st/s':>8} {'robot st/s':>10} "
          f"{'sim':>5} {'act':>5} {'update':>6} {'RSS MB first/last/peak':>23}")
    for robots in args.robots:
        child = subprocess.run([sys.executable, __file__, "--one", "--robots", str(robots), "--steps", str(args.steps),
                                "--episodes", str(args.episodes), "--update", args.update,
                                *(["--side", str(args.side)] if args.side else [])],
                               capture_output=True, text=True, check=True)
        r = json.loads(child.stdout.strip().splitlines()[-1])
        share, rss = r["share"], r["rss_mb"]
        print(f"{robots:>6} {r['arena']:>6} {r['steps']:>6} {r['update']:>11} {r['wall_s']:>7.1f} "
              f"{r['env_steps_per_s']:>8.1f} {r['robot_steps_per_s']:>10.1f} {share['simulation']:>5.0%} "
              f"{share['acting']:>5.0%} {share['updates']:>6.0%} {rss['first']:>7}/{rss['last']}/{rss['peak']}",
              flush=True)
    return 0


if __name__ == "__main__":
    start = time.perf_counter()
    code = main()
    print(f"# {time.perf_counter() - start:.0f} s in all", file=sys.stderr)
    sys.exit(code)
