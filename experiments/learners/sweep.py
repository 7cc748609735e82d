"""Tune a learner config on tiles with Optuna: a few hyper-parameters, validation seeds apart from the evaluation's.

    python experiments/learners/sweep.py experiments/learners/compass_shared_2robots.yaml --trials 14 --jobs 2
    python experiments/learners/sweep.py CONFIG --trials 2 --episodes 64 --arenas 8 --validation 4   # a smoke run
    python experiments/learners/sweep.py CONFIG --report                          # the table of what is done

Each trial trains the config (``backend: tiles``) with the hyper-parameters Optuna's TPE sampler
(seeded) proposes, on its own training seed (``--seed-base`` + the trial's number), for
``--episodes`` episodes; then the team drives ``--validation`` episodes on tiles on the validation
seeds 7000, 7001, ... -- never the training seeds (``TrainConfig.episode_seed``: hashed from the run's
seed) and never the evaluation seeds 5000..5009 that the learners' reports use. The objective, to
minimise, is the team's mean steps to 90 % of the dirt (``max_steps`` in an episode that never gets
there), sampled actions as in every evaluation. Trials run ``--jobs`` at a time in worker processes
(Optuna's ask-and-tell), each with one torch thread; with more than one job the order in which
results come back depends on timing, so the sampler's later proposals can differ between two runs.

The search space (``SPACE``): learning rate, entropy coefficient, discount, PPO epochs, the update
interval (env steps) and the per-step reward. Written to ``experiments/results/learners/<name>/``:
``sweep.json`` (every trial: its parameters, value, validation episodes, training time) and
``best.yaml`` (the base config with the best trial's parameters, seed unset), and ``sweep.md``.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import json
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE.parent / "results" / "learners"
VALIDATION_SEED = 7000

SPACE = {
    "learning_rate": ("log", 1e-4, 2e-3),
    "ent_coef": ("log", 1e-4, 3e-2),
    "gamma": ("choice", [0.95, 0.98, 0.99, 0.995]),
    "n_epochs": ("choice", [2, 4, 8]),
    "update_every": ("choice", [64, 128, 256]),
    "step_reward": ("choice", [-0.1, -0.3, -1.0]),
}


def enqueue_error(params: dict, space: dict) -> str | None:
    """Why an ``--enqueue`` point does not fit ``space`` (name: ("choice", values) or (kind, low, high)); None if it does."""
    if set(params) != set(space):
        return f"--enqueue needs exactly the parameters {list(space)}, got {sorted(params)}"
    for name, (kind, *bounds) in space.items():
        value = params[name]
        if kind == "choice" and value not in bounds[0]:
            return f"--enqueue {name}={value!r} lies outside the search space (one of {bounds[0]})"
        if kind != "choice" and not bounds[0] <= value <= bounds[1]:
            return f"--enqueue {name}={value!r} lies outside the search space (between {bounds[0]:g} and {bounds[1]:g})"
    return None


def check_sweep(parser, enqueue: list[dict], space: dict) -> None:
    """Ends the command in one line (``parser.error``) without Optuna, or for an ``--enqueue`` point off ``space``."""
    try:
        import optuna  # noqa: F401
    except ImportError:
        parser.error("the sweep needs Optuna: pip install '.[tune]' (or pip install optuna)")
    for params in enqueue:
        problem = enqueue_error(params, space)
        if problem:
            parser.error(problem)


def suggest(trial) -> dict:
    """The trial's parameters from ``SPACE``."""
    params = {}
    for name, (kind, *args) in SPACE.items():
        params[name] = (trial.suggest_float(name, *args, log=True) if kind == "log"
                        else trial.suggest_categorical(name, args[0]))
    return params


def applied(values: dict, params: dict) -> dict:
    """Plain config ``values`` (a YAML file's or ``TrainConfig.to_dict()``'s) with ``params`` set in them."""
    ppo = {**(values.get("ppo") or {}), "learning_rate": float(params["learning_rate"]),
           "ent_coef": float(params["ent_coef"]), "gamma": float(params["gamma"]), "n_epochs": int(params["n_epochs"])}
    reward = {**(values.get("reward") or {}), "step": float(params["step_reward"])}
    return {**values, "ppo": ppo, "reward": reward, "update": f"every:{params['update_every']}"}


def configured(base, params: dict, seed: int, episodes: int | None, arenas: int | None):
    """The base TrainConfig with ``params`` applied (and the trial's seed, episodes and arenas)."""
    from swarm_clean.learn.config import TrainConfig

    config = TrainConfig.from_dict(applied(base.to_dict(), params))
    changes = dict(seed=seed, torch_threads=1, checkpoint_every=10 ** 9)
    if episodes:
        changes["episodes"] = episodes
    if arenas:
        changes["n_envs"] = arenas
    return dataclasses.replace(config, **changes)


def run_trial(config_path: str, params: dict, seed: int, episodes: int | None, arenas: int | None,
              validation: int) -> dict:
    """Trains one trial's config in a temporary folder and scores it on the validation seeds."""
    from swarm_clean.analysis.evaluate import evaluate
    from swarm_clean.learn.config import TrainConfig
    from swarm_clean.learn.train import train

    config = configured(TrainConfig.from_yaml(config_path), params, seed, episodes, arenas)
    with tempfile.TemporaryDirectory() as folder:
        run = str(Path(folder) / "run")
        summary = train(config, run, progress=False)
        result = evaluate(f"ppo:{run}", episodes=validation, seed=VALIDATION_SEED,
                          settings=dataclasses.replace(config.env_settings(), backend="tiles")).summary()
    team = result["team"]
    return {"params": params, "seed": seed, "value": team["steps_to_90"]["mean"],
            "steps_to_90": team["steps_to_90"], "steps_to_100": team["steps_to_100"],
            "reached_100": team["reached_100"], "collisions": team["collisions"],
            "episodes": [{"seed": e["seed"], "steps_to_90": e["team"]["steps_to_90"],
                          "steps_to_100": e["team"]["steps_to_100"]} for e in result["episodes"]],
            "train_wall_s": summary["wall_time_s"], "train_env_steps": summary.get("env_steps")}


def sweep(config_path: Path, trials: int, jobs: int, episodes: int | None, arenas: int | None, validation: int,
          seed_base: int, sampler_seed: int, enqueue: list[dict], out: Path) -> dict:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="minimize", sampler=optuna.samplers.TPESampler(seed=sampler_seed))
    for params in enqueue:  # points to try first (e.g. another sweep's best), then TPE's proposals
        study.enqueue_trial(params)
    done, start = [], time.perf_counter()
    plan = dict(config=_shown(config_path), space={k: list(v) for k, v in SPACE.items()}, episodes=episodes,
                arenas=arenas, validation_seeds=[VALIDATION_SEED, VALIDATION_SEED + validation - 1],
                objective="team steps to 90 % of the dirt, mean over the validation episodes (tiles), minimised",
                sampler=f"TPESampler(seed={sampler_seed})", enqueued=enqueue, jobs=jobs)
    out.mkdir(parents=True, exist_ok=True)
    with concurrent.futures.ProcessPoolExecutor(jobs) as pool:
        pending = {}
        asked = 0
        while asked < trials or pending:
            while asked < trials and len(pending) < jobs:
                trial = study.ask()
                params = suggest(trial)
                future = pool.submit(run_trial, str(config_path), params, seed_base + trial.number, episodes, arenas,
                                     validation)
                pending[future] = trial
                asked += 1
            finished, _ = concurrent.futures.wait(pending, return_when=concurrent.futures.FIRST_COMPLETED)
            for future in finished:
                trial = pending.pop(future)
                result = future.result()
                study.tell(trial, result["value"])
                done.append({"trial": trial.number, **result})
                best = min(done, key=lambda t: t["value"])
                partial = {**plan, "wall_s": time.perf_counter() - start, "best_trial": best["trial"],
                           "best": best["params"], "finished": asked >= trials and not pending,
                           "trials": sorted(done, key=lambda t: t["trial"])}
                (out / "sweep.json").write_text(json.dumps(partial, indent=2) + "\n")  # kept after each trial
                print(f"trial {trial.number}: steps to 90 % {result['value']:.1f} "
                      f"(100 % in {result['reached_100']:.0%}) with {result['params']} "
                      f"[{(time.perf_counter() - start) / 60:.1f} min]", file=sys.stderr, flush=True)
    return json.loads((out / "sweep.json").read_text())


def _shown(path: Path) -> str:
    root = HERE.parent.parent
    return str(path.resolve().relative_to(root)) if path.resolve().is_relative_to(root) else str(path)


def report(result: dict) -> str:
    names = list(SPACE)
    lines = [f"Sweep of `{result['config']}`: {len(result['trials'])} trials"
             f"{'' if result.get('finished', True) else ' (stopped before the end)'}, objective: {result['objective']}; "
             f"validation seeds {result['validation_seeds'][0]}..{result['validation_seeds'][1]}; "
             f"{result['wall_s'] / 60:.0f} min on {result['jobs']} process(es).", "",
             "| trial | " + " | ".join(names) + " | steps to 90 % | steps to 100 % | reached 100 % | train s |",
             "|---" * (len(names) + 5) + "|"]
    for t in sorted(result["trials"], key=lambda t: t["value"]):
        p = t["params"]
        cells = [f"{p[n]:.2g}" if isinstance(p[n], float) and SPACE[n][0] == "log" else str(p[n]) for n in names]
        mark = " (best)" if t["trial"] == result["best_trial"] else ""
        lines.append(f"| {t['trial']}{mark} | " + " | ".join(cells) +
                     f" | {t['steps_to_90']['mean']:.1f} ± {t['steps_to_90']['std']:.1f} | "
                     f"{t['steps_to_100']['mean']:.1f} ± {t['steps_to_100']['std']:.1f} | {t['reached_100']:.0%} | "
                     f"{t['train_wall_s']:.0f} |")
    return "\n".join(lines) + "\n"


def best_yaml(config_path: Path, params: dict) -> str:
    import yaml

    values = applied(yaml.safe_load(config_path.read_text()), params)
    values["name"] = f"{values['name']}_tuned"
    values["description"] = f"{values.get('description', '')}; hyper-parameters from sweep.py's best trial"
    return (f"# {config_path.name} with the best trial of experiments/learners/sweep.py "
            f"(experiments/results/learners/{config_path.stem}/sweep.md)\n" + yaml.safe_dump(values, sort_keys=False))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config", type=Path, help="the learner's YAML TrainConfig (backend: tiles)")
    parser.add_argument("--trials", type=int, default=14)
    parser.add_argument("--jobs", type=int, default=2, help="trials at once (processes)")
    parser.add_argument("--episodes", type=int, help="training episodes per trial (default: the config's)")
    parser.add_argument("--arenas", type=int, help="arenas per round (default: the config's n_envs)")
    parser.add_argument("--validation", type=int, default=20, help="validation episodes per trial (default 20)")
    parser.add_argument("--seed-base", type=int, default=1000, help="trial k trains with seed SEED_BASE + k")
    parser.add_argument("--sampler-seed", type=int, default=0)
    parser.add_argument("--enqueue", type=json.loads, action="append", default=[], metavar="JSON",
                        help="parameters to try first, e.g. another sweep's best (a JSON object of SPACE's names)")
    parser.add_argument("--out", type=Path, help="folder for the results (default experiments/results/learners/<name>)")
    parser.add_argument("--report", action="store_true", help="only print the table of the stored sweep")
    args = parser.parse_args(argv)
    if not args.config.is_file():
        parser.error(f"no config file {args.config}")
    for flag in ("trials", "jobs", "validation"):
        if getattr(args, flag) < 1:
            parser.error(f"--{flag} must be at least 1")
    out = args.out or RESULTS / args.config.stem
    if args.report:
        if not (out / "sweep.json").is_file():
            parser.error(f"no sweep in {out}: run the sweep first")
        print(report(json.loads((out / "sweep.json").read_text())), end="")
        return 0
    check_sweep(parser, args.enqueue, SPACE)
    result = sweep(args.config, args.trials, args.jobs, args.episodes, args.arenas, args.validation, args.seed_base,
                   args.sampler_seed, args.enqueue, out)
    (out / "sweep.md").write_text(report(result))
    (out / "best.yaml").write_text(best_yaml(args.config, result["best"]))
    print(report(result), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
