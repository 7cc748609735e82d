"""Training throughput on the batched tile backend: robot-steps/s of PPO training, updates included.

    python experiments/bench_train.py --backend tiles                 # 1, 2, 6 robots x B = 1, 64, 1024, 4096
    python experiments/bench_train.py --backend tiles --robots 2 --arenas 256 --epochs 4

Each case trains one config with ``backend: tiles`` and ``n_envs: B`` for two rounds of B
episodes (``--steps`` each; the reference floors: 10 x 10 for 1 and 2 robots, 20 x 20 for 6),
independent learners with the reference 2 x 128 MLP, episodic updates, PPO minibatches of
64 x B transitions (as many minibatch steps per update as the reference's one-arena update) and
``torch_threads`` = every core. Printed per case: robot-steps per wall second of the episode loop
(from the run's summary; set-up left out), and the shares of its CPU time in simulation, acting
and updates. The machine's load average is printed beside them.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time


def one_case(robots: int, arenas: int, steps: int, epochs: int | None, threads: int, seed: int = 0) -> dict:
    from swarm_clean.learn.config import PPOConfig, TrainConfig
    from swarm_clean.learn.train import train
    from swarm_clean.maps.arena import ArenaSpec

    arena = ArenaSpec() if robots <= 2 else ArenaSpec(rows=20, cols=20)
    ppo = PPOConfig(batch_size=64 * arenas, **({"n_epochs": epochs} if epochs else {}))
    config = TrainConfig(name=f"bench_tiles_{robots}x{arenas}", robots=robots, arena=arena, steps=steps,
                         episodes=2 * arenas, n_envs=arenas, backend="tiles", ppo=ppo, seed=seed,
                         checkpoint_every=10 ** 9, torch_threads=threads)
    with tempfile.TemporaryDirectory() as folder:
        summary = train(config, os.path.join(folder, "run"), progress=False)
    seconds = summary["time_s"]
    robot_steps = summary["env_steps"] * robots if "env_steps" in summary else 2 * arenas * steps * robots
    busy = seconds["simulation"] + seconds["acting"] + seconds["updates"]
    return {"robots": robots, "arenas": arenas, "steps": steps, "epochs": ppo.n_epochs, "threads": threads,
            "robot_steps": robot_steps, "wall_s": summary["wall_time_s"],
            "robot_steps_per_wall_s": robot_steps / summary["wall_time_s"],
            "share": {k: seconds[k] / busy for k in ("simulation", "acting", "updates")},
            "load_average": os.getloadavg()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", choices=["tiles"], required=True)
    parser.add_argument("--robots", type=int, nargs="+", default=[1, 2, 6])
    parser.add_argument("--arenas", type=int, nargs="+", default=[1, 64, 1024, 4096])
    parser.add_argument("--steps", type=int, default=100, help="env steps per episode (default 100)")
    parser.add_argument("--epochs", type=int, help="PPO epochs per update (default: PPOConfig's 10)")
    parser.add_argument("--threads", type=int, default=os.cpu_count(), help="torch threads (default: every core)")
    parser.add_argument("--json", help="also write the results to this file")
    args = parser.parse_args(argv)
    for flag, values in (("--robots", args.robots), ("--arenas", args.arenas), ("--steps", [args.steps]),
                         ("--threads", [args.threads])):
        if min(values) < 1:
            parser.error(f"{flag} must be at least 1, got {min(values)}")
    print(f"{'robots':>6} {'B':>5} {'steps':>5} {'epochs':>6} {'robot-steps/s':>13} {'sim':>5} {'act':>5} "
          f"{'upd':>5} {'wall s':>7} {'load':>5}")
    results = []
    for robots in args.robots:
        for arenas in args.arenas:
            r = one_case(robots, arenas, args.steps, args.epochs, args.threads)
            results.append(r)
            share = r["share"]
            print(f"{robots:>6} {arenas:>5} {args.steps:>5} {r['epochs']:>6} {r['robot_steps_per_wall_s']:>13,.0f} "
                  f"{share['simulation']:>5.0%} {share['acting']:>5.0%} {share['updates']:>5.0%} {r['wall_s']:>7.1f} "
                  f"{r['load_average'][0]:>5.2f}", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": f"{os.cpu_count()} CPU(s)", "cases": results}, f, indent=2)
    return 0


if __name__ == "__main__":
    start = time.perf_counter()
    code = main()
    print(f"# {time.perf_counter() - start:.0f} s in all")
    raise SystemExit(code)
