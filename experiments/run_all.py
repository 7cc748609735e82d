"""Runs the reference experiment suite (experiments/run*.yaml), or any subset, in parallel.

    python experiments/run_all.py                          # all nine, one after another
    python experiments/run_all.py run1 run6 --jobs 2       # a subset, two processes at once
    python experiments/run_all.py --scale 0.05 --jobs 2    # a quick look: 5 % of episodes and steps
    python experiments/run_all.py experiments/comm_ppo_2robots_rt_aloha.yaml   # any config file
    python experiments/run_all.py --seeds 3 --ray          # 3 seeds each, as tasks on a local Ray instance
    python experiments/run_all.py --seeds 5 --ray ray://head:10001   # ... on a Ray cluster
    python experiments/run_all.py --full --jobs 2 --resume  # the full-scale suite, in resumable chunks
    python experiments/run_all.py --comm --resume           # the learners' communication comparison (issue 12)
    python experiments/run_all.py --comm-long --resume      # its 2-robot runs continued to 600 episodes
    python experiments/run_all.py --prune experiments/results/full   # keep only each run's latest checkpoint
    python experiments/run_all.py --report experiments/results/full  # the table of every run so far, done or not
    python experiments/run_all.py --full --backend tiles --seeds 5 --jobs 2  # on tiles, both evaluations (run_tiles.py)

Each (config, seed) trains in its own process into OUT/<name>[-scaleF]/seed_<S>/ (a normal run
folder: metrics.csv, plots, summary.json); ``--resume`` continues folders that have checkpoints.
At the end a table of the results is printed and written to OUT/results.md and OUT/results.json.
Ray is optional (``pip install .[ray]``); without ``--ray`` only the standard library is used.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import multiprocessing
import shutil
import signal
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def available_configs() -> dict[str, Path]:
    """Config name (file stem) -> path, for every experiments/run*.yaml."""
    return {p.stem: p for p in sorted(HERE.glob("run*.yaml"))}


def select(names: list[str]) -> list[Path]:
    """The configs that the given names or prefixes (e.g. 'run1', 'run6_2robots') or YAML paths pick."""
    configs = available_configs()
    if not names:
        return list(configs.values())
    picked = []
    for name in names:
        matches = [p for stem, p in configs.items() if stem == name or stem.startswith(name + "_")]
        if name.endswith((".yaml", ".yml")) and Path(name).is_file():
            matches = [Path(name).resolve()]
        if not matches:
            raise ValueError(f"no experiment named {name!r}; choose from {list(configs)} or give a YAML file")
        picked += [p for p in matches if p not in picked]
    return picked


def run_one(config_path: str, out_dir: str, scale: float, seed: int, resume: bool, episodes: int | None = None,
            start_from: str | None = None) -> dict:
    """Trains one (config, seed); returns its summary plus seed, config (file stem) and run_dir.

    ``episodes`` replaces the config's total. ``start_from``: a finished run of the same config
    and seed that ``out_dir``, when it holds no run yet, starts as a copy of (``continue_run``),
    so the run goes on from there and the original folder stays as it was.
    """
    import dataclasses

    from swarm_clean.learn.config import TrainConfig
    from swarm_clean.learn.train import train
    from swarm_clean.runs.folder import RunDir

    config = TrainConfig.from_yaml(config_path)
    if scale != 1.0:
        config = config.scaled(scale)
    config = dataclasses.replace(config, seed=seed)
    if episodes is not None:
        config = dataclasses.replace(config, episodes=episodes)
    if start_from is not None and not RunDir(out_dir).holds_run():
        continue_run(Path(start_from), Path(out_dir))
        resume = True
    # A folder that stopped before its first checkpoint holds a config and metrics but nothing to
    # load: resuming it starts again from episode 1 (and rewrites its metrics); a new folder starts.
    resume = resume and RunDir(out_dir).holds_run()
    summary = train(config, out_dir, resume=resume, progress=False)
    summary.update(seed=seed, config=Path(config_path).stem)
    return summary


def continue_run(source: Path, dest: Path) -> None:
    """Makes ``dest`` a copy of the finished run ``source`` to train on from: its config, metrics,
    summary and final checkpoint (not its evaluation, plots or TensorBoard files). The copy is
    written beside ``dest`` and renamed into place, so ``dest`` is whole or absent."""
    from swarm_clean.learn.config import TrainConfig
    from swarm_clean.runs.folder import RunDir

    run = RunDir(source)
    if not run.holds_run():
        raise ValueError(f"{source} holds no run to continue; train it first")
    planned = TrainConfig.from_run(run).episodes
    done = len({r["episode"] for r in run.read_metrics()})
    final = run.checkpoint_path(planned)
    if done < planned or not final.is_dir():
        raise ValueError(f"{source} has not finished its {planned} episodes ({done} done); finish it first "
                         "(the same sweep with --resume)")
    partial = dest.with_name(f".{dest.name}.partial")
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)
    for name in ("config.yaml", "metrics.csv", "summary.json"):
        shutil.copy2(source / name, partial / name)
    shutil.copytree(final, partial / "checkpoints" / final.name)
    partial.rename(dest)


def jobs_for(configs: list[Path], out: Path, scale: float, seeds: int) -> list[tuple]:
    """(config path, run folder, scale, seed) for every run of the sweep."""
    import yaml

    jobs = []
    for path in configs:
        base_seed = int((yaml.safe_load(path.read_text()) or {}).get("seed", 0))
        folder = out / (path.stem if scale == 1.0 else f"{path.stem}-scale{scale:g}")
        for k in range(seeds):
            jobs.append((str(path), str(folder / f"seed_{base_seed + k}"), scale, base_seed + k))
    return jobs


_STOP = None  # in a worker: the sweep's stop event (set on Ctrl-C / SIGTERM of the sweep)


def _init_worker(stop) -> None:
    global _STOP
    _STOP = stop


def _run_job(job: tuple, resume: bool) -> dict:
    """``run_one`` of a job: (config path, run folder, scale, seed[, episodes, start_from])."""
    return run_one(*job[:4], resume, *job[4:])


def _run_unless_stopped(job: tuple, resume: bool):
    """``run_one`` in a worker, unless the sweep was stopped before this job began."""
    if _STOP is not None and _STOP.is_set():
        raise KeyboardInterrupt("the sweep was stopped before this run began")
    return _run_job(job, resume)


def run_local(jobs: list[tuple], n_jobs: int, resume: bool):
    """Yields summaries as runs finish, ``n_jobs`` processes at a time.

    Ctrl-C or SIGTERM of the sweep stops it cleanly: the runs in flight save the checkpoint of
    their last finished episode, or keep their newest one when stopped inside an update (``swarm_clean.learn.train``), no further run starts, and the sweep exits 130.
    """
    context = multiprocessing.get_context("spawn")
    stop = context.Event()
    pool = concurrent.futures.ProcessPoolExecutor(max_workers=n_jobs, mp_context=context,
                                                  initializer=_init_worker, initargs=(stop,))
    futures = {pool.submit(_run_unless_stopped, job, resume): job for job in jobs}
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        for future in concurrent.futures.as_completed(futures):
            yield futures[future], future
    except KeyboardInterrupt:
        stop.set()
        for process in list(pool._processes.values()):  # the runs in flight: save and stop
            if process.is_alive():
                process.terminate()  # SIGTERM: train saves its last finished episode
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)
    pool.shutdown(wait=True)


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def run_ray(jobs: list[tuple], address: str | None, n_jobs: int, resume: bool):
    """Yields summaries as runs finish, each run a Ray task of one CPU."""
    try:
        import ray
    except ImportError:
        raise SystemExit("--ray needs Ray: pip install '.[ray]' (or pip install 'ray[default]')") from None
    if address:
        ray.init(address=address)
    else:
        ray.init(num_cpus=n_jobs, include_dashboard=False)
    remote = ray.remote(num_cpus=1)(_run_job)
    pending = {remote.remote(job, resume): job for job in jobs}
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        job = pending.pop(done[0])
        future = concurrent.futures.Future()
        try:
            future.set_result(ray.get(done[0]))
        except Exception as error:  # a failed task is reported, the sweep goes on
            future.set_exception(error)
        yield job, future


# The full-scale suite (issue 15): all nine runs, and runs 1, 6 and 7 with 3 seeds each.
FULL_SUITE = (("run1", 3), ("run2", 1), ("run3", 1), ("run4", 1), ("run5", 1), ("run6", 3), ("run7", 3),
              ("run8", 1), ("run9", 1))
FULL_OUT = HERE / "results" / "full"


def full_jobs(out: Path, n_jobs: int = 1) -> list[tuple]:
    """The jobs of the full suite, the smallest budget (episodes x steps x robots) first: the suite
    spans several sessions, and finished runs report something after each. With more than one
    process the largest run goes first, so the longest job (run 8, hours of one core by itself)
    holds one process from the start while the others work through the rest."""
    import yaml

    def budget(job: tuple) -> int:
        values = yaml.safe_load(Path(job[0]).read_text()) or {}
        return int(values.get("episodes", 300)) * int(values.get("steps", 1000)) * int(values.get("robots", 1))

    jobs = []
    for name, seeds in FULL_SUITE:
        jobs += jobs_for(select([name]), out, 1.0, seeds)
    jobs = sorted(jobs, key=budget)
    return jobs[-1:] + jobs[:-1] if n_jobs > 1 else jobs


# The learners' communication comparison (issue 12) at budgets where the curves flatten, 3 seeds
# each: 6 robots at run 7's full budget (run 7 itself, in FULL_OUT, is the no-communication
# condition) and 2 robots at 250 of run 6's 600 episodes (run 6's curve flattens near episode
# 175). The 6-robot marks runs (2 x 128 critic) go first: they test the one lead of the reduced-scale runs.
COMM_SUITE = ("marks_ppo_6robots_visited.yaml", "comm_full/2robots_none.yaml", "comm_full/2robots_rt_aloha.yaml",
              "comm_full/2robots_marks_visited.yaml", "comm_full/2robots_marks_visited_critic256.yaml",
              "comm_ppo_6robots_rt_aloha.yaml", "marks_ppo_6robots_visited_critic256.yaml")
COMM_SEEDS = 3
COMM_OUT = HERE / "results" / "comm_full"


def comm_jobs(out: Path) -> list[tuple]:
    """The jobs of the communication comparison, in COMM_SUITE's order."""
    return jobs_for([HERE / name for name in COMM_SUITE], out, 1.0, COMM_SEEDS)


# The 2-robot comparison's second stage: run 6's 600 episodes, where the time to clean flattens
# (run 6 reaches 90 % of the dirt by step 159 +- 31 at 600 against 383 +- 130 at 250, while its
# tiles flatten early). Each run continues its finished 250-episode folder in COMM_OUT from a copy
# (the first stage stays as it was, and thanks to the prefix property costs only 350 episodes);
# run 6's three seeds in FULL_OUT are the no-communication condition.
COMM_LONG_SUITE = ("comm_full/2robots_rt_aloha.yaml", "comm_full/2robots_marks_visited.yaml",
                   "comm_full/2robots_marks_visited_critic256.yaml")
COMM_LONG_EPISODES = 600
COMM_LONG_OUT = HERE / "results" / "comm_full_600"


def comm_long_jobs(out: Path, first: Path = COMM_OUT) -> list[tuple]:
    """The second stage's jobs: each 2-robot condition's seeds to COMM_LONG_EPISODES, from ``first``'s folders."""
    return [(*job, COMM_LONG_EPISODES, str(first / Path(job[1]).relative_to(out)))
            for job in jobs_for([HERE / name for name in COMM_LONG_SUITE], out, 1.0, COMM_SEEDS)]


def prune(out: Path) -> list[Path]:
    """Removes every checkpoint but the newest of each run folder below ``out``; returns what it removed.

    A folder's newest checkpoint is all ``--resume`` needs, so a pruned tree is small enough to
    commit and continue from a fresh clone.
    """
    from swarm_clean.runs.folder import RunDir

    removed = []
    for config in sorted(out.rglob("config.yaml")):
        run = RunDir(config.parent)
        for old in run.checkpoints()[:-1]:
            shutil.rmtree(old)
            removed.append(old)
    return removed


EVAL_SEED = 5000  # evaluation seeds 5000..5009: never an episode seed of training (those are hashed)
EVAL_EPISODES = 10
EVAL_POLICIES = ("random", "grassfire", "boustrophedon")


def report(out: Path, evaluate: bool) -> list[dict]:
    """One entry per run folder below ``out``, finished or not, from its metrics.csv.

    Each holds the run's summary (last 10 % of its episodes), the first 10 %'s team reward and
    tiles for comparison, the episodes planned, and -- for finished runs with ``evaluate``, or
    evaluated before -- the trained team against random, grassfire and boustrophedon on 10 unseen
    seeds (written once to the run's ``evaluation.json`` and reused after).
    """
    from swarm_clean.learn.config import TrainConfig
    from swarm_clean.runs.folder import RunDir
    from swarm_clean.runs.report import summarize

    entries = []
    for config_path in sorted(out.rglob("config.yaml")):
        run = RunDir(config_path.parent)
        config = TrainConfig.from_yaml(config_path)
        rows = run.read_metrics()
        if not rows:
            continue
        wall = max(r["wall_time"] for r in rows)
        summary = summarize(rows, config.robots, wall_time=wall)
        episodes = sorted({r["episode"] for r in rows})
        first = set(episodes[:max(1, len(episodes) // 10)])
        summary["first"] = {
            "team_reward": float(np.mean([sum(r["total_reward"] for r in rows if r["episode"] == e) for e in first])),
            "team_tiles": float(np.mean([sum(r["tiles_cleaned"] for r in rows if r["episode"] == e) for e in first]))}
        summary.update(config=config.name, seed=config.seed, planned=config.episodes,
                       run_dir=str(run.path.relative_to(out)))
        finished = len(episodes) >= config.episodes
        summary["finished"] = finished
        evaluation = (_evaluation(run.path) if evaluate else _cached_evaluation(run.path)) if finished else None
        if evaluation is not None:
            summary["evaluation"] = evaluation
        entries.append(summary)
    return entries


def _evaluation(run_dir: Path) -> dict:
    """The team's and the baselines' team metrics on 10 unseen seeds, cached in the run's evaluation.json.

    The baselines do not train, so a sibling seed's folder evaluated on the same settings (arena,
    robots, steps, radio, marks) already holds their figures: they are copied from it, not rerun.
    """
    stored = _cached_evaluation(run_dir)
    if stored is not None:
        return stored
    from swarm_clean.analysis.evaluate import compare, results_json, shared_settings
    from swarm_clean.runs.folder import RunDir

    settings = shared_settings([f"ppo:{run_dir}"])
    baselines = _sibling_baselines(run_dir, settings)
    specs = [f"ppo:{run_dir}", *([] if baselines else EVAL_POLICIES)]
    evaluations = compare(specs, settings=settings, episodes=EVAL_EPISODES, seed=EVAL_SEED)
    audit = results_json(evaluations)  # per-episode values, seeds, checkpoint hash: swarm-clean runs check reads them
    result = {spec.split(":")[0]: entry["team"] for spec, entry in audit.items()}
    result.update(baselines or {})
    evaluated = RunDir(run_dir).latest_checkpoint().name
    (run_dir / "evaluation.json").write_text(json.dumps({**result, "checkpoint": evaluated, "policies": audit},
                                                        indent=2) + "\n")
    return result


def _cached_evaluation(run_dir: Path) -> dict | None:
    """The run's evaluation.json without its ``checkpoint`` and ``policies`` keys, or None when there is none or it
    evaluated another checkpoint than the run's newest (the run went on after it was evaluated)."""
    from swarm_clean.runs.folder import RunDir

    cached = run_dir / "evaluation.json"
    if not cached.is_file():
        return None
    stored = json.loads(cached.read_text())
    evaluated = stored.pop("checkpoint", None)  # older files lack it: taken as the final checkpoint's
    stored.pop("policies", None)  # the full entries, kept for audits
    latest = RunDir(run_dir).latest_checkpoint()
    if evaluated is not None and latest is not None and evaluated != latest.name:
        return None
    return stored


def _sibling_baselines(run_dir: Path, settings) -> dict | None:
    """EVAL_POLICIES' entries from another seed's evaluation.json of the same sweep folder with these settings."""
    from swarm_clean.analysis.evaluate import shared_settings

    for sibling in sorted(run_dir.parent.glob("seed_*/evaluation.json")):
        if sibling.parent == run_dir or shared_settings([f"ppo:{sibling.parent}"]) != settings:
            continue
        stored = json.loads(sibling.read_text())
        if all(policy in stored for policy in EVAL_POLICIES):
            return {policy: stored[policy] for policy in EVAL_POLICIES}
    return None


def report_table(entries: list[dict]) -> str:
    """Markdown: per run, progress, team reward and tiles first vs last 10 %, and the evaluation when done."""
    lines = ["| run | seed | episodes | team reward first → last 10 % | team tiles first → last 10 % | "
             "env steps/s | evaluation, tiles (10 unseen seeds): PPO / random / grassfire / boustrophedon | "
             "steps to 100 % clean (the episode's length if never): PPO / random / grassfire / boustrophedon |",
             "|---|---|---|---|---|---|---|---|"]
    for e in sorted(entries, key=lambda e: (e["config"], e["seed"])):
        evaluation = e.get("evaluation")
        if evaluation:
            cells = " / ".join(f"{evaluation[k]['tiles_cleaned']['mean']:.1f} ± {evaluation[k]['tiles_cleaned']['std']:.1f}"
                               for k in ("ppo", *EVAL_POLICIES))
            cells += " | " + " / ".join(f"{evaluation[k]['steps_to_100']['mean']:.0f}" for k in ("ppo", *EVAL_POLICIES))
        else:
            cells = "(not evaluated: --evaluate) | " if e.get("finished") else "(run not finished) | "
        lines.append(f"| {e['config']} | {e['seed']} | {e['episodes']}/{e['planned']} | "
                     f"{e['first']['team_reward']:.1f} → {e['team']['mean_reward']:.1f} | "
                     f"{e['first']['team_tiles']:.1f} → {e['team']['mean_tiles_cleaned']:.1f} | "
                     f"{e['steps_per_second']} | {cells} |")
    return "\n".join(lines)


def seeds_table(entries: list[dict]) -> str:
    """Markdown: per config with evaluated seeds, the trained team against random on the unseen seeds.

    PPO: mean ± std over the seeds of each seed's mean; random: over its evaluation episodes (the
    same for every seed); the difference judged by ``swarm_clean.analysis.spread`` (n/a with one seed).
    """
    from swarm_clean.analysis import spread

    lines = ["| run | seeds | metric | PPO (over seeds) | random (over episodes) | Δ | 2 × s.e. | "
             "beyond the spread | Welch p |", "|---|---|---|---|---|---|---|---|---|"]
    evaluated = [e for e in entries if e.get("evaluation")]
    for config in sorted({e["config"] for e in evaluated}):
        runs = sorted((e for e in evaluated if e["config"] == config), key=lambda e: e["seed"])
        for metric, digits in (("tiles_cleaned", 1), ("steps_to_90", 0)):
            if not all(metric in e["evaluation"]["ppo"] for e in runs):
                continue
            ppo = spread.summary([e["evaluation"]["ppo"][metric]["mean"] for e in runs])
            stored = runs[0]["evaluation"]["random"][metric]
            random = spread.from_population(stored["mean"], stored["std"], EVAL_EPISODES)
            found = spread.difference(ppo, random)
            ppo_cell = (f"{ppo['mean']:.{digits}f} ± {ppo['std']:.{digits}f}" if ppo["n"] > 1
                        else f"{ppo['mean']:.{digits}f} (one seed)")
            lines.append(f"| {config} | {', '.join(str(e['seed']) for e in runs)} | {metric} | {ppo_cell} | "
                         f"{random['mean']:.{digits}f} ± {random['std']:.{digits}f} | {found['delta']:+.{digits}f} | "
                         f"{found['two_se']:.{digits}f} | {spread.VERDICT[found['beyond_spread']]} | "
                         f"{spread.format_p(found['welch_p'])} |")
    return "\n".join(lines)


def merge_results(out: Path, results: list[dict]) -> list[dict]:
    """``results`` with the entries of OUT/results.json that are of other runs: a sweep of a few
    configs into a folder that holds more keeps the others' rows (a run is its OUT/<name>/seed_<S>)."""
    def run_key(entry: dict) -> tuple[str, ...]:
        return Path(entry["run_dir"]).parts[-2:]

    stored = out / "results.json"
    earlier = json.loads(stored.read_text()) if stored.is_file() else []
    fresh = {run_key(entry) for entry in results}
    return [entry for entry in earlier if run_key(entry) not in fresh] + list(results)


def results_table(results: list[dict]) -> str:
    """A markdown table: per run, the last-10 % mean reward and tiles cleaned of each robot."""
    lines = ["| run | seed | episodes | mean steps/episode | reward per robot (last 10 %) | tiles per robot "
             "(last 10 %) | team tiles | wall time | env steps/s |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(results, key=lambda r: (r["config"], r["seed"])):
        rewards = ", ".join(f"{robot['mean_reward']:.1f}" for robot in r["robots"])
        tiles = ", ".join(f"{robot['mean_tiles_cleaned']:.1f}" for robot in r["robots"])
        steps = r["env_steps"] / max(r["episodes"], 1)
        lines.append(f"| {r['config']} | {r['seed']} | {r['episodes']} | {steps:.0f} | {rewards} | {tiles} | "
                     f"{r['team']['mean_tiles_cleaned']:.1f} | {r['wall_time_s'] / 60:.1f} min | "
                     f"{r['steps_per_second']} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if "--backend" in argv and argv[argv.index("--backend") + 1:][:1] == ["tiles"]:
        # The suite on the batched tile backend, evaluated in both backends: experiments/run_tiles.py.
        import run_tiles

        rest = [a for i, a in enumerate(argv) if a not in ("--full", "--backend") and argv[i - 1:i] != ["--backend"]]
        return run_tiles.main(rest)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="configs to run, by name or prefix (default: all), e.g. run1 run6")
    parser.add_argument("--jobs", type=int, default=1, help="runs at once (processes, or Ray CPUs locally)")
    parser.add_argument("--scale", type=float, default=1.0, help="shrink episodes, steps and update intervals by F")
    parser.add_argument("--seeds", type=int, default=1, help="seeds per config: the config's seed, +1, ...")
    parser.add_argument("--out", default="runs/experiments", help="root folder of the run folders")
    parser.add_argument("--resume", action="store_true", help="continue run folders that have checkpoints")
    parser.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                        help="submit the runs as Ray tasks (a local instance, or the cluster at ADDRESS)")
    parser.add_argument("--full", action="store_true",
                        help=f"the full-scale suite (runs 1, 6, 7 with 3 seeds) into {FULL_OUT.relative_to(HERE.parent)}")
    parser.add_argument("--comm", action="store_true",
                        help="the learners' communication comparison (no radio / rt-ALOHA / marks / critic "
                             f"2x256, 3 seeds) into {COMM_OUT.relative_to(HERE.parent)}")
    parser.add_argument("--comm-long", action="store_true",
                        help=f"its 2-robot runs continued to {COMM_LONG_EPISODES} episodes (copies of the finished "
                             f"{COMM_OUT.name} folders) into {COMM_LONG_OUT.relative_to(HERE.parent)}")
    parser.add_argument("--prune", metavar="DIR", help="keep only the newest checkpoint of every run below DIR, then exit")
    parser.add_argument("--report", metavar="DIR",
                        help="write DIR/report.md and report.json for every run below DIR (done or not), then exit")
    parser.add_argument("--evaluate", action="store_true",
                        help="with --report: evaluate finished runs against the baselines on 10 unseen seeds")
    args = parser.parse_args(argv)
    for flag, folder in (("--report", args.report), ("--prune", args.prune)):
        if folder and not Path(folder).is_dir():
            parser.error(f"{flag} {folder}: no such folder; give a sweep's output folder, e.g. {FULL_OUT}")
    if args.evaluate and not args.report:
        parser.error("--evaluate goes with --report DIR (it evaluates the finished runs of a report); "
                     "to train, leave it out")
    if args.report:
        entries = report(Path(args.report), args.evaluate)
        table = report_table(entries) + "\n\n" + seeds_table(entries)
        (Path(args.report) / "report.md").write_text(table + "\n")
        (Path(args.report) / "report.json").write_text(json.dumps(entries, indent=2) + "\n")
        print(table)
        return 0
    if args.prune:
        removed = prune(Path(args.prune))
        print(f"removed {len(removed)} older checkpoint(s) below {args.prune}", file=sys.stderr)
        return 0
    if args.jobs < 1 or args.seeds < 1 or not args.scale > 0:
        parser.error("--jobs and --seeds must be >= 1 and --scale > 0")
    sweeps = [flag for flag, on in (("--full", args.full), ("--comm", args.comm), ("--comm-long", args.comm_long))
              if on]
    if len(sweeps) > 1:
        parser.error(f"{' and '.join(sweeps)} are separate sweeps; run one at a time (or each in its own process)")
    if sweeps:
        flag = sweeps[0]
        if args.names or args.scale != 1.0 or args.seeds != 1:
            parser.error(f"{flag} runs a fixed full-scale sweep; leave out names, --scale and --seeds")
        default, plan = {"--full": (FULL_OUT, lambda out: full_jobs(out, args.jobs)), "--comm": (COMM_OUT, comm_jobs),
                         "--comm-long": (COMM_LONG_OUT, comm_long_jobs)}[flag]
        out = default if args.out == parser.get_default("out") else Path(args.out)
        jobs = plan(out)
    else:
        try:
            configs = select(args.names)
        except ValueError as error:
            parser.error(str(error))
        out = Path(args.out)
        jobs = jobs_for(configs, out, args.scale, args.seeds)
    print(f"{len(jobs)} run(s) into {out}, {'Ray' if args.ray is not None else f'{args.jobs} process(es)'}",
          file=sys.stderr)
    start = time.perf_counter()
    runs = (run_ray(jobs, args.ray or None, args.jobs, args.resume) if args.ray is not None
            else run_local(jobs, args.jobs, args.resume))
    results, failed = [], 0
    try:
        for job, future in runs:
            try:
                summary = future.result()
            except Exception as error:  # report and go on: one bad run should not lose the others
                failed += 1
                print(f"FAILED {job[1]}: {type(error).__name__}: {error}", file=sys.stderr)
                continue
            results.append(summary)
            print(f"done {job[1]}: {summary['episodes']} episodes in {summary['wall_time_s'] / 60:.1f} min, "
                  f"team tiles {summary['team']['mean_tiles_cleaned']:.1f}", file=sys.stderr)
    except KeyboardInterrupt:
        print("stopped: the runs in flight saved their last finished episode; continue them with --resume",
              file=sys.stderr)
        return 130
    out.mkdir(parents=True, exist_ok=True)
    merged = merge_results(out, results)
    (out / "results.md").write_text(results_table(merged) + "\n")
    (out / "results.json").write_text(json.dumps(merged, indent=2) + "\n")
    print(results_table(results))
    print(f"{len(results)} run(s) done, {failed} failed, in {(time.perf_counter() - start) / 60:.1f} min",
          file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
