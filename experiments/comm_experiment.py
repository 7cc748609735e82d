"""The communication paper's comparison on the e-puck testbed.

Chen & Hung, "Wireless Robotic Communication for Collaborative Multi-Agent Systems" (ICC 2019).

Every robot runs the map-based grassfire planner (``load_policy("grassfire")``: BFS to the
nearest tile its private map shows dirty, else the nearest unknown one), so the only thing that
changes between conditions is what a robot's map learns by radio. The whole floor is the mission
(every free tile starts dirty, as in the paper); we report the steps until 25/50/75/90/100 % of it
is clean.

Conditions (range r in tiles):
- Fig. 7, N = 2 (the paper's r = 2 is the default ``--range``): 1 robot; 2 robots without radio;
  ideal; random error e = 0.1, 0.3; p-persistent rt-ALOHA p = 0.1, 0.3.
- Fig. 6, N = 2, 5, 10: rt-ALOHA p = 0.1 and 0.3, next to no radio and ideal radio.

Writes into ``--out`` (printed; default experiments/results/comm/r<range>): one JSON per
condition (re-used on a re-run with the same settings, so an interrupted run resumes),
``summary.json``, ``summary.md`` (the tables) and ``fig7_completion.png`` / ``fig6_p_persistent.png``.

    python experiments/comm_experiment.py [--seeds 10] [--grid 20x20] [--range 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import swarm_clean as sc
from swarm_clean.analysis.evaluate import run_episode, steps_to
from swarm_clean.analysis.registry import load_team
from swarm_clean.maps.arena import parse_grid_arg
from swarm_clean.runs.folder import cached_result, store_result
from swarm_clean.task.features.radio import CommConfig

MILESTONES = (0.25, 0.5, 0.75, 0.9, 1.0)
RESULTS = Path(__file__).resolve().parent / "results" / "comm"


@dataclass(frozen=True)
class Condition:
    """One line of the comparison: a team size and a radio (None: no radio)."""

    label: str
    n_robots: int
    comm: CommConfig | None

    @property
    def slug(self) -> str:
        """A file-name form of the label."""
        return "".join(c if c.isalnum() else "_" for c in self.label).strip("_").lower()


def conditions(comm_range: float) -> list[Condition]:
    """Fig. 7's lines at N = 2, then Fig. 6's at N = 5 and 10 (N = 2 is shared)."""
    ideal = CommConfig(mode="ideal", range=comm_range)
    out = [Condition("1 robot", 1, None), Condition("N=2 no comm", 2, None), Condition("N=2 ideal", 2, ideal)]
    out += [Condition(f"N=2 random error e={e}", 2, CommConfig(mode="random_error", range=comm_range, error=e))
            for e in (0.1, 0.3)]
    for n in (2, 5, 10):
        if n != 2:
            out += [Condition(f"N={n} no comm", n, None), Condition(f"N={n} ideal", n, ideal)]
        out += [Condition(f"N={n} rt-ALOHA p={p}", n, CommConfig(mode="rt_aloha", range=comm_range, p=p))
                for p in (0.1, 0.3)]
    return out


def run_condition(condition: Condition, arena: sc.ArenaSpec, seeds: list[int], max_steps: int) -> dict:
    """Plays every seed; returns per-episode milestones, comm counters and cleaned-fraction curves."""
    episodes = []
    for seed in seeds:
        env = sc.make_env(arena, condition.n_robots, comm=condition.comm, max_steps=max_steps, seed=seed)
        result = run_episode(env, load_team("grassfire", condition.n_robots), seed=seed)
        episodes.append({
            "seed": seed,
            "steps_to": {f"{m:.0%}": steps_to(result.cleaned_fraction, m, max_steps) for m in MILESTONES},
            "comm": result.stats.get("comm"),
            "collisions": int(sum(result.stats["collisions_per_robot"])),
            "cleaned_fraction": [round(float(c), 5) for c in result.cleaned_fraction],
        })
    return {"label": condition.label, "n_robots": condition.n_robots,
            "comm": None if condition.comm is None else condition.comm.to_dict(), "episodes": episodes}


def milestone_table(results: list[dict]) -> list[dict]:
    """Per condition: mean and std over seeds of the steps to each milestone, and radio counters."""
    rows = []
    for result in results:
        row = {"label": result["label"], "n_robots": result["n_robots"], "seeds": len(result["episodes"])}
        for m in MILESTONES:
            values = np.array([e["steps_to"][f"{m:.0%}"] for e in result["episodes"]], dtype=float)
            row[f"{m:.0%}"] = {"mean": float(values.mean()), "std": float(values.std())}
        comm = [e["comm"] for e in result["episodes"] if e["comm"]]
        if comm:
            slots = sum(c["slots"] for c in comm)
            row["comm"] = {"attempts_per_slot": sum(c["attempts"] for c in comm) / slots,
                           "deliveries_per_slot": sum(c["deliveries"] for c in comm) / slots,
                           "collisions_per_slot": sum(c["collisions"] for c in comm) / slots,
                           "mean_age": float(np.mean([c["mean_age"] for c in comm]))}
        rows.append(row)
    return rows


def markdown(rows: list[dict], settings: dict) -> str:
    """The milestone table (mean ± std steps) and the radio counters, as Markdown."""
    single = next(r for r in rows if r["n_robots"] == 1)["100%"]["mean"]
    lines = [f"Grassfire planner, {settings['grid']} tiles (reference obstacles, every free tile dirty), "
             f"range r = {settings['range']} tiles, {settings['seeds']} seeds, max {settings['max_steps']} steps. "
             "Steps (one primitive per robot) until that share of the floor is clean, mean ± std; "
             "'saved' is 100 % time saved against 1 robot.", "",
             "| condition | " + " | ".join(f"{m:.0%}" for m in MILESTONES) + " | saved |",
             "|---" * (len(MILESTONES) + 2) + "|"]
    for row in rows:
        cells = [f"{row[f'{m:.0%}']['mean']:.0f} ± {row[f'{m:.0%}']['std']:.0f}" for m in MILESTONES]
        saved = 1 - row["100%"]["mean"] / single
        lines.append(f"| {row['label']} | " + " | ".join(cells) + f" | {saved:.0%} |")
    lines += ["", "| condition | transmissions / slot | deliveries / slot | collisions / slot | mean age (slots) |",
              "|---|---|---|---|---|"]
    for row in rows:
        if "comm" in row:
            c = row["comm"]
            lines.append(f"| {row['label']} | {c['attempts_per_slot']:.2f} | {c['deliveries_per_slot']:.2f} | "
                         f"{c['collisions_per_slot']:.2f} | {c['mean_age']:.1f} |")
    return "\n".join(lines) + "\n"


def plot_completion(rows: list[dict], labels: list[str], path: Path, title: str) -> None:
    """Mean steps (± std) to each share of the floor cleaned, one line per condition."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_label = {r["label"]: r for r in rows}
    percent = [100 * m for m in MILESTONES]
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for label in labels:
        row = by_label[label]
        mean = np.array([row[f"{m:.0%}"]["mean"] for m in MILESTONES])
        std = np.array([row[f"{m:.0%}"]["std"] for m in MILESTONES])
        (line,) = ax.plot(percent, mean, marker="o", label=label)
        ax.fill_between(percent, mean - std, mean + std, color=line.get_color(), alpha=0.12)
    ax.set_xlabel("mission completed (% of the floor clean)")
    ax.set_ylabel("steps")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_p_persistent(rows: list[dict], path: Path) -> None:
    """Fig. 6: rt-ALOHA p = 0.1 (left) and 0.3 (right) for N = 2, 5, 10, with no radio dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_label = {r["label"]: r for r in rows}
    percent = [100 * m for m in MILESTONES]
    colours = {2: "goldenrod", 5: "tab:blue", 10: "tab:red"}  # the paper's yellow, blue, red
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), sharey=True)
    for ax, p in zip(axes, (0.1, 0.3)):
        for n, colour in colours.items():
            for label, style in ((f"N={n} rt-ALOHA p={p}", "o-"), (f"N={n} no comm", "--")):
                mean = [by_label[label][f"{m:.0%}"]["mean"] for m in MILESTONES]
                ax.plot(percent, mean, style, color=colour, label=label)
        ax.set_title(f"p-persistent rt-ALOHA, p = {p}")
        ax.set_xlabel("mission completed (% of the floor clean)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_ylabel("steps")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10, help="episodes per condition (seeds 0..K-1)")
    parser.add_argument("--grid", default="20x20", help="RxC tiles; 10x10 and 20x20 get the reference obstacles")
    parser.add_argument("--range", type=float, default=2.0, help="communication range in tiles")
    parser.add_argument("--max-steps", type=int, default=3000)
    parser.add_argument("--out", type=Path, help="default: experiments/results/comm/r<range>")
    args = parser.parse_args()
    if args.seeds < 1:
        raise ValueError(f"--seeds must be >= 1, got {args.seeds}")
    rows_, cols = parse_grid_arg(args.grid)
    arena = sc.ArenaSpec(rows=rows_, cols=cols, dirt="all", obstacles="reference" if (cols, rows_) in
                         ((10, 10), (20, 20)) else "none")
    settings = {"grid": args.grid, "range": args.range, "seeds": args.seeds, "max_steps": args.max_steps,
                "arena": arena.to_dict(), "policy": "grassfire"}
    out = args.out or RESULTS / f"r{args.range:g}"
    (out / "conditions").mkdir(parents=True, exist_ok=True)
    print(f"writing to {out}")
    seeds = list(range(args.seeds))
    results = []
    for condition in conditions(args.range):
        path = out / "conditions" / f"{condition.slug}.json"
        cached = cached_result(path, settings)
        if cached is not None:
            results.append(cached)
            print(f"  {condition.label:28s} (cached)")
            continue
        start = time.perf_counter()
        result = run_condition(condition, arena, seeds, args.max_steps)
        store_result(path, settings, result)
        results.append(result)
        done = np.mean([e["steps_to"]["100%"] for e in result["episodes"]])
        print(f"  {condition.label:28s} 100 % after {done:7.1f} steps  ({time.perf_counter() - start:.0f} s)",
              flush=True)
    rows = milestone_table(results)
    (out / "summary.json").write_text(json.dumps({"settings": settings, "conditions": rows}, indent=1))
    table = markdown(rows, settings)
    (out / "summary.md").write_text(table)
    fig7 = ["1 robot", "N=2 no comm", "N=2 ideal", "N=2 random error e=0.1", "N=2 random error e=0.3",
            "N=2 rt-ALOHA p=0.1", "N=2 rt-ALOHA p=0.3"]
    plot_completion(rows, fig7, out / "fig7_completion.png",
                    f"N = 2, r = {args.range:g} (1 robot for reference), {args.grid}")
    plot_p_persistent(rows, out / "fig6_p_persistent.png")
    print(table)
    print(f"results in {out}")


if __name__ == "__main__":
    main()
