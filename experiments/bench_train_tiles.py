"""Training throughput on the batched tile backend: robot-steps/s of PPO training, updates included.

    python experiments/bench_train.py --backend tiles                 # 1, 2, 6 robots x B = 1, 64, 1024, 4096
    python experiments/bench_train.py --backend tiles --robots 2 --arenas 256 --epochs 4
    python experiments/bench_train.py --backend tiles --robots 2 --arenas 64 --threads 1 --before HEAD~3 --rounds 5
    python experiments/bench_train.py --backend tiles --compare HEAD~3 --arenas 64 256   # the update, then and now

Each case trains one config with ``backend: tiles`` and ``n_envs: B`` for two rounds of B
episodes (``--steps`` each; the reference floors: 10 x 10 for 1 and 2 robots, 20 x 20 for 6),
independent learners with the reference 2 x 128 MLP, episodic updates, PPO minibatches of
64 x B transitions (as many minibatch steps per update as the reference's one-arena update) and
``torch_threads`` = every core. Printed per case: robot-steps per wall second of the episode loop
(from the run's summary; set-up left out), and the shares of its CPU time in simulation, acting
and updates. The machine's load average is printed beside them. ``--gemm onednn`` trains with
``ppo_update(..., gemm="onednn")`` (swarm_clean.learn.update), floats other than autograd's
(``--gemm torch onednn``: both, one after the other). ``--before REV`` trains each case first with
the update of commit REV (as ``--compare`` loads it), then with this tree's: before and after in
one run. ``--rounds K`` repeats the variants K times, alternately, and prints each one's medians
per wall second and per CPU second of the loop (simulation, acting and updates; with one thread,
what training costs whatever else the machine runs).

``--compare REV`` times the PPO update alone instead, side by side in one process: the update of
the commit REV (its ``learn/update.py`` and ``learn/fast_update.py``, read with ``git show``) and
this working tree's (and its ``gemm="onednn"`` one, where this torch has oneDNN), alternately on
the same batch from the same weights and Adam state (one robot's ``ppo_update`` of B x
``--steps`` transitions, random observations of the tiles env's size, PPOConfig's minibatches of
64 x B, ``--reps`` times each). Printed per B: the median and fastest seconds per update of each
and its median CPU seconds (with one thread, what the update costs whatever else the machine runs),
the speedup over REV's, update robot-steps/s (transitions per update second; training's bound
when the update is all its time), whether it gave REV's floats and the largest difference in a
weight.
With ``--json`` the figures go under ``update_compare``, the file's ``cases`` kept.
"""

from __future__ import annotations

import argparse
import copy
import functools
import itertools
import json
import os
import statistics
import subprocess
import tempfile
import time
import types


def one_case(robots: int, arenas: int, steps: int, epochs: int | None, threads: int, seed: int = 0,
             gemm: str = "torch", before: str | None = None, update_threads: int = 1) -> dict:
    """One training case; ``before``: trained with that commit's ``ppo_update`` instead of this tree's."""
    from swarm_clean.learn import learner, update
    from swarm_clean.learn.config import PPOConfig, TrainConfig
    from swarm_clean.learn.train import train
    from swarm_clean.maps.arena import ArenaSpec

    # gemm is the config's ppo.update_gemm; ``before`` swaps the learners' update for that commit's.
    learner.ppo_update = update_at(before) if before else update.ppo_update

    arena = ArenaSpec() if robots <= 2 else ArenaSpec(rows=20, cols=20)
    ppo = PPOConfig(batch_size=64 * arenas, update_gemm="torch" if before else gemm,
                    **({"n_epochs": epochs} if epochs else {}))
    config = TrainConfig(name=f"bench_tiles_{robots}x{arenas}", robots=robots, arena=arena, steps=steps,
                         episodes=2 * arenas, n_envs=arenas, backend="tiles", ppo=ppo, seed=seed,
                         checkpoint_every=10 ** 9, torch_threads=threads, update_threads=update_threads)
    with tempfile.TemporaryDirectory() as folder:
        summary = train(config, os.path.join(folder, "run"), progress=False)
    seconds = summary["time_s"]
    robot_steps = summary["env_steps"] * robots if "env_steps" in summary else 2 * arenas * steps * robots
    busy = seconds["simulation"] + seconds["acting"] + seconds["updates"]
    return {"robots": robots, "arenas": arenas, "steps": steps, "epochs": ppo.n_epochs, "threads": threads,
            "update": f"{before[:10]} (before)" if before else f"now, gemm {gemm}"
                      + (f", {update_threads} at once" if update_threads > 1 else ""),
            "update_threads": update_threads,
            "robot_steps": robot_steps, "wall_s": summary["wall_time_s"],
            "robot_steps_per_wall_s": robot_steps / summary["wall_time_s"], "robot_steps_per_cpu_s": robot_steps / busy,
            "share": {k: seconds[k] / busy for k in ("simulation", "acting", "updates")},
            "load_average": os.getloadavg()}


def update_at(rev: str):
    """``ppo_update`` as commit ``rev`` wrote it: its update.py over its fast_update.py, loaded as fresh modules."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

    def module(name: str) -> types.ModuleType:
        source = subprocess.run(["git", "show", f"{rev}:swarm_clean/learn/{name}.py"], cwd=root, check=True,
                                capture_output=True, text=True).stdout
        loaded = types.ModuleType(f"{name}_at_{rev}")
        exec(compile(source, f"{rev}:swarm_clean/learn/{name}.py", "exec"), loaded.__dict__)
        return loaded

    fast_update, update = module("fast_update"), module("update")
    update.fast_update = fast_update  # its own fast path, not this tree's
    return update.ppo_update


def compare_updates(rev: str, arenas: int, steps: int, epochs: int | None, threads: int, reps: int) -> dict:
    """REV's ``ppo_update`` and this tree's, alternately on one batch from one state: seconds per update of each."""
    import numpy as np
    import torch

    from swarm_clean.learn import fast_update
    from swarm_clean.learn.config import PPOConfig, TrainConfig
    from swarm_clean.learn.learner import create_learners
    from swarm_clean.learn.loss import Batch
    from swarm_clean.learn.update import ppo_update
    from swarm_clean.maps.arena import ArenaSpec

    torch.set_num_threads(threads)
    ppo = PPOConfig(batch_size=64 * arenas, **({"n_epochs": epochs} if epochs else {}))
    config = TrainConfig(name="compare", robots=2, arena=ArenaSpec(), steps=steps, n_envs=arenas, backend="tiles",
                         ppo=ppo)
    torch.manual_seed(0)
    model = create_learners(config)[0].model
    n, rng = arenas * steps, np.random.default_rng(0)
    batch = Batch.from_arrays(rng.uniform(-1, 1, (n, model.observation_space.shape[0])), rng.integers(3, size=n),
                              rng.normal(size=n), np.log(rng.uniform(0.2, 0.5, n)), rng.normal(size=n),
                              rng.normal(size=n))
    start = copy.deepcopy((model.policy.state_dict(), model.policy.optimizer.state_dict()))
    updates = {rev: update_at(rev), "now": ppo_update}
    if fast_update.onednn_available():
        updates["now onednn"] = functools.partial(ppo_update, gemm="onednn")
    seconds: dict[str, list[float]] = {name: [] for name in updates}
    cpu_seconds: dict[str, list[float]] = {name: [] for name in updates}
    after = {}
    for rep in range(reps + 1):  # the first round warms up and is left out
        for name, update in updates.items():
            model.policy.load_state_dict(start[0])
            model.policy.optimizer.load_state_dict(start[1])
            np.random.seed(rep)
            began, began_cpu = time.perf_counter(), time.process_time()
            update(model, batch)
            if rep:
                seconds[name].append(time.perf_counter() - began)
                cpu_seconds[name].append(time.process_time() - began_cpu)
            after[name] = [p.detach().clone() for p in model.policy.parameters()]
    figures = {name: {"median_s": statistics.median(s), "min_s": min(s),
                      "median_cpu_s": statistics.median(cpu_seconds[name]),
                      "update_robot_steps_per_s": n / statistics.median(s),
                      "speedup": statistics.median(seconds[rev]) / statistics.median(s),
                      "same_floats": all(torch.equal(a, b) for a, b in zip(after[name], after[rev])),
                      "max_weight_difference": max(float((a - b).abs().max()) for a, b in zip(after[name], after[rev]))}
               for name, s in seconds.items()}
    return {"rev": rev, "arenas": arenas, "steps": steps, "transitions": n, "epochs": ppo.n_epochs,
            "batch_size": ppo.batch_size, "threads": threads, "reps": reps, "updates": figures,
            "load_average": os.getloadavg()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", choices=["tiles"], required=True)
    parser.add_argument("--robots", type=int, nargs="+", default=[1, 2, 6])
    parser.add_argument("--arenas", type=int, nargs="+", default=[1, 64, 1024, 4096])
    parser.add_argument("--steps", type=int, default=100, help="env steps per episode (default 100)")
    parser.add_argument("--epochs", type=int, help="PPO epochs per update (default: PPOConfig's 10)")
    parser.add_argument("--threads", type=int, nargs="+", default=[os.cpu_count()],
                        help="torch threads, one case each (default: every core)")
    parser.add_argument("--gemm", choices=["torch", "onednn"], nargs="+", default=["torch"],
                        help="the update's GEMMs, one case each (ppo_update's gemm; default torch, autograd's floats)")
    parser.add_argument("--update-threads", type=int, nargs="+", default=[1],
                        help="TrainConfig.update_threads (independent learners updated at once), one variant each")
    parser.add_argument("--rounds", type=int, default=1,
                        help="train every variant of a case this many times, alternately; medians printed after")
    parser.add_argument("--before", metavar="REV", help="also train each case with commit REV's update, just before")
    parser.add_argument("--compare", metavar="REV", help="time the update alone: commit REV's against this tree's")
    parser.add_argument("--reps", type=int, default=10, help="--compare: updates of each, alternately (default 10)")
    parser.add_argument("--json", help="also write the results to this file")
    args = parser.parse_args(argv)
    if args.compare:
        return compare_main(args)
    for flag, values in (("--robots", args.robots), ("--arenas", args.arenas), ("--steps", [args.steps]),
                         ("--threads", args.threads), ("--rounds", [args.rounds]),
                         ("--update-threads", args.update_threads)):
        if min(values) < 1:
            parser.error(f"{flag} must be at least 1, got {min(values)}")
    print(f"{'robots':>6} {'B':>5} {'steps':>5} {'epochs':>6} {'threads':>7} {'update':>19} {'robot-steps/s':>13} "
          f"{'per CPU s':>9} {'sim':>5} {'act':>5} {'upd':>5} {'wall s':>7} {'load':>5}")
    results = []
    one_case(args.robots[0], 2, 10, 1, args.threads[0])  # unprinted: the first run in a process pays its warm-up
    for robots, arenas, threads in itertools.product(args.robots, args.arenas, args.threads):
        variants = ([("torch", args.before, 1)] if args.before else []) + [
            (gemm, None, at_once) for at_once in args.update_threads for gemm in args.gemm]
        runs: dict[str, list[dict]] = {}
        for round_ in range(args.rounds):
            for gemm, before, at_once in variants:
                r = one_case(robots, arenas, args.steps, args.epochs, threads, gemm=gemm, before=before,
                             update_threads=at_once)
                r["round"] = round_
                results.append(r)
                runs.setdefault(r["update"], []).append(r)
                share = r["share"]
                print(f"{robots:>6} {arenas:>5} {args.steps:>5} {r['epochs']:>6} {threads:>7} {r['update']:>19} "
                      f"{r['robot_steps_per_wall_s']:>13,.0f} {r['robot_steps_per_cpu_s']:>9,.0f} "
                      f"{share['simulation']:>5.0%} {share['acting']:>5.0%} {share['updates']:>5.0%} "
                      f"{r['wall_s']:>7.1f} {r['load_average'][0]:>5.2f}", flush=True)
        if args.rounds > 1:
            for update, rs in runs.items():
                print(f"# median of {len(rs)}: {update:>19} {statistics.median(x['robot_steps_per_wall_s'] for x in rs):>13,.0f}"
                      f" per wall s, {statistics.median(x['robot_steps_per_cpu_s'] for x in rs):,.0f} per CPU s")
    if args.json:
        write_json(args.json, "cases", results)
    return 0


def write_json(path: str, key: str, results: list[dict]) -> None:
    """Writes ``results`` under ``key`` in the JSON file ``path``, keeping what else it holds."""
    data = {"machine": f"{os.cpu_count()} CPU(s)", "cases": []}
    if os.path.exists(path):
        with open(path) as f:
            data = json.load(f)
    data[key] = results
    with open(path, "w") as f:
        json.dump(data, f, indent=2)


def compare_main(args) -> int:
    """``--compare REV``: the update alone, REV's against this tree's, per B."""
    print(f"{'B':>5} {'N':>6} {'threads':>7} {'update':>10} {'median s':>9} {'min s':>7} {'CPU s':>6} "
          f"{'upd robot-steps/s':>17} "
          f"{'speedup':>7} {'same floats':>11} {'max diff':>8} {'load':>5}")
    results = []
    for arenas, threads in itertools.product(args.arenas, args.threads):
        r = compare_updates(args.compare, arenas, args.steps, args.epochs, threads, args.reps)
        results.append(r)
        for name, f in r["updates"].items():
            print(f"{arenas:>5} {r['transitions']:>6} {threads:>7} {name[:10]:>10} {f['median_s']:>9.3f} "
                  f"{f['min_s']:>7.3f} {f['median_cpu_s']:>6.3f} {f['update_robot_steps_per_s']:>17,.0f} "
                  f"{f['speedup']:>6.2f}x {f['same_floats']!s:>11} {f['max_weight_difference']:>8.1e} "
                  f"{r['load_average'][0]:>5.2f}", flush=True)
    if args.json:
        write_json(args.json, "update_compare", results)
    return 0


if __name__ == "__main__":
    start = time.perf_counter()
    code = main()
    print(f"# {time.perf_counter() - start:.0f} s in all")
    raise SystemExit(code)
