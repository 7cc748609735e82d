"""How the until-clean runs (5, 8 and their variants) end their episodes, from their metrics.csv.

Runs 5 and 8 end an episode when the floor is clean or at the step cap. For each run folder the
script counts, per bracket of episodes, the mean episode length, the episodes that cleaned the
floor and those that hit the cap, and the outer-wall bumps per 1000 steps (from the
``out_of_bounds`` reward column; "–" when the config pays nothing for a bump). With ``--seeds``
it also summarises each config over its seed folders (mean ± std over the seeds) and tests each
against the first config given (``swarm_clean.analysis.spread``: Welch, beyond the spread below p = 0.05).

    python experiments/until_clean.py experiments/results/full/run5_1robot_until_clean/seed_5 \\
        experiments/results/variants_full/variant_run5_no_wall_penalty/seed_5
    python experiments/until_clean.py --seeds experiments/results/variants/run5_1robot_until_clean-scale0.1 \\
        experiments/results/variants/variant_run5_no_wall_penalty-scale0.1

Prints markdown; ``--json F`` also writes the figures.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

# Episode brackets of the full-scale tables: the first 10, then 20 at a time.
BRACKET_STARTS = (1, 11, 31, 51, 71, 91, 111, 131)


def episodes(run_dir: Path) -> tuple[list[dict], dict]:
    """Per episode (team sums over the robots) and the run's facts: cap, dirt, wall penalty, config name."""
    from swarm_clean.learn.config import TrainConfig
    from swarm_clean.runs.folder import RunDir

    run = RunDir(run_dir)
    config = TrainConfig.from_run(run)
    dirt = int(config.arena.layout().dirt_mask().sum())
    by_episode: dict[int, dict] = {}
    for row in run.read_metrics():
        entry = by_episode.setdefault(int(row["episode"]), {"episode": int(row["episode"]), "steps": int(row["steps"]),
                                                            "tiles": 0.0, "out_of_bounds": 0.0})
        entry["tiles"] += float(row["tiles_cleaned"])
        entry["out_of_bounds"] += float(row["out_of_bounds"])
    rows = [by_episode[k] for k in sorted(by_episode)]
    for row in rows:
        row["clean"] = row["tiles"] >= dirt
        row["capped"] = row["steps"] >= config.steps and not row["clean"]
    facts = {"config": config.name, "seed": config.seed, "cap": config.steps, "dirt": dirt,
             "planned": config.episodes, "wall_penalty": config.reward.out_of_bounds}
    return rows, facts


def brackets(rows: list[dict], facts: dict) -> list[dict]:
    """One entry per bracket of BRACKET_STARTS that holds episodes: range, mean steps, clean, capped, bumps."""
    out = []
    ends = [*BRACKET_STARTS[1:], float("inf")]
    for start, end in zip(BRACKET_STARTS, ends):
        part = [r for r in rows if start <= r["episode"] < end]
        if not part:
            continue
        steps = sum(r["steps"] for r in part)
        bumps = (1000 * sum(r["out_of_bounds"] for r in part) / facts["wall_penalty"] / steps
                 if facts["wall_penalty"] else None)
        out.append({"first": part[0]["episode"], "last": part[-1]["episode"], "episodes": len(part),
                    "mean_steps": steps / len(part), "clean": sum(r["clean"] for r in part),
                    "capped": sum(r["capped"] for r in part), "wall_bumps_per_1000": bumps})
    return out


def seed_figures(rows: list[dict], last: int = 5) -> dict:
    """A seed's whole-run figures: mean steps per episode, % of episodes clean, mean steps of the last ``last``."""
    return {"mean_steps": float(np.mean([r["steps"] for r in rows])),
            "clean_percent": float(100 * np.mean([r["clean"] for r in rows])),
            "last_steps": float(np.mean([r["steps"] for r in rows[-last:]]))}


def brackets_markdown(results: list[dict]) -> str:
    lines = ["| run | seed | episodes | mean steps | clean | at the cap | outer-wall bumps / 1000 steps |",
             "|---|---|---|---|---|---|---|"]
    for result in results:
        for b in result["brackets"]:
            bumps = "–" if b["wall_bumps_per_1000"] is None else f"{b['wall_bumps_per_1000']:.1f}"
            lines.append(f"| {result['config']} | {result['seed']} | {b['first']}–{b['last']} | {b['mean_steps']:.0f} | "
                         f"{b['clean']}/{b['episodes']} | {b['capped']} | {bumps} |")
    return "\n".join(lines)


def seeds_summary(groups: list[Path]) -> list[dict]:
    """Per config folder (seed_* below it): each finished seed's figures, their mean ± std, and the
    test against the first folder's; seeds still short of their episodes are listed as unfinished."""
    from swarm_clean.analysis import spread

    summaries = []
    for folder in groups:
        seeds = sorted(folder.glob("seed_*/config.yaml"))
        if not seeds:
            raise ValueError(f"{folder}: no seed_*/ run folders below it; give a config's folder of seeds")
        per_seed, unfinished = [], []
        for config_path in seeds:
            rows, facts = episodes(config_path.parent)
            if len(rows) < facts["planned"]:  # its early, short episodes would bias the whole-run figures
                unfinished.append({"seed": facts["seed"], "episodes": len(rows), "planned": facts["planned"]})
            else:
                per_seed.append({"seed": facts["seed"], **seed_figures(rows)})
        if not per_seed:
            raise ValueError(f"{folder}: no seed_*/ run below it has finished its episodes yet; "
                             "summarise it once one has (or give its run folders without --seeds)")
        summaries.append({"config": facts["config"], "folder": str(folder), "cap": facts["cap"],
                          "seeds": per_seed, "unfinished": unfinished,
                          "figures": {key: spread.summary([s[key] for s in per_seed]) for key in per_seed[0]
                                      if key != "seed"}})
    reference = summaries[0]
    for entry in summaries[1:]:
        entry["against"] = {"config": reference["config"],
                            **{key: spread.difference(entry["figures"][key], reference["figures"][key])
                               for key in entry["figures"]}}
    return summaries


def seeds_markdown(summaries: list[dict]) -> str:
    from swarm_clean.analysis import spread

    def cell(figure: dict, fmt: str) -> str:
        return f"{fmt.format(figure['mean'])} ± {fmt.format(figure['std'])}"

    lines = ["| config | seeds | steps per episode (all) | episodes that cleaned the floor | steps per episode, last 5 |",
             "|---|---|---|---|---|"]
    for entry in summaries:
        f = entry["figures"]
        lines.append(f"| {entry['config']} | {', '.join(str(s['seed']) for s in entry['seeds'])} | "
                     f"{cell(f['mean_steps'], '{:.0f}')} | {cell(f['clean_percent'], '{:.0f}')} % | "
                     f"{cell(f['last_steps'], '{:.0f}')} |")
    left_out = [f"{e['config']} seed {s['seed']} ({s['episodes']}/{s['planned']} episodes)"
                for e in summaries for s in e["unfinished"]]
    if left_out:
        lines += ["", "Left out, not finished: " + ", ".join(left_out) + "."]
    tests = [e for e in summaries if "against" in e]
    if tests:
        lines += ["", "| config vs " + summaries[0]["config"] + " | figure | Δ | 2 × s.e. | beyond the spread | Welch p |",
                  "|---|---|---|---|---|---|"]
        for entry in tests:
            for key, name in (("mean_steps", "steps per episode"), ("clean_percent", "% of episodes clean"),
                              ("last_steps", "steps, last 5")):
                d = entry["against"][key]
                lines.append(f"| {entry['config']} | {name} | {d['delta']:+.1f} | {d['two_se']:.1f} | "
                             f"{spread.VERDICT[d['beyond_spread']]} | {spread.format_p(d['welch_p'])} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path,
                        help="run folders (a config.yaml in each), or with --seeds one folder of seed_* runs per config")
    parser.add_argument("--seeds", action="store_true",
                        help="summarise each folder's seed_* runs and test each config against the first")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args(argv)
    try:
        if args.seeds:
            result = seeds_summary(args.folders)
            text = seeds_markdown(result)
        else:
            for folder in args.folders:
                if not (folder / "config.yaml").is_file():
                    parser.error(f"{folder}: not a run folder (no config.yaml); give a folder that swarm-clean "
                                 "train wrote, or pass --seeds for a folder of seed_* runs")
            result = []
            for folder in args.folders:
                rows, facts = episodes(folder)
                if not rows:
                    raise ValueError(f"{folder}: its metrics.csv holds no finished episode yet")
                result.append({**facts, "run": str(folder), "brackets": brackets(rows, facts)})
            text = brackets_markdown(result)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(text)
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
