"""The reference suite trained on the batched tile backend, every run then evaluated in both backends.

    python experiments/run_all.py --full --backend tiles --seeds 5 --jobs 2   # the same as:
    python experiments/run_tiles.py --seeds 5 --jobs 2
    python experiments/run_tiles.py run1 run6 --seeds 2 --arenas 16
    python experiments/run_tiles.py --report                                  # the table of what is done

Each reference config (experiments/run*.yaml) trains at its full scale -- its episodes and steps,
its update schedule, its reward -- with ``backend: tiles`` and ``n_envs: B`` (``--arenas``, 16 by
default): a round plays B of its episodes at once in one batch, and each update consumes what the
B arenas played since the last one (``learn.batched``). PPO's minibatches are B times the
config's (64 x B transitions), so an update takes as many minibatch steps as the reference's
one-arena update; the run makes episodes / B rounds of updates where the reference makes one per
episode. Seeds: the config's seed, +1, ... (the physics suite's first seeds).

Every finished run is evaluated on the same 10 unseen seeds (5000..5009) as the physics suite, in
the physics (the judge) and on tiles, the trained team against random, grassfire and boustrophedon
(in the physics the baselines' figures are the physics suite's own, same settings and seeds).
``evaluation.json`` holds the physics evaluation (the suite's schema) and, under ``"tiles"``, the
tile one. The report (``results/full_tiles/report.md``) puts each run's tile-trained team beside
the physics-trained one (``results/full``) with the tile-vs-physics gap and
``swarm_clean.spread``'s verdict on the difference.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
OUT = HERE / "results" / "full_tiles"
PHYSICS_OUT = HERE / "results" / "full"
EVAL_SEED, EVAL_EPISODES = 5000, 10
BASELINES = ("random", "grassfire", "boustrophedon")


def tile_config(path: Path, seed: int, arenas: int):
    """The reference config at ``path`` on tiles with ``arenas`` per round (minibatches scaled with them)."""
    from swarm_clean.learn.config import TrainConfig

    config = TrainConfig.from_yaml(path)
    n_envs = max(1, min(arenas, config.episodes))
    ppo = dataclasses.replace(config.ppo, batch_size=config.ppo.batch_size * n_envs)
    return dataclasses.replace(config, seed=seed, backend="tiles", n_envs=n_envs, ppo=ppo,
                               checkpoint_every=max(config.checkpoint_every, n_envs))


def train_one(path: str, folder: str, seed: int, arenas: int, baselines_from: str | None = None) -> dict:
    """Trains (or resumes) one run on tiles, then ``evaluate_run``; ``baselines_from``: see there."""
    from swarm_clean.learn.train import train
    from swarm_clean.runs.folder import RunDir

    config = tile_config(Path(path), seed, arenas)
    resume = RunDir(folder).holds_run()
    summary = train(config, folder, resume=resume, progress=False)
    summary.update(seed=seed, config=Path(path).stem)
    evaluate_run(Path(folder), baselines_from)
    return summary


def train_all(planned: list[tuple], arenas: int, jobs: int, baselines_from: str | None = None) -> None:
    """``train_one`` for every (config path, run folder, seed[, baselines_from]) of ``planned``, ``jobs`` processes at once."""
    start = time.perf_counter()
    with concurrent.futures.ProcessPoolExecutor(jobs) as pool:
        futures = {pool.submit(train_one, path, folder, seed, arenas, own[0] if own else baselines_from): folder
                   for path, folder, seed, *own in planned}
        for future in concurrent.futures.as_completed(futures):
            summary = future.result()
            print(f"done {futures[future]}: {summary['episodes']} episodes in {summary['wall_time_s'] / 60:.1f} min "
                  f"(+ evaluation), at {(time.perf_counter() - start) / 60:.1f} min", file=sys.stderr, flush=True)
    print(f"all done in {(time.perf_counter() - start) / 60:.1f} min", file=sys.stderr)


def _physics_baselines(name: str) -> dict | None:
    """The physics suite's baselines for the reference config ``name``, or those of any run under the folder ``name``."""
    root = Path(name) if Path(name).is_absolute() else PHYSICS_OUT / name
    for stored in sorted(root.glob("seed_*/evaluation.json")):
        values = json.loads(stored.read_text())
        if all(policy in values for policy in BASELINES):
            return {policy: values[policy] for policy in BASELINES}
    return None


def evaluate_run(folder: Path, baselines_from: str | None = None) -> dict:
    """The run's team (and the baselines) on the 10 unseen seeds in the physics and on tiles -> evaluation.json.

    In the physics the baselines are the physics suite's own for the run's config (or for the reference
    config ``baselines_from``, where the run adds only what the baselines ignore, e.g. marks; or those of
    the runs under the absolute folder ``baselines_from``); where there are none yet they are run here.
    """
    from swarm_clean.analysis.evaluate import compare, results_json, shared_settings

    target = folder / "evaluation.json"
    if target.is_file():
        return json.loads(target.read_text())
    settings = shared_settings([f"ppo:{folder}"])
    out = {}
    for backend in ("physics", "tiles"):
        on = dataclasses.replace(settings, backend=backend)
        baselines = _physics_baselines(baselines_from or folder.parent.name) if backend == "physics" else None
        specs = [f"ppo:{folder}", *([] if baselines else BASELINES)]
        audit = results_json(compare(specs, settings=on, episodes=EVAL_EPISODES, seed=EVAL_SEED))
        result = {spec.split(":")[0]: entry["team"] for spec, entry in audit.items()}
        result.update(baselines or {})
        result["policies"] = audit
        result["backend"] = backend
        out[backend] = result
    stored = {**out["physics"], "tiles": out["tiles"]}
    target.write_text(json.dumps(stored, indent=2) + "\n")
    return stored


def jobs(names: list[str], seeds: int, long_seeds: int | None = None) -> list[tuple[str, str, int]]:
    import yaml

    configs = sorted(HERE.glob("run*.yaml"))
    if names:
        configs = [p for p in configs if any(p.stem == n or p.stem.startswith(n + "_") for n in names)]
        if not configs:
            raise SystemExit(f"no reference config named {names}; choose from {[p.stem for p in HERE.glob('run*.yaml')]}")
    out = []
    for path in configs:
        base = int((yaml.safe_load(path.read_text()) or {}).get("seed", 0))
        count = seeds if long_seeds is None or _steps(path) < 10_000 else long_seeds
        out += [(str(path), str(OUT / path.stem / f"seed_{base + k}"), base + k) for k in range(count)]
    # the longest first, so it holds one process from the start
    return sorted(out, key=lambda job: -_budget(Path(job[0])))


def _steps(path: Path) -> int:
    import yaml

    return int((yaml.safe_load(path.read_text()) or {}).get("steps", 1000))


def _budget(path: Path) -> int:
    import yaml

    values = yaml.safe_load(path.read_text()) or {}
    return int(values.get("episodes", 300)) * int(values.get("steps", 1000)) * int(values.get("robots", 1))


def _team(values: dict, metric: str) -> tuple[float, float]:
    return values[metric]["mean"], values[metric]["std"]


def report() -> str:
    """Markdown: per run, tile-trained (both evaluations) beside physics-trained, over the seeds done."""
    from swarm_clean.analysis import spread

    lines = ["| run | seeds (tiles / physics) | tiles cleaned, tile-trained: in physics / on tiles / gap | "
             "physics-trained, in physics | Δ physics (tile- − physics-trained) | beyond the spread | "
             "steps to 90 %: tile-trained in physics / physics-trained / grassfire | random in physics | "
             "tile-trained beyond random's spread |",
             "|---|---|---|---|---|---|---|---|---|"]
    for run in sorted(p for p in OUT.iterdir() if p.is_dir()) if OUT.is_dir() else []:
        tile = [json.loads(f.read_text()) for f in sorted(run.glob("seed_*/evaluation.json"))]
        physics = [json.loads(f.read_text()) for f in sorted((PHYSICS_OUT / run.name).glob("seed_*/evaluation.json"))]
        if not tile:
            continue
        in_physics = spread.summary([e["ppo"]["tiles_cleaned"]["mean"] for e in tile])
        on_tiles = spread.summary([e["tiles"]["ppo"]["tiles_cleaned"]["mean"] for e in tile])
        gaps = [e["ppo"]["tiles_cleaned"]["mean"] - e["tiles"]["ppo"]["tiles_cleaned"]["mean"] for e in tile]
        reference = spread.summary([e["ppo"]["tiles_cleaned"]["mean"] for e in physics]) if physics else None
        found = spread.difference(in_physics, reference) if reference and reference["n"] > 1 and in_physics["n"] > 1 \
            else None
        verdict = _verdict(found) if found else "n/a (one seed)"
        delta = f"{in_physics['mean'] - reference['mean']:+.1f}" if reference else "n/a"
        steps = (f"{np.mean([e['ppo']['steps_to_90']['mean'] for e in tile]):.0f} / "
                 f"{np.mean([e['ppo']['steps_to_90']['mean'] for e in physics]):.0f} / "
                 f"{tile[0]['grassfire']['steps_to_90']['mean']:.0f}" if physics else "")
        lines.append(f"| {run.name} | {len(tile)} / {len(physics)} | {in_physics['mean']:.1f} ± {in_physics['std']:.1f} / "
                     f"{on_tiles['mean']:.1f} ± {on_tiles['std']:.1f} / {np.mean(gaps):+.1f} | "
                     + (f"{reference['mean']:.1f} ± {reference['std']:.1f}" if reference else "n/a")
                     + f" | {delta} | {verdict} | {steps} | "
                     f"{_team(tile[0]['random'], 'tiles_cleaned')[0]:.1f} ± {_team(tile[0]['random'], 'tiles_cleaned')[1]:.1f} | "
                     f"{_versus_random(in_physics, tile[0]['random'])} |")
    return "\n".join(lines)


def _versus_random(trained: dict, random: dict) -> str:
    from swarm_clean.analysis import spread

    if trained["n"] < 2:
        return "n/a (one seed)"
    found = spread.difference(trained, spread.from_population(random["tiles_cleaned"]["mean"],
                                                              random["tiles_cleaned"]["std"], EVAL_EPISODES))
    return _verdict(found)


def _verdict(found: dict) -> str:
    """yes / no, with the direction when beyond the spread, and Welch's p."""
    from swarm_clean.analysis import spread

    p = spread.format_p(found["welch_p"])
    p = f"p {p}" if p.startswith("<") else f"p = {p}"
    if found["beyond_spread"]:
        return f"yes: {'better' if found['delta'] > 0 else 'worse'} ({p})"
    return f"no ({p})"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="reference configs by name or prefix (default: all nine)")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--arenas", type=int, default=16, help="arenas per round (n_envs), default 16")
    parser.add_argument("--jobs", type=int, default=2, help="runs at once (processes)")
    parser.add_argument("--long-seeds", type=int, help="seeds for the 50 000-step runs 5 and 8 (default: --seeds); "
                        "their episodes run until the floor is clean, which a learner that stops cleaning never is")
    parser.add_argument("--report", action="store_true", help="only write the report of what is done")
    args = parser.parse_args(argv)
    if args.seeds < 1 or args.arenas < 1 or args.jobs < 1:
        parser.error("--seeds, --arenas and --jobs must be at least 1")
    if not args.report:
        planned = jobs(args.names, args.seeds, args.long_seeds)
        print(f"{len(planned)} run(s) into {OUT}, {args.jobs} process(es), {args.arenas} arenas per round",
              file=sys.stderr)
        train_all(planned, args.arenas, args.jobs)
    table = report()
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "report.md").write_text(table + "\n")
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
