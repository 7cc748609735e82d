"""Radio versus marks on the floor, for the two planners (grassfire, cep), team size and perception.

Every robot of a team runs the same planner: ``grassfire`` (BFS on its private map to the
nearest tile it believes dirty, else unknown) or ``cep`` (the communication paper's Q-learning
with conditional exhaustive planning, ``swarm_clean.policies.cep``). What changes between
conditions is what a robot can learn from the others:

- ``none``; ``ideal`` radio; ``rt-ALOHA p=0.1`` / ``p=0.3`` (range ``--range`` tiles, the paper's r);
- ``marks <kind>``: marks on the floor (``MarkConfig(kind, decay=--decay)``), read on the
  perceived tiles, no radio.

and what a robot perceives: ``perception="tile"`` (its own tile, as the paper's robots) or
``"cross"`` (its tile and the 4 neighbours). The floor is 20 x 20 tiles, no obstacles, every
tile dirty (the paper's mission is the whole floor). No obstacles, unlike ``comm_experiment.py``:
with ``perception="tile"`` a robot never sees an obstacle tile (it cannot stand on it), and the
planners, which treat a bumped tile as blocked for a few steps only, keep coming back to it.
Each episode runs until the floor is clean or ``--max-steps``.

Cells run in tiers, in this order (``--tiers``):
1. the paper's key cells, tile perception: N=1 none; N=2 none / ideal / rt-ALOHA 0.3 / marks
   visited; N=2, 5, 10 rt-ALOHA 0.1 and 0.3, with none at N=5, 10 for reference;
2. N=2 tile: marks target and dirt_seen; N=1 cross none; N=2 cross with every communication;
3. the rest of the full grid (N=5, 10: ideal and marks, tile and cross; cross rt-ALOHA).

Writes into ``--out`` (default experiments/results/indirect): one JSON per condition in
``conditions/`` (re-used when its settings match, so a run resumes), ``summary.json``,
``summary.md`` (the tables, and every cell against its no-communication baseline with whether
the difference is beyond the seed-to-seed spread) and the figures ``fig_team_size.png``, ``fig_n2_tile.png``, ``fig_marks.png``.

    python experiments/indirect_comm_experiment.py [--tiers 1,2] [--only REGEX] [--seeds 10] [--report-only]
"""

from __future__ import annotations

import argparse
import json
import re
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import swarm_clean as sc
from swarm_clean.analysis import spread
from swarm_clean.analysis.evaluate import run_episode, steps_to
from swarm_clean.analysis.registry import load_team
from swarm_clean.runs.folder import cached_result, store_result
from swarm_clean.task.features.marks import KINDS, MarkConfig
from swarm_clean.task.features.radio import CommConfig

MILESTONES = (0.5, 0.9, 1.0)
RESULTS = Path(__file__).resolve().parent / "results" / "indirect"
PLANNERS = ("grassfire", "cep")
COMMS = ("none", "ideal", "rt-ALOHA p=0.1", "rt-ALOHA p=0.3") + tuple(f"marks {k}" for k in KINDS)


@dataclass(frozen=True)
class Condition:
    """One cell: planner, team size, perception and the way robots share what they know."""

    planner: str
    n_robots: int
    perception: str
    comm: str  # one of COMMS
    tier: int

    @property
    def label(self) -> str:
        """The cell's name in tables and files."""
        return f"{self.planner} N={self.n_robots} {self.perception} {self.comm}"

    @property
    def slug(self) -> str:
        """A file-name form of the label."""
        return "".join(c if c.isalnum() else "_" for c in self.label).strip("_").lower()

    def env_kwargs(self, comm_range: float, decay: float) -> dict:
        """The make_env arguments of the sharing: ``comm`` or ``marks``."""
        if self.comm == "none":
            return {}
        if self.comm == "ideal":
            return {"comm": CommConfig(mode="ideal", range=comm_range)}
        if self.comm.startswith("rt-ALOHA"):
            return {"comm": CommConfig(mode="rt_aloha", range=comm_range, p=float(self.comm.split("=")[1]))}
        return {"marks": MarkConfig(kind=self.comm.split()[1], decay=decay)}


def conditions() -> list[Condition]:
    """Every cell, tier by tier (see the module docstring); each cell once."""
    cells: dict[tuple, Condition] = {}

    def add(tier, planner, n, perception, comm):
        key = (planner, n, perception, comm)
        if key not in cells:
            cells[key] = Condition(planner, n, perception, comm, tier)

    for planner in PLANNERS:
        add(1, planner, 1, "tile", "none")
        for comm in ("none", "ideal", "rt-ALOHA p=0.3", "marks visited"):
            add(1, planner, 2, "tile", comm)
        for n in (2, 5, 10):
            if n != 2:
                add(1, planner, n, "tile", "none")
            for comm in ("rt-ALOHA p=0.1", "rt-ALOHA p=0.3"):
                add(1, planner, n, "tile", comm)
    for planner in PLANNERS:
        for comm in ("marks target", "marks dirt_seen"):
            add(2, planner, 2, "tile", comm)
        add(2, planner, 1, "cross", "none")
        for comm in COMMS:
            add(2, planner, 2, "cross", comm)
    for planner in PLANNERS:
        for perception in ("tile", "cross"):
            for n in (5, 10):
                for comm in COMMS:
                    add(3, planner, n, perception, comm)
    return list(cells.values())


def run_condition(condition: Condition, arena: sc.ArenaSpec, seeds: list[int], max_steps: int,
                  comm_range: float, decay: float) -> dict:
    """Plays every seed; per episode: steps to each milestone, CPU seconds, radio and marks counters."""
    episodes = []
    for seed in seeds:
        env = sc.make_env(arena, condition.n_robots, max_steps=max_steps, seed=seed,
                          perception=condition.perception, **condition.env_kwargs(comm_range, decay))
        start = time.process_time()
        result = run_episode(env, load_team(condition.planner, condition.n_robots), seed=seed)
        episodes.append({
            "seed": seed,
            "steps_to": {f"{m:.0%}": steps_to(result.cleaned_fraction, m, max_steps) for m in MILESTONES},
            "reached_100": bool(result.cleaned_fraction[-1] >= 1.0 - 1e-9),
            "cpu_s": round(time.process_time() - start, 3),
            "comm": result.stats.get("comm"),
            "marks": result.stats.get("marks"),
            "collisions": int(sum(result.stats["collisions_per_robot"])),
        })
    return {"label": condition.label, "planner": condition.planner, "n_robots": condition.n_robots,
            "perception": condition.perception, "comm": condition.comm, "tier": condition.tier,
            "episodes": episodes}


def summarise(results: list[dict]) -> list[dict]:
    """Per cell: ``spread.summary`` over seeds of the steps to each milestone, seeds that finished."""
    rows = []
    for result in results:
        row = {key: result[key] for key in ("label", "planner", "n_robots", "perception", "comm", "tier")}
        row["seeds"] = len(result["episodes"])
        row["finished"] = sum(e["reached_100"] for e in result["episodes"])
        for m in MILESTONES:
            row[f"{m:.0%}"] = spread.summary([e["steps_to"][f"{m:.0%}"] for e in result["episodes"]])
        row["cpu_s_per_episode"] = float(np.mean([e["cpu_s"] for e in result["episodes"]]))
        rows.append(row)
    return rows


def markdown(rows: list[dict], settings: dict) -> str:
    """One table per planner and perception: team size x communication, steps to 100 % (mean ± std)."""
    lines = [f"{settings['grid']} tiles (no obstacles, every tile dirty), radio range r = "
             f"{settings['range']:g} tiles, marks decay {settings['decay']} per step, {settings['seeds']} seeds "
             f"(0..{settings['seeds'] - 1}), max {settings['max_steps']} steps. Cells: steps until the whole "
             "floor is clean, mean ± std over seeds (an episode that never finishes counts as max steps; "
             "a cell with unfinished episodes shows how many finished). Empty cells were not run.", ""]
    by_key = {(r["planner"], r["perception"], r["n_robots"], r["comm"]): r for r in rows}
    for planner in PLANNERS:
        for perception in ("tile", "cross"):
            sizes = sorted({r["n_robots"] for r in rows if r["planner"] == planner and r["perception"] == perception})
            if not sizes:
                continue
            lines += [f"**{planner}, perception={perception}**", "",
                      "| communication | " + " | ".join(f"N={n}" for n in sizes) + " |",
                      "|---" * (len(sizes) + 1) + "|"]
            for comm in COMMS:
                cells = []
                for n in sizes:
                    row = by_key.get((planner, perception, n, comm))
                    if row is None:
                        cells.append("")
                        continue
                    text = f"{row['100%']['mean']:.0f} ± {row['100%']['std']:.0f}"
                    if row["finished"] < row["seeds"]:
                        text += f" ({row['finished']}/{row['seeds']} done)"
                    cells.append(text)
                if any(cells):
                    lines.append(f"| {comm} | " + " | ".join(cells) + " |")
            lines.append("")
    return "\n".join(lines)


def comparisons(rows: list[dict]) -> list[dict]:
    """Each cell against its baseline (no communication, same planner, perception and team; for
    "N=2 none", the 1-robot cell): the difference of the mean steps to 100 % and whether it is beyond
    the seed-to-seed spread (``spread.difference``)."""
    by_key = {(r["planner"], r["perception"], r["n_robots"], r["comm"]): r for r in rows}
    out = []
    for row in rows:
        if row["comm"] != "none":
            base = by_key.get((row["planner"], row["perception"], row["n_robots"], "none"))
        elif row["n_robots"] == 2:
            base = by_key.get((row["planner"], row["perception"], 1, "none"))
        else:
            continue
        if base is None:
            continue
        found = spread.difference(row["100%"], base["100%"])
        out.append({"cell": row["label"], "baseline": base["label"], "difference": found["delta"],
                    "relative": found["delta"] / base["100%"]["mean"], "two_se": found["two_se"],
                    "beyond_spread": found["beyond_spread"], "welch_p": found["welch_p"]})
    return out


def comparison_markdown(pairs: list[dict]) -> str:
    """The comparisons as a Markdown table."""
    lines = ["| cell | against | Δ steps to 100 % | Δ % | 2 × s.e. | beyond the spread | Welch p |",
             "|---|---|---|---|---|---|---|"]
    for p in pairs:
        lines.append(f"| {p['cell']} | {p['baseline']} | {p['difference']:+.0f} | {p['relative']:+.0%} | "
                     f"{p['two_se']:.0f} | {spread.VERDICT[p['beyond_spread']]} | "
                     f"{spread.format_p(p['welch_p'])} |")
    return "\n".join(lines) + "\n"


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_team_size(rows: list[dict], path: Path) -> None:
    """Steps to 100 % against team size (tile perception), one line per communication, a panel per planner."""
    plt = _plt()
    fig, axes = plt.subplots(1, len(PLANNERS), figsize=(11, 4.2))
    for ax, planner in zip(axes, PLANNERS):
        for comm in ("none", "ideal", "rt-ALOHA p=0.1", "rt-ALOHA p=0.3", "marks visited"):
            points = sorted((r["n_robots"], r["100%"]["mean"], r["100%"]["std"]) for r in rows
                            if r["planner"] == planner and r["perception"] == "tile"
                            and (r["comm"] == comm or (r["n_robots"] == 1 and r["comm"] == "none")))
            if len(points) < 2:
                continue
            n, mean, std = (np.array(v) for v in zip(*points))
            ax.errorbar(n, mean, yerr=std, marker="o", capsize=3, label=comm)
        ax.set_xscale("log")
        ax.set_xticks([1, 2, 5, 10])
        ax.set_xticklabels(["1", "2", "5", "10"])
        ax.set_xlabel("robots")
        ax.set_ylabel("steps to 100 % clean")
        ax.set_title(f"{planner}, perception = tile")
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_bars(rows: list[dict], path: Path, n_robots: int, perceptions: tuple[str, ...], title: str) -> None:
    """Steps to 100 % (mean ± std) per communication at ``n_robots``, grouped by planner and perception."""
    plt = _plt()
    groups = [(p, q) for p in PLANNERS for q in perceptions]
    fig, ax = plt.subplots(figsize=(11, 4.4))
    width = 0.8 / len(COMMS)
    for k, comm in enumerate(COMMS):
        means, stds, xs = [], [], []
        for g, (planner, perception) in enumerate(groups):
            row = next((r for r in rows if (r["planner"], r["perception"], r["n_robots"], r["comm"])
                        == (planner, perception, n_robots, comm)), None)
            if row is not None:
                xs.append(g + (k - len(COMMS) / 2 + 0.5) * width)
                means.append(row["100%"]["mean"])
                stds.append(row["100%"]["std"])
        if xs:
            ax.bar(xs, means, width, yerr=stds, capsize=2, label=comm)
    for g, (planner, perception) in enumerate(groups):  # the 1-robot time as a reference line
        single = next((r for r in rows if (r["planner"], r["perception"], r["n_robots"], r["comm"])
                       == (planner, perception, 1, "none")), None)
        if single is not None:
            ax.hlines(single["100%"]["mean"], g - 0.45, g + 0.45, colors="k", linestyles="dashed",
                      label="1 robot" if g == 0 else None)
    ax.set_xticks(range(len(groups)))
    ax.set_xticklabels([f"{p}\nperception={q}" for p, q in groups])
    ax.set_ylabel("steps to 100 % clean")
    ax.set_title(title)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tiers", default="1,2", help="comma-separated tiers to run (1, 2, 3)")
    parser.add_argument("--seeds", type=int, default=10, help="episodes per cell (seeds 0..K-1)")
    parser.add_argument("--range", type=float, default=2.0, help="radio range in tiles")
    parser.add_argument("--decay", type=float, default=0.01, help="marks: strength lost per step (strength 1)")
    parser.add_argument("--max-steps", type=int, default=4000)
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--only", default=None, metavar="REGEX",
                        help="of the chosen tiers, run only the cells whose label matches, e.g. 'grassfire N=(5|10) tile'")
    parser.add_argument("--report-only", action="store_true", help="only rebuild the tables and figures")
    args = parser.parse_args()
    if args.seeds < 1:
        raise SystemExit(f"--seeds must be >= 1, got {args.seeds}")
    try:
        tiers = {int(t) for t in args.tiers.split(",")}
    except ValueError:
        raise SystemExit(f"--tiers must be a comma-separated list of 1, 2, 3, got {args.tiers!r}") from None
    try:
        only = None if args.only is None else re.compile(args.only)
    except re.error as error:
        raise SystemExit(f"--only={args.only!r} is not a regular expression: {error}") from None
    arena = sc.ArenaSpec(rows=20, cols=20, dirt="all", obstacles="none")
    settings = {"grid": "20x20", "range": args.range, "decay": args.decay, "seeds": args.seeds,
                "max_steps": args.max_steps, "arena": arena.to_dict()}
    out = args.out
    (out / "conditions").mkdir(parents=True, exist_ok=True)
    seeds = list(range(args.seeds))
    results = []
    for condition in conditions():
        path = out / "conditions" / f"{condition.slug}.json"
        cached = cached_result(path, settings)
        if cached is not None:
            results.append(cached)
            continue
        if args.report_only or condition.tier not in tiers or (only is not None and not only.search(condition.label)):
            continue
        start = time.process_time()
        result = run_condition(condition, arena, seeds, args.max_steps, args.range, args.decay)
        store_result(path, settings, result)
        results.append(result)
        done = np.mean([e["steps_to"]["100%"] for e in result["episodes"]])
        print(f"  {condition.label:40s} 100 % after {done:7.1f} steps  ({time.process_time() - start:.0f} s CPU)",
              flush=True)
    rows = summarise(results)
    pairs = comparisons(rows)
    (out / "summary.json").write_text(json.dumps({"settings": settings, "conditions": rows, "comparisons": pairs},
                                                 indent=1))
    table = markdown(rows, settings) + "\n" + comparison_markdown(pairs)
    (out / "summary.md").write_text(table)
    plot_team_size(rows, out / "fig_team_size.png")
    plot_bars(rows, out / "fig_n2_tile.png", 2, ("tile",), "N = 2, perception = tile: radio versus marks")
    plot_bars(rows, out / "fig_marks.png", 2, ("tile", "cross"),
              "N = 2: every communication, both perceptions (dashed: 1 robot)")
    print(table)
    print(f"results in {out}")


if __name__ == "__main__":
    main()
