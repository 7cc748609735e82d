"""Training throughput of independent PPO: env steps/s (updates included) for 1, 2 and 6 robots.

    python experiments/bench_train.py                       # 2 episodes x 1000 steps per team size
    python experiments/bench_train.py --steps 300 --update step --epochs 1 --robots 1   # run 4's per-step updates
    python experiments/bench_train.py --envs 1 2           # K = 1 against K = 2 arenas per learner
    python experiments/bench_train.py --robots 2 --side 20 --steps 10000 --update every:1000   # memory, long episode
    python experiments/bench_train.py --robots 2 6 --policy mlp cnn relational --sharing independent shared
    python experiments/bench_train.py --backend tiles      # the batched tile backend (bench_train_tiles.py)

Each case trains in a fresh process (so its peak RSS is its own) on the reference arenas: 10 x 10
for 1 and 2 robots, 20 x 20 for 6 (as reference runs 1, 6, 7). Then the same process steps the
same episodes (same seeds, same arenas) with uniformly random actions and no learner: the bare
env. Printed per case:

* env steps per CPU second of the training's episode loop (set-up and the final plots left out)
  and of the bare env, and their ratio: the share of the env's own speed that training keeps;
* with K = 1, the same for a *replay*: the bare env stepping the very actions training chose,
  episode by episode (same seeds, so the same trajectories). Random actions are cheaper to
  simulate than a learner's: a FORWARD step simulates ~1.4 s of physics, a turn 0.5 s, and
  learners drive forward more often than a third of the time. ``replay ratio`` is training's
  rate over the replay's: what the learner itself costs, on the same physics;
* the shares of the loop's CPU time in simulation (env build, reset, physics), acting
  (the batched policy forward pass and storing the transition) and learner updates;
* update ms per env step (for per-step updates: the cost of one update of one robot);
* acting ms per robot-step: the acting CPU time over env steps x robots, the cost of one robot's
  forward pass (``--policy``: mlp, multi_encoder, cnn, relational; with ``--sharing shared`` the
  robots' forward passes are batched into one);
* env steps per wall second, training (its episode loop, from the run's summary: set-up and the
  K > 1 workers' start-up left out) and bare: with ``--envs K`` > 1 the K arenas play in K
  worker processes (``swarm_clean.learn.rollout``), which only wall time shows (CPU time adds the
  cores up; the workers' CPU time is counted in the loop's and in ``CPU s``), and the bare env
  steps its episodes in K processes, each taking every K-th episode;
* the RSS sampled each second, and the machine's load average at the end.

CPU time (``time.process_time``) is what one case costs whatever else the machine runs; wall
figures depend on the load, which is printed beside them.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time

from swarm_clean.analysis.bench import rss_mb


def bare_episodes(config, episodes: list[int]) -> dict:
    """Steps ``episodes`` of ``config`` (their seeds) one after another with uniformly random actions; CPU s, start and end."""
    import numpy as np

    rng = np.random.default_rng(episodes[0])
    start, cpu = time.time(), time.process_time()
    steps = 0
    for episode in episodes:
        env = config.make_env(seed=config.episode_seed(episode))
        timestep = env.reset()
        while not timestep.last():
            timestep = env.step(rng.integers(3, size=config.robots))
            steps += 1
    return {"env_steps": steps, "cpu_s": time.process_time() - cpu, "start": start, "end": time.time()}


def record_actions() -> dict:
    """Makes ``LockstepArenas`` (K = 1 training) record every episode's actions, for the rest of this
    process (a ``--one`` child); returns {episode: [actions, ...]}. The copy per step lands in
    training's simulation time (about a microsecond of a ~2 ms step)."""
    import numpy as np

    from swarm_clean.learn.loop import LockstepArenas

    played: dict[int, list] = {}
    start, step = LockstepArenas.start, LockstepArenas.step

    def recording_start(self, episodes, overrides):
        self.episode_numbers = list(episodes)
        played.update({episode: [] for episode in episodes})
        start(self, episodes, overrides)

    def recording_step(self, arenas, actions):
        for arena, action in zip(arenas, actions):
            played[self.episode_numbers[arena]].append(np.array(action))
        return step(self, arenas, actions)

    LockstepArenas.start, LockstepArenas.step = recording_start, recording_step
    return played


def replay(config, played: dict) -> dict:
    """Steps each recorded episode's actions on its seed's env, no learner; CPU s and env steps.

    Raises RuntimeError if a replayed episode ends elsewhere than training's did (it would not be
    the same trajectory)."""
    steps, cpu = 0, time.process_time()
    for episode, actions in played.items():
        env = config.make_env(seed=config.episode_seed(episode))
        timestep = env.reset()
        for k, action in enumerate(actions):
            timestep = env.step(action)
            steps += 1
            if timestep.last() != (k == len(actions) - 1):
                raise RuntimeError(f"episode {episode}: the replay ended at step {k + 1}, training at {len(actions)}")
    return {"env_steps": steps, "cpu_s": time.process_time() - cpu}


def bare_env(config, n_envs: int) -> dict:
    """Steps ``config``'s episodes with random actions, in ``n_envs`` processes when > 1 (every K-th episode each); CPU and wall s.

    The wall time runs from the first process's start of stepping to the last one's end, so the
    workers' start-up (imports) is left out.
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    episodes = list(range(1, config.episodes + 1))
    if n_envs == 1:
        parts = [bare_episodes(config, episodes)]
    else:
        with ProcessPoolExecutor(n_envs, mp_context=multiprocessing.get_context("spawn")) as pool:
            parts = list(pool.map(bare_episodes, [config] * n_envs, [episodes[k::n_envs] for k in range(n_envs)]))
    return {"env_steps": sum(p["env_steps"] for p in parts), "cpu_s": sum(p["cpu_s"] for p in parts),
            "wall_s": max(p["end"] for p in parts) - min(p["start"] for p in parts)}


def one_case(robots: int, steps: int, episodes: int, update: str, side: int | None, n_envs: int,
             epochs: int | None, policy: str = "mlp", sharing: str = "independent") -> dict:
    """Trains one team size in this process, then runs its episodes bare; returns throughput, time shares and RSS."""
    import dataclasses

    from swarm_clean.learn.config import PPOConfig, TrainConfig
    from swarm_clean.learn.train import train
    from swarm_clean.maps.arena import ArenaSpec

    side = side or (20 if robots > 2 else 10)
    ppo = PPOConfig(policy=policy) if epochs is None else PPOConfig(n_epochs=epochs, policy=policy)
    config = TrainConfig(name=f"bench_{robots}", robots=robots, arena=ArenaSpec(rows=side, cols=side), steps=steps,
                         episodes=episodes, update=update, checkpoint_every=episodes, ppo=ppo, n_envs=n_envs,
                         sharing=sharing)
    samples, stop = [], threading.Event()

    def sample() -> None:
        while not stop.wait(1.0):
            samples.append(rss_mb())

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    played = record_actions() if n_envs == 1 else None
    with tempfile.TemporaryDirectory() as out:
        cpu, wall = time.process_time(), time.perf_counter()
        summary = train(config, out, progress=False)
        cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    stop.set()
    cpu += summary["time_s"].get("workers", 0.0)  # the arena workers' CPU time (K > 1)
    bare = bare_env(dataclasses.replace(config, n_envs=1), n_envs)
    replayed = replay(config, played) if played else None
    env_steps = summary["env_steps"]
    times = summary["time_s"]
    # The episode loop's CPU time: set-up (SB3 models, TensorBoard files) and the final plots are left out.
    loop_cpu = times["total"]
    training_rate, bare_rate = env_steps / loop_cpu, bare["env_steps"] / bare["cpu_s"]
    return {"robots": robots, "arena": f"{side}x{side}", "steps": env_steps, "update": update, "n_envs": n_envs,
            "policy": policy, "sharing": sharing,
            "acting_ms_per_robot_step": round(1000 * times["acting"] / (env_steps * robots), 3),
            "n_epochs": config.ppo.n_epochs, "cpu_s": round(cpu, 2), "wall_s": round(wall, 2),
            "env_steps_per_cpu_s": round(training_rate, 1), "bare_env_steps_per_cpu_s": round(bare_rate, 1),
            "training_over_bare": round(training_rate / bare_rate, 3),
            "replay_env_steps_per_cpu_s": round(replayed["env_steps"] / replayed["cpu_s"], 1) if replayed else None,
            "training_over_replay": (round(training_rate * replayed["cpu_s"] / replayed["env_steps"], 3)
                                     if replayed else None),
            "env_steps_per_wall_s": round(env_steps / summary["wall_time_s"], 1),
            "bare_env_steps_per_wall_s": round(bare["env_steps"] / bare["wall_s"], 1),
            "loop_cpu_s": round(loop_cpu, 2),
            "share": {k: round(times[k] / loop_cpu, 3) for k in ("simulation", "acting", "updates")},
            "update_ms_per_step": round(1000 * times["updates"] / env_steps, 2),
            "load_average": [round(x, 2) for x in os.getloadavg()],
            "rss_mb": {"first": round(samples[0], 1) if samples else None,
                       "last": round(samples[-1], 1) if samples else None,
                       "peak": round(max(samples), 1) if samples else None}}


def main() -> int:
    if "--backend" in sys.argv:  # the batched tile backend has its own cases and figures
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        import bench_train_tiles

        return bench_train_tiles.main(sys.argv[1:])
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, nargs="+", default=[1, 2, 6])
    parser.add_argument("--steps", type=int, default=1000, help="env steps per episode")
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--update", default="episode", help="episode, step or every:N")
    parser.add_argument("--epochs", type=int, help="PPO epochs per update (default: PPOConfig's 10)")
    parser.add_argument("--envs", type=int, nargs="+", default=[1], help="arenas per learner (n_envs), one case each")
    parser.add_argument("--side", type=int, help="arena side in tiles (default 10, 20 for more than 2 robots)")
    parser.add_argument("--policy", nargs="+", default=["mlp"], help="ppo.policy types, one case each")
    parser.add_argument("--sharing", nargs="+", default=["independent"], help="independent and/or shared")
    parser.add_argument("--json", help="also write the results to this file")
    parser.add_argument("--one", action="store_true", help=argparse.SUPPRESS)  # child process
    args = parser.parse_args()
    for flag, values in (("--robots", args.robots), ("--steps", [args.steps]), ("--episodes", [args.episodes]),
                         ("--envs", args.envs), ("--epochs", [args.epochs or 1]), ("--side", [args.side or 1])):
        if min(values) < 1:
            parser.error(f"{flag} must be at least 1, got {min(values)}")
    if args.one:
        print(json.dumps(one_case(args.robots[0], args.steps, args.episodes, args.update, args.side, args.envs[0],
                                  args.epochs, args.policy[0], args.sharing[0])))
        return 0
    print(f"{'policy':>10} {'sharing':>11} {'act ms/robot-st':>15} "
          f"{'robots':>6} {'arena':>6} {'K':>2} {'steps':>6} {'update':>9} {'CPU s':>6} {'st/CPU s':>8} "
          f"{'bare':>6} {'ratio':>5} {'replay':>6} {'ratio':>5} {'sim':>5} {'act':>5} {'upd':>5} {'upd ms/st':>9} {'st/wall s':>9} "
          f"{'bare':>6} {'load':>5} {'RSS MB peak':>11}")
    results = []
    cases = [(p, s, r, k) for p in args.policy for s in args.sharing for r in args.robots for k in args.envs]
    for policy, sharing, robots, n_envs in cases:
        child = subprocess.run([sys.executable, __file__, "--one", "--robots", str(robots), "--steps",
                                str(args.steps), "--episodes", str(args.episodes), "--update", args.update,
                                "--envs", str(n_envs), *(["--epochs", str(args.epochs)] if args.epochs else []),
                                *(["--side", str(args.side)] if args.side else []),
                                "--policy", policy, "--sharing", sharing],
                               capture_output=True, text=True, check=True)
        r = json.loads(child.stdout.strip().splitlines()[-1])
        results.append(r)
        share = r["share"]
        print(f"{policy:>10} {sharing:>11} {r['acting_ms_per_robot_step']:>15.3f} {robots:>6} {r['arena']:>6} "
              f"{n_envs:>2} {r['steps']:>6} {r['update']:>9} {r['cpu_s']:>6.1f} "
              f"{r['env_steps_per_cpu_s']:>8.1f} {r['bare_env_steps_per_cpu_s']:>6.1f} "
              f"{r['training_over_bare']:>5.2f} {r['replay_env_steps_per_cpu_s'] or float('nan'):>6.1f} "
              f"{r['training_over_replay'] or float('nan'):>5.2f} {share['simulation']:>5.0%} {share['acting']:>5.0%} "
              f"{share['updates']:>5.0%} {r['update_ms_per_step']:>9.2f} {r['env_steps_per_wall_s']:>9.1f} "
              f"{r['bare_env_steps_per_wall_s']:>6.1f} {r['load_average'][0]:>5.2f} {r['rss_mb']['peak']:>11}",
              flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": f"{os.cpu_count()} CPU(s)", "cases": results}, f, indent=2)
    return 0


if __name__ == "__main__":
    start = time.perf_counter()
    code = main()
    print(f"# {time.perf_counter() - start:.0f} s in all", file=sys.stderr)
    sys.exit(code)
