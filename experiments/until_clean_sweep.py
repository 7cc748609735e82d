"""Runs 5 and 8 with a working learner: an Optuna sweep of reward weights and exploration on tiles.

    python experiments/until_clean_sweep.py experiments/run5_1robot_until_clean.yaml --trials 12 \\
        --enqueue '{"out_of_bounds": -5, ...}'                      # the sweep (resumes a stopped one)
    python experiments/until_clean_sweep.py CONFIG --trials 2 --steps 50 --episodes 2 --validation 2 --out DIR
    python experiments/until_clean_sweep.py CONFIG --report         # experiments/reports/runs5_8_working_learner.md

Runs 5 and 8 (experiments/reports/runs5_8_until_clean.md) end an episode when the floor is clean or
at 50 000 steps. With the reference reward the robots learn to keep off the outer wall and leave
the dirt next to it; without the wall penalty every episode ends clean but pi drives FORWARD in
every state and leaves all turning to epsilon. This sweep keeps the reference learner (independent
PPO, 2 x 128 MLP, the local observation, the config's update schedule) and changes only the
reward weights and the exploration (``SPACE``):

- ``out_of_bounds``, ``collision``: the wall and contact penalties (reference -5, -2);
- ``finish``: the team bonus when the last dirty tile goes (reference 0);
- ``epsilon_start``: the epsilon mixture's start (0: no mixture, ``epsilon: null``);
- ``epsilon_half_life``: episodes for epsilon to halve, as a share of the run's episodes, so the
  schedule means the same in a shortened sweep trial and the full run (the reference's 0.995 per
  episode is a half-life of 138 episodes: 1.38 of run 5's 100); ``epsilon_end``: its floor;
- ``ent_coef``: PPO's entropy bonus (reference 0.01).

Each trial trains the config on tiles (``backend: tiles``) on its own training seed
(``--seed-base`` + the trial's number), for ``--episodes`` episodes of at most ``--steps`` steps
(a sweep's cap to bound a trial's cost; the final runs use the config's 50 000), then plays
``--validation`` episodes on tiles on the validation seeds 7000, 7001, ... (never a training
episode's seed, which is hashed from the run's seed, and never the evaluation seeds 5000..5009),
sampled actions from the trained mixture, at most ``--steps`` steps each. At every robot-step it
also reads pi with epsilon taken out, as ``experiments/policy_shape.py`` does. The objective, to
minimise, is

    value = mean steps to a clean floor / cap  +  max(0, 1 - greedy_turn / 0.15)

the first term in [0, 1] (an episode that never finishes counts the cap), the second the shortfall
of the share of states where pi's likeliest action is a turn below 15 % (the robots trained on
1000-step episodes turn greedily in 18-24 % of their states): a FORWARD-only pi scores 1 on it, as
bad as never finishing. Only a setting that finishes the floor *and* steers by pi scores below 1.

Trials run one after the other in this process (``--jobs 1``, the default) or ``--jobs`` at a time
in worker processes (Optuna's ask-and-tell, TPE seeded; the order results come back in then
depends on timing). Written to
``--out`` (default experiments/results/until_clean_sweep/<config stem>): ``sweep.json`` after every
trial, ``sweep.md`` and ``best.yaml`` (the config with the best trial's setting, ``backend:
tiles``). Run again with the same flags, the sweep resumes: finished trials are told to a new
study and only the missing ones run (TPE's later proposals then differ from an unbroken sweep's);
a finished sweep runs nothing. ``--report`` writes the study's report from the sweeps and the final
runs (experiments/learners/run.py's folders plus policy_shape.py's readings in the physics).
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

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # policy_shape, learners.sweep

from learners.sweep import _shown, check_sweep

RESULTS = HERE / "results" / "until_clean_sweep"
REPORT = HERE / "reports" / "runs5_8_working_learner.md"
VALIDATION_SEED = 7000
GREEDY_TURN_GOAL = 0.15  # share of states where pi's likeliest action is a turn, below which pi is penalised

SPACE = {
    "out_of_bounds": ("float", -5.0, 0.0),
    "collision": ("float", -2.0, 0.0),
    "finish": ("choice", [0.0, 50.0]),
    "epsilon_start": ("choice", [0.0, 0.3, 0.6, 0.9]),
    "epsilon_half_life": ("log", 0.05, 1.5),
    "epsilon_end": ("choice", [0.0, 0.05]),
    "ent_coef": ("log", 1e-3, 5e-2),
}
REFERENCE_POINT = {"out_of_bounds": -5.0, "collision": -2.0, "finish": 0.0, "epsilon_start": 0.9,
                   "epsilon_half_life": 1.38, "epsilon_end": 0.05, "ent_coef": 0.01}


def distributions() -> dict:
    """SPACE as Optuna distributions (to suggest, and to tell a resumed study its finished trials)."""
    import optuna

    made = {}
    for name, (kind, *args) in SPACE.items():
        made[name] = (optuna.distributions.CategoricalDistribution(args[0]) if kind == "choice" else
                      optuna.distributions.FloatDistribution(args[0], args[1], log=kind == "log"))
    return made


def suggest(trial) -> dict:
    """The trial's parameters from ``SPACE``."""
    params = {}
    for name, (kind, *args) in SPACE.items():
        params[name] = (trial.suggest_categorical(name, args[0]) if kind == "choice" else
                        trial.suggest_float(name, args[0], args[1], log=kind == "log"))
    return params


def epsilon_schedule(params: dict, episodes: int) -> dict | None:
    """The EpsilonSchedule mapping of ``params`` for a run of ``episodes`` episodes (None: no mixture)."""
    start = float(params["epsilon_start"])
    if start == 0.0:
        return None
    decay = 0.5 ** (1.0 / (float(params["epsilon_half_life"]) * episodes))
    return {"start": start, "end": min(float(params["epsilon_end"]), start), "decay": decay}


def applied(values: dict, params: dict, episodes: int) -> dict:
    """Plain config ``values`` with ``params`` set in them, epsilon's decay for ``episodes`` episodes."""
    reward = {**(values.get("reward") or {}), "out_of_bounds": float(params["out_of_bounds"]),
              "collision": float(params["collision"]), "finish": float(params["finish"])}
    ppo = {**(values.get("ppo") or {}), "ent_coef": float(params["ent_coef"])}
    return {**values, "reward": reward, "ppo": ppo, "epsilon": epsilon_schedule(params, episodes), "backend": "tiles"}


def configured(config_path: str, params: dict, seed: int, steps: int | None, episodes: int | None):
    """The config at ``config_path`` with ``params``, on tiles, with the trial's seed, cap and episodes."""
    import yaml

    from swarm_clean.learn.config import TrainConfig

    values = yaml.safe_load(Path(config_path).read_text())
    values = {**values, "seed": seed, "torch_threads": 1, "checkpoint_every": 10 ** 9,
              **({"steps": steps} if steps else {}), **({"episodes": episodes} if episodes else {})}
    return TrainConfig.from_dict(applied(values, params, int(values.get("episodes", 300))))


def validate(run: str, config, episodes: int) -> dict:
    """The trained team on tiles on the validation seeds: per-episode metrics and pi's shape (policy_shape's)."""
    from policy_shape import _Reading

    from swarm_clean.analysis import evaluate
    from swarm_clean.sim.motion import FORWARD

    settings = dataclasses.replace(config.env_settings(), backend="tiles")
    settings, team = evaluate.load_fitted_team(f"ppo:{run}", settings)
    read: list[np.ndarray] = []
    reading = [_Reading(policy, read) for policy in team]
    played = []
    for k in range(episodes):
        env = settings.make_env(seed=VALIDATION_SEED + k)
        result = evaluate.run_episode(env, reading, seed=VALIDATION_SEED + k)
        played.append({"seed": VALIDATION_SEED + k, "steps": result.steps, **result.team_metrics()})
        env.close()
    pi = np.array(read)
    entropy = -(pi * np.log(np.clip(pi, 1e-12, 1.0))).sum(axis=1)
    return {"episodes": played, "forward": float(pi[:, FORWARD].mean()), "entropy": float(entropy.mean()),
            "greedy_turn": float((pi.argmax(axis=1) != FORWARD).mean()), "epsilon": float(team[0].epsilon)}


def objective(steps_to_clean: list[float], cap: int, greedy_turn: float) -> float:
    """The sweep's value (module docstring): the capped steps to a clean floor over the cap, plus pi's turn shortfall."""
    return float(np.mean(steps_to_clean)) / cap + max(0.0, 1.0 - greedy_turn / GREEDY_TURN_GOAL)


def training_episodes(run: str, cap: int) -> dict:
    """From the run's metrics.csv: the share of training episodes that ended clean, the last 10's mean steps."""
    import csv

    with open(Path(run) / "metrics.csv") as f:
        steps = {int(row["episode"]): int(row["steps"]) for row in csv.DictReader(f)}
    lengths = [steps[k] for k in sorted(steps)]
    return {"clean_share": float(np.mean([s < cap for s in lengths])), "last10_steps": float(np.mean(lengths[-10:]))}


def run_trial(config_path: str, params: dict, seed: int, steps: int | None, episodes: int | None,
              validation: int) -> dict:
    """Trains one trial's config on tiles in a temporary folder and scores it on the validation seeds."""
    from swarm_clean.learn.train import train

    config = configured(config_path, params, seed, steps, episodes)
    with tempfile.TemporaryDirectory() as folder:
        run = str(Path(folder) / "run")
        summary = train(config, run, progress=False)
        trained = training_episodes(run, config.steps)
        started = time.perf_counter()
        scored = validate(run, config, validation)
    to_clean = [e["steps_to_100"] for e in scored["episodes"]]
    return {"params": params, "seed": seed, "value": objective(to_clean, config.steps, scored["greedy_turn"]),
            "steps_to_100": float(np.mean(to_clean)), "clean": int(sum(e["reached_100"] for e in scored["episodes"])),
            "steps_to_90": float(np.mean([e["steps_to_90"] for e in scored["episodes"]])),
            "greedy_turn": scored["greedy_turn"], "entropy": scored["entropy"], "forward": scored["forward"],
            "final_epsilon": scored["epsilon"], "episodes": scored["episodes"], "training": trained,
            "train_wall_s": summary["wall_time_s"], "validate_wall_s": time.perf_counter() - started}


def _plan(config_path: Path, steps, episodes, validation, seed_base, sampler_seed) -> dict:
    return {"config": _shown(config_path), "space": {k: list(v) for k, v in SPACE.items()}, "steps": steps,
            "episodes": episodes, "validation_seeds": [VALIDATION_SEED, VALIDATION_SEED + validation - 1],
            "seed_base": seed_base, "sampler": f"TPESampler(seed={sampler_seed}, n_startup_trials=5)",
            "objective": f"mean steps to a clean floor / cap + max(0, 1 - greedy_turn / {GREEDY_TURN_GOAL}) "
                         "over the validation episodes (tiles), minimised"}


def stored_sweep(out: Path, plan: dict) -> list[dict]:
    """The finished trials of the sweep in ``out`` (none if there is none); ValueError if it is another sweep's."""
    target = out / "sweep.json"
    if not target.is_file():
        return []
    stored = json.loads(target.read_text())
    differing = [key for key in plan if stored.get(key) != plan[key]]
    if differing:
        raise ValueError(f"{target} holds another sweep (its {', '.join(differing)} differ): "
                         "give another --out or the same flags")
    return stored["trials"]


def sweep(config_path: Path, trials: int, jobs: int, steps: int | None, episodes: int | None, validation: int,
          seed_base: int, sampler_seed: int, enqueue: list[dict], out: Path) -> dict:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    plan = _plan(config_path, steps, episodes, validation, seed_base, sampler_seed)
    done = stored_sweep(out, plan)
    study = optuna.create_study(direction="minimize",
                                sampler=optuna.samplers.TPESampler(seed=sampler_seed, n_startup_trials=5))
    for trial in done:  # a resumed sweep: its finished trials, told again
        study.add_trial(optuna.trial.create_trial(params=trial["params"], distributions=distributions(),
                                                  value=trial["value"]))
    for params in enqueue:  # points to try first, but for those a resumed sweep has tried
        if all(t["params"] != params for t in done):
            study.enqueue_trial(params)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter() - sum(t["train_wall_s"] + t["validate_wall_s"] for t in done) / jobs

    def write(finished: bool) -> dict:
        best = min(done, key=lambda t: t["value"]) if done else None
        result = {**plan, "jobs": jobs, "enqueued": enqueue, "wall_s": time.perf_counter() - start,
                  "finished": finished, "best_trial": best and best["trial"], "best": best and best["params"],
                  "trials": sorted(done, key=lambda t: t["trial"])}
        (out / "sweep.json").write_text(json.dumps(result, indent=2) + "\n")
        return result

    def finish(trial, result: dict) -> None:
        study.tell(trial, result["value"])
        done.append({"trial": trial.number, **result})
        write(False)  # kept after every trial
        print(f"trial {trial.number}: value {result['value']:.3f} (clean {result['clean']}/{validation}, "
              f"{result['steps_to_100']:.0f} steps, greedy turns {result['greedy_turn']:.1%}) "
              f"with {result['params']} [{(time.perf_counter() - start) / 60:.1f} min]", file=sys.stderr, flush=True)

    def trial_of(trial) -> tuple:
        return str(config_path), suggest(trial), seed_base + trial.number, steps, episodes, validation

    asked = len(done)
    if jobs == 1:  # in this process: nothing to start, the imports paid once
        for _ in range(asked, trials):
            trial = study.ask()
            finish(trial, run_trial(*trial_of(trial)))
        return write(True)
    with concurrent.futures.ProcessPoolExecutor(jobs) as pool:
        pending = {}
        while asked < trials or pending:
            while asked < trials and len(pending) < jobs:
                trial = study.ask()
                pending[pool.submit(run_trial, *trial_of(trial))] = trial
                asked += 1
            finished, _ = concurrent.futures.wait(pending, return_when=concurrent.futures.FIRST_COMPLETED)
            for future in finished:
                finish(pending.pop(future), future.result())
    return write(True)


def _cell(name: str, value) -> str:
    return f"{value:.3g}" if isinstance(value, float) and SPACE[name][0] != "choice" else f"{value:g}"


def sweep_table(result: dict) -> str:
    names = list(SPACE)
    cap = result["steps"]
    lines = [f"Sweep of `{result['config']}` on tiles: {len(result['trials'])} trials"
             f"{'' if result.get('finished') else ' (stopped before the end)'}, {result['episodes']} training "
             f"episodes of at most {cap} steps per trial, validation seeds {result['validation_seeds'][0]}.."
             f"{result['validation_seeds'][1]} (at most {cap} steps), {result['sampler']}, "
             f"{result['wall_s'] / 60:.0f} min on {result['jobs']} process(es). Objective: {result['objective']}.", "",
             "| trial | " + " | ".join(names) + " | value | floors clean | steps to clean | greedy turns | "
             "π entropy | ε at the end | training episodes clean | train s |", "|---" * (len(names) + 9) + "|"]
    for t in sorted(result["trials"], key=lambda t: t["value"]):
        mark = " (best)" if t["trial"] == result["best_trial"] else ""
        lines.append(f"| {t['trial']}{mark} | " + " | ".join(_cell(n, t["params"][n]) for n in names) +
                     f" | {t['value']:.3f} | {t['clean']}/{len(t['episodes'])} | {t['steps_to_100']:.0f} | "
                     f"{t['greedy_turn']:.1%} | {t['entropy']:.3f} | {t['final_epsilon']:.2f} | "
                     f"{t['training']['clean_share']:.0%} | {t['train_wall_s']:.0f} |")
    return "\n".join(lines) + "\n"


def best_yaml(config_path: Path, params: dict, name: str, sweep_dir: Path, trial: int) -> str:
    """``config_path`` with a sweep's best ``params`` (epsilon's half-life over its own episodes), on tiles."""
    import yaml

    values = yaml.safe_load(config_path.read_text())
    values = applied(values, params, int(values.get("episodes", 300)))
    values["name"] = name
    values["description"] = f"{values.get('description', '')}; reward and exploration from until_clean_sweep.py"
    shown = ", ".join(f"{k} {_cell(k, v)}" for k, v in params.items())
    return (f"# {config_path.name} with trial {trial}'s setting of experiments/until_clean_sweep.py\n"
            f"# ({_shown(sweep_dir)}/sweep.md: {shown}), trained on tiles\n" + yaml.safe_dump(values, sort_keys=False))


# --- the report ------------------------------------------------------------------------------------
FULL, VARIANTS, LEARNERS = HERE / "results" / "full", HERE / "results" / "variants_full", HERE / "results" / "learners"
STUDIES = {  # run: (the sweep's folder, the final runs' folders by setting, the reference's seeds, the ablation's)
    "run 5": (RESULTS / "run5_1robot_until_clean",
              {"trial 15, the sweep's best": LEARNERS / "run5_working", "trial 11, no ε": LEARNERS / "run5_no_epsilon"},
              [FULL / "run5_1robot_until_clean" / f"seed_{s}" for s in (5, 6)],
              [VARIANTS / "variant_run5_no_wall_penalty" / f"seed_{s}" for s in (5, 6, 7)]),
    "run 8": (RESULTS / "run5_1robot_until_clean",
              {"trial 15, the sweep's best": LEARNERS / "run8_working", "trial 11, no ε": LEARNERS / "run8_no_epsilon"},
              [FULL / "run8_2robots_50k_every1000" / "seed_8"],
              [VARIANTS / "variant_run8_no_wall_penalty" / "seed_8"]),
}
COLUMNS = ("steps_to_100", "clean", "steps_to_90", "collisions", "greedy_turn", "entropy")
HEADERS = ("steps to a clean floor (cap 50 000)", "floors clean of 10", "steps to 90 %", "collisions",
           "π: greedy-turn share", "π: entropy (nats)")


def _reference_seed(folder: Path, shapes: dict) -> dict:
    """A committed reference seed's figures: its evaluation.json's PPO row (means over 10 episodes) and pi's shape."""
    team = json.loads((folder / "evaluation.json").read_text())["ppo"]
    shape = shapes.get(_shown(folder), {})
    return {"steps_to_100": team["steps_to_100"]["mean"], "clean": 10 * team["reached_100"],
            "steps_to_90": team["steps_to_90"]["mean"], "collisions": team["collisions"]["mean"],
            "greedy_turn": shape.get("greedy_turn"), "entropy": shape.get("entropy")}


def _final_seed(folder: Path, shapes: dict) -> dict:
    """A final run's figures: run.py's evaluation.json in the physics (seeds 5000..5009) and pi's shape."""
    episodes = json.loads((folder / "evaluation.json").read_text())["episodes"]
    shape = shapes.get(_shown(folder), {})
    mean = {m: float(np.mean([e["team"][m] for e in episodes])) for m in ("steps_to_100", "steps_to_90", "collisions")}
    return {**mean, "clean": float(sum(e["team"]["reached_100"] for e in episodes)),
            "greedy_turn": shape.get("greedy_turn"), "entropy": shape.get("entropy")}


def _shapes(*files: Path) -> dict:
    """policy_shape.py's readings by run folder, from its --json files."""
    found = {}
    for file in files:
        if file.is_file():
            for row in json.loads(file.read_text()):
                found[_shown(Path(row["run"]))] = row
    return found


def _figures(rows: list[dict], column: str) -> dict | None:
    from swarm_clean.analysis import spread

    values = [r[column] for r in rows if r.get(column) is not None]
    return spread.summary(values) if values else None


def _shown_figure(figure: dict | None, column: str, seeds: int) -> str:
    """mean ± std over seeds; a figure over fewer seeds than its row's says how many."""
    if figure is None:
        return "–"
    digits = 3 if column == "entropy" else (1 if column == "clean" else 0)
    shown = ((lambda v: f"{v:.1%}") if column == "greedy_turn" else (lambda v: f"{v:.{digits}f}"))
    text = shown(figure["mean"]) + (f" ± {shown(figure['std'])}" if figure["n"] > 1 else "")
    return text + (f" ({figure['n']} seed{'s' if figure['n'] > 1 else ''})" if figure["n"] != seeds else "")


def _unjudged(folder: Path) -> list[str]:
    """One line per seed folder of ``folder`` that has training episodes but no evaluation: where its training is."""
    import csv

    import yaml

    lines = []
    for seed in sorted(folder.glob("seed_*"), key=lambda p: int(p.name.split("_")[1])):
        if (seed / "evaluation.json").is_file() or not (seed / "metrics.csv").is_file():
            continue
        config = yaml.safe_load((seed / "config.yaml").read_text())
        steps, tiles = {}, {}
        with open(seed / "metrics.csv") as f:
            for row in csv.DictReader(f):
                episode = int(row["episode"])
                steps[episode] = int(row["steps"])
                tiles[episode] = tiles.get(episode, 0) + int(row["tiles_cleaned"])
        if not steps:
            continue
        last = sorted(steps)[-5:]
        summary = json.loads((seed / "summary.json").read_text()) if (seed / "summary.json").is_file() else {}
        state = "stopped" if summary.get("interrupted") else "still training" if not summary else "trained"
        lines.append(f"{seed.name}: {state} after episode {last[-1]} of {config['episodes']}, not judged; "
                     f"{sum(steps[e] >= config['steps'] for e in last)} of its last {len(last)} training episodes "
                     f"ran to the {config['steps']}-step cap, the team cleaning "
                     f"{min(tiles[e] for e in last)}-{max(tiles[e] for e in last)} of the 32 tiles")
    return lines


def final_table(run: str) -> tuple[str, list[str]]:
    """The final runs' table for ``run`` beside the reference, its ablation and the planners, and the verdicts."""
    from swarm_clean.analysis import spread

    _, finals, reference, ablation = STUDIES[run]
    shapes = _shapes(FULL / "policy_shape.json", *(f / "policy_shape.json" for f in finals.values()))
    groups, notes = {}, []
    for label, final in finals.items():
        seeds = sorted(final.glob("seed_*/evaluation.json"), key=lambda p: int(p.parent.name.split("_")[1]))
        if seeds:
            groups[f"learner, {label} ([{final.name}](../learners/{final.name}.yaml))"] = [
                _final_seed(p.parent, shapes) for p in seeds]
        notes += [f"- {final.name} {line}." for line in _unjudged(final)]
    learners = list(groups)
    groups["reference"] = [_reference_seed(f, shapes) for f in reference]
    groups["without the wall penalty (ablation)"] = [_reference_seed(f, shapes) for f in ablation]
    lines = ["| team | seeds | " + " | ".join(HEADERS) + " |", "|---" * (len(HEADERS) + 2) + "|"]
    figures = {name: {c: _figures(rows, c) for c in COLUMNS} for name, rows in groups.items()}
    for name, rows in groups.items():
        lines.append(f"| {name} | {len(rows)} | " + " | ".join(_shown_figure(figures[name][c], c, len(rows))
                                                              for c in COLUMNS) + " |")
    planners = next((f / "baselines.json" for f in finals.values() if (f / "baselines.json").is_file()), None)
    if planners is not None:
        stored = json.loads(planners.read_text())
        for planner in ("grassfire", "boustrophedon"):
            episodes = stored[planner]["episodes"]
            cells = [f"{np.mean([e['team']['steps_to_100'] for e in episodes]):.0f}",
                     f"{sum(e['team']['reached_100'] for e in episodes):.0f}"]
            cells += [f"{np.mean([e['team'][m] for e in episodes]):.0f}" for m in ("steps_to_90", "collisions")]
            lines.append(f"| {planner} (over the 10 episodes) | – | " + " | ".join(cells) + " | – | – |")
    verdicts = list(notes)
    for learner in learners:
        for other in ("reference", "without the wall penalty (ablation)"):
            parts = []
            for column, header in zip(COLUMNS, HEADERS):
                a, b = figures[learner][column], figures[other][column]
                if a is None or b is None:
                    continue
                found = spread.difference(a, b, yardstick=True)
                delta = (f"{100 * found['delta']:+.1f} points" if column == "greedy_turn" else
                         f"{found['delta']:+.3f}" if column == "entropy" else
                         f"{found['delta']:+.1f}" if column == "clean" else f"{found['delta']:+.0f}")
                p = spread.format_p(found["welch_p"])
                parts.append(f"{header.split(' (')[0]} {delta} (beyond the spread: "
                             f"{spread.VERDICT[found['beyond_spread']]}"
                             + ("" if found["welch_p"] is None else f", p {p}" if p.startswith("<") else f", p = {p}")
                             + ")")
            if parts:
                verdicts.append(f"- {learner.split(' ([')[0].capitalize()} minus {other.split(' (')[0]}: "
                                + "; ".join(parts) + ".")
    return "\n".join(lines), verdicts


HISTORY = (
    "The enqueued points, tried first: `REFERENCE` is run 5's own setting (trial 0), `NO_WALL_PENALTY` the same "
    "with `out_of_bounds` 0 (trial 1, the ablation), `NO_EPSILON` and `LOW_EPSILON` out_of_bounds -1, collision "
    "-1, finish 0, ent_coef 0.01 with `epsilon_start` 0 and 0.3 (half-life 0.25, end 0; trials 9 and 10). How "
    "the sweep ran: a first process (12 trials, the first two points enqueued) was stopped during trial 9 "
    "because TPE had proposed `epsilon_start` 0.9 in every one of trials 2-8 and the space's low-ε half was "
    "untried; the same command with the two low-ε points enqueued resumed it (trials 9-11), and `--trials 16` "
    "extended it (trials 12-15, TPE's). 36 min of wall time in all, one process, the machine's load 5-8 on its "
    "2 cores (two other jobs beside it); the table's 31 min sums the recorded trials. The stopped process's "
    "trial 9 (a TPE proposal) left no row: its number went to `NO_EPSILON`.")
CONCLUSION = (
    "**Taking the ε mixture out and the wall penalty nearly out made the learner both steer and finish.** With "
    "trial 11's setting (no ε, `out_of_bounds` -0.21, `collision` -0.75, `ent_coef` 0.011, the rest the "
    "reference's) every one of run 5's 5 seeds cleaned all 10 unseen floors in the physics, in 672 ± 129 "
    "steps (the ablation without the wall penalty 1266, the reference never within 50 000), and its π turns "
    "greedily in 21 ± 6 % of the states with entropy 0.67 nats (the ablation's π: 0 % and 0.00), with 21 "
    "collisions a floor against the ablation's 297: a π that steers by its sensors, no longer a bump-and-turn "
    "walk. The reading: without ε, nothing but π can turn the robot away from a wall, so π has to learn the "
    "turns, and PPO's own sampling (entropy bonus 0.011) does the exploring that ε did; a near-zero wall "
    "penalty leaves the ring's dirt worth more than the bump. The sweep's best by its own objective (trial "
    "15: ε from 0.9 halving every 9 episodes to 0, `out_of_bounds` -1.48) was fragile: seed 5 of run 5 and "
    "seed 8 of run 8 cleaned every floor, but seeds 6 and 9 fell back into the reference's failure, training "
    "episodes at the 50 000-step cap with 1-4 of the 32 tiles left, and were stopped there; one training "
    "seed per trial could not show that, and that trial had finished only 42 % of its sweep training episodes "
    "(trial 11: 90 %; its π turned greedily in 11 % of the validation states at the sweep's size, below the "
    "objective's 15 %, and in 21 % after the full 100 episodes). Run 8 with the same setting (not swept for 2 robots): 4 of its 5 seeds cleaned all 40 of their unseen floors "
    "in the physics in 462 ± 68 steps (the ablation 742, the reference 44 764 with 3 of 10 floors clean), π "
    "turning greedily in 21 ± 8 % of the states, 60 collisions a floor against the ablation's 465; the fifth, "
    "seed 10, trained well for 48 episodes (720 steps each on average) and then fell into the same long episodes "
    "(28 of its episodes 49-96 at the 50 000-step cap, 1-8 tiles left) and was stopped at episode 96 of 150, not "
    "judged: the setting is not yet safe for every seed with two robots. Still short of the planners: grassfire cleans run 5's floor in 132 steps, "
    "the learner in 5 times as many.")
DEPARTURES = (
    "The paper trains in the physics (Webots) with its Table II rewards and ε-greedy exploration from 0.9 to "
    "0.05 (× 0.995 per episode). Here (1) every run trains on the tile backend, whose tile-level events are "
    "validated against MuJoCo step by step, because a sweep of full until-clean runs in the physics would take "
    "days on this machine; MuJoCo is kept as the judge of the final figures. (2) The wall, contact and finish "
    "rewards, the ε schedule and PPO's entropy bonus are the swept setting, not Table II's: that is the question. "
    "(3) A sweep trial trains 50 episodes of at most 3000 steps and is validated on 8 episodes of at most 3000 "
    "(a trial of the reference setting took 5 minutes at that size, 1-2 minutes for one that finishes); the "
    "final runs train the reference's 100 (run 5) and 150 (run 8) episodes of at most 50 000 steps. ε's "
    "schedule is swept as a half-life in shares of the run so that it means the same in both. (4) Run 8 was not "
    "swept on its own: its final runs take run 5's chosen settings (the sweep's `--best-of`). (5) The setting "
    "of the final runs that this report stands on is the sweep's trial 11, not its best: it was chosen after the "
    "best's seeds 6 and 9 had run to the cap in training (training seeds, never the evaluation seeds), as the "
    "trial that finished most of its sweep training episodes among those that cleaned all 8 validation floors "
    "with a π that turns; that choice is post hoc, and a sweep that meant it would train each trial on several "
    "seeds or score the share of clean training episodes.")


def report() -> str:
    """The study's report (experiments/reports/runs5_8_working_learner.md) from what is stored."""
    sweep_dir = STUDIES["run 5"][0]
    result = json.loads((sweep_dir / "sweep.json").read_text()) if (sweep_dir / "sweep.json").is_file() else None
    text = ["# Runs 5 and 8 with a working learner", "",
            "Issue 28, part 3. Runs 5 and 8 end an episode when the floor is clean or at 50 000 steps; with the",
            "reference reward their robots keep off the outer wall and late episodes run to the cap, without the",
            "wall penalty every episode ends clean but π drives FORWARD in every state "
            "([runs5_8_until_clean.md](runs5_8_until_clean.md)).",
            "This study sweeps the reward weights and the exploration schedule, keeping the reference learner "
            "(independent PPO, 2 × 128 MLP, the local observation, the runs' update schedules), for a learner that "
            "both steers by its sensors and finishes the floor. Written by "
            "`python experiments/until_clean_sweep.py --report`.", "",
            "## The answer", "", CONCLUSION, "", "## Where this departs from the paper", "", DEPARTURES, "",
            "## The sweep", ""]
    if result is None:
        text.append("Not run yet.")
    else:
        text += ["```sh", "python experiments/until_clean_sweep.py experiments/run5_1robot_until_clean.yaml "
                 f"--trials {len(result['trials'])} --episodes {result['episodes']} --steps {result['steps']} "
                 f"--validation {result['validation_seeds'][1] - result['validation_seeds'][0] + 1} \\",
                 "    --enqueue REFERENCE --enqueue NO_WALL_PENALTY --enqueue NO_EPSILON --enqueue LOW_EPSILON",
                 "```", "", HISTORY, "", "The space (`SPACE` in the script): " + "; ".join(
                     f"`{k}` {'one of ' + str(v[1]) if v[0] == 'choice' else f'{v[0]} {v[1]:g}..{v[2]:g}'}"
                     for k, v in SPACE.items()) + ". `epsilon_start` 0 is no ε mixture; `epsilon_half_life` is "
                 "the episodes for ε to halve as a share of the run's episodes (ε = max(end, start × decay^k) with "
                 "decay = 0.5^(1 / (half-life × episodes))). Everything else is the reference config's.", "",
                 sweep_table(result), "",
                 f"Chosen by the objective: trial {result['best_trial']}, " + ", ".join(
                     f"`{k}` {_cell(k, v)}" for k, v in result["best"].items()) + f" ([best.yaml]"
                 f"(../results/until_clean_sweep/{sweep_dir.name}/best.yaml)); "
                 "[run5_working.yaml](../learners/run5_working.yaml) and "
                 "[run8_working.yaml](../learners/run8_working.yaml) are runs 5 and 8 with it (`--best-of`). "
                 "Chosen after its seeds 6 and 9 ran to the cap (see above): trial 11, "
                 "[run5_no_epsilon.yaml](../learners/run5_no_epsilon.yaml) and "
                 "[run8_no_epsilon.yaml](../learners/run8_no_epsilon.yaml) (`--best-of DIR --trial 11 --name "
                 "run5_no_epsilon`)."]
    text += ["", "## The final runs, judged in the physics", "",
             "```sh",
             "python experiments/learners/run.py experiments/learners/run5_working.yaml --seeds 5 "
             "--zero-shot-episodes 0 --jobs 1",
             "python experiments/learners/run.py experiments/learners/run8_working.yaml --seeds 5 "
             "--zero-shot-episodes 0 --jobs 1",
             "python experiments/policy_shape.py experiments/results/learners/run5_working/seed_* --steps 1000 "
             "--episodes 3 --json experiments/results/learners/run5_working/policy_shape.json   # and run8_working",
             "# the same three for run5_no_epsilon.yaml and run8_no_epsilon.yaml",
             "```", "",
             "Each seed trains on tiles (the reference's 100 or 150 episodes of at most 50 000 steps) and is judged "
             "in MuJoCo on the unseen seeds 5000..5009 (sampled actions from the trained mixture, at most 50 000 "
             "steps). π's shape is `policy_shape.py`'s, in the physics: 3 episodes of at most 1000 steps on seeds "
             "5000..5002, as for the committed rows of [results/full/policy_shape.md](../results/full/policy_shape.md). "
             "Mean ± std (ddof 1) over seeds of each seed's mean; the reference rows are the committed "
             "evaluations ([results/full/](../results/full/report.md), [results/variants_full/](../results/variants_full/report.md); "
             "π's shape only where policy_shape.md has the seed). Verdicts: `swarm_clean.analysis.spread` (Welch, "
             "p < 0.05; a one-seed side counts as exact; the ablation's three run-5 seeds played identically, "
             "so their spread is 0). The planners: run.py's baselines.json, on the same seeds in the physics. "
             "Machine: 2 cores, load 2-6 (two other jobs beside these); a run-5 seed trained in 1-3 min on "
             "tiles when it finished its episodes, and each was judged in under a minute.", ""]
    for run in STUDIES:
        table, verdicts = final_table(run)
        text += [f"### {run.capitalize()}", "", table, "", *verdicts, ""]
    text += ["The stopped seeds keep their last checkpoint. To go on with one, delete its `summary.json` (written "
             "with `interrupted: true` when it was stopped; run.py takes any summary for a finished run and would "
             "judge the half-trained team) and rerun its run.py command: `train(resume=...)` continues from the "
             "checkpoint. Run 8's seed 10 of trial 11 alone needs about 25 min more at its recent pace (episodes "
             "at the cap, ~25 s each on tiles) and, if it still fails, up to 10 × 50 000 steps in the physics.", ""]
    return "\n".join(text).rstrip() + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config", type=Path, nargs="?", help="run 5's or run 8's YAML TrainConfig")
    parser.add_argument("--trials", type=int, default=12)
    parser.add_argument("--jobs", type=int, default=1, help="trials at once (processes)")
    parser.add_argument("--steps", type=int, default=3000, help="episode cap during the sweep (default 3000)")
    parser.add_argument("--episodes", type=int, help="training episodes per trial (default: the config's)")
    parser.add_argument("--validation", type=int, default=8, help="validation episodes per trial (default 8)")
    parser.add_argument("--seed-base", type=int, default=1000, help="trial k trains with seed SEED_BASE + k")
    parser.add_argument("--sampler-seed", type=int, default=0)
    parser.add_argument("--enqueue", type=json.loads, action="append", default=[], metavar="JSON",
                        help="parameters to try first (a JSON object of SPACE's names)")
    parser.add_argument("--out", type=Path, help="default experiments/results/until_clean_sweep/<config stem>")
    parser.add_argument("--best-of", type=Path, metavar="SWEEP_DIR",
                        help="only write CONFIG with that sweep's best setting (to --write, else stdout)")
    parser.add_argument("--write", type=Path, help="with --best-of: the file to write")
    parser.add_argument("--trial", type=int, help="with --best-of: this trial's setting instead of the best's")
    parser.add_argument("--name", help="with --best-of: the config's name (default <run>_working)")
    parser.add_argument("--report", action="store_true", help=f"only write {_shown(REPORT)} from what is done")
    args = parser.parse_args(argv)
    if args.report:
        REPORT.write_text(report())
        print(f"wrote {_shown(REPORT)}")
        return 0
    if args.best_of is not None:
        if not (args.best_of / "sweep.json").is_file():
            parser.error(f"no sweep in {args.best_of}: run the sweep first")
        if args.config is None or not args.config.is_file():
            parser.error(f"no config file {args.config}" if args.config else "give the config to apply it to")
        stored = json.loads((args.best_of / "sweep.json").read_text())
        chosen = stored["best_trial"] if args.trial is None else args.trial
        trials = {t["trial"]: t for t in stored["trials"]}
        if chosen not in trials:
            parser.error(f"--trial {chosen}: the sweep in {args.best_of} has trials {sorted(trials)}")
        name = args.name or f"{args.config.stem.split('_')[0]}_working"
        text = best_yaml(args.config, trials[chosen]["params"], name, args.best_of, chosen)
        if args.write:
            args.write.write_text(text)
        else:
            print(text, end="")
        return 0
    if args.config is None or not args.config.is_file():
        parser.error(f"no config file {args.config}" if args.config else "give a config (or --report)")
    for flag in ("trials", "jobs", "steps", "validation"):
        if getattr(args, flag) < 1:
            parser.error(f"--{flag} must be at least 1")
    if args.episodes is not None and args.episodes < 1:
        parser.error("--episodes must be at least 1")
    check_sweep(parser, args.enqueue, SPACE)
    out = args.out or RESULTS / args.config.stem
    try:
        result = sweep(args.config, args.trials, args.jobs, args.steps, args.episodes, args.validation,
                       args.seed_base, args.sampler_seed, args.enqueue, out)
    except ValueError as error:
        parser.error(str(error))
    (out / "sweep.md").write_text(sweep_table(result))
    stem = args.config.stem.split("_")[0]
    (out / "best.yaml").write_text(best_yaml(args.config, result["best"], f"{stem}_working", out, result["best_trial"]))
    print(sweep_table(result), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
