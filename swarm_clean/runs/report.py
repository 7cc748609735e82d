"""What a run's metrics say: one CSV row per robot and episode, the run's summary, and its plots."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from swarm_clean.runs.folder import ABSENT_VALUES, CURRICULUM_COLUMNS, IMITATION_COLUMNS, RunDir
from swarm_clean.task.features.registry import FEATURES
from swarm_clean.task.rewards import COMPONENTS
from swarm_clean.task.stats import CORE_STATS


def episode_rows(episode: int, stats: dict, wall_time: float, imitation: list[dict] | None = None,
                 curriculum: dict | None = None) -> list[dict]:
    """The metrics rows of one finished episode, from ``task.stats()``; ``wall_time`` in s since the run began.

    ``imitation``: for an imitation episode, each robot's ``imitation_loss`` and ``expert_agreement``.
    ``curriculum``: with a curriculum, ``curriculum_level`` and, after an evaluation, ``success_rate``
    and ``unlocked`` (the same for every robot). Your own features' stats follow (``feature_columns``).
    """
    rows = []
    for robot, reward in enumerate(stats["reward_per_robot"]):
        row = {"episode": episode, "robot": robot, "total_reward": round(reward, 6),
               "tiles_cleaned": stats["cleaned_per_robot"][robot], "steps": stats["steps"],
               "collisions": stats["collisions_per_robot"][robot], "wall_time": round(wall_time, 3)}
        row.update({name: round(stats["reward_components"][name][robot], 6) for name in COMPONENTS})
        row.update(ABSENT_VALUES if imitation is None else
                   {"imitation": 1, **{k: round(imitation[robot][k], 6) for k in IMITATION_COLUMNS[1:]}})
        row.update({k: ABSENT_VALUES[k] for k in CURRICULUM_COLUMNS})
        if curriculum is not None:
            row.update({k: curriculum[k] for k in CURRICULUM_COLUMNS if curriculum.get(k) is not None})
        row.update(feature_columns(stats, robot))
        rows.append(row)
    return rows


def feature_columns(stats: dict, robot: int) -> dict:
    """The metrics columns of your own features' stats in ``stats`` (``task.stats()``), for robot ``robot``'s row.

    One column ``<feature name>.<stat>`` per stat: a number (a bool as 0/1) is the same in every
    robot's row, a list of one number per robot gives each robot its own. The built-in features'
    stats stay out of metrics.csv (they are in ``task.stats()``), so its columns are as they were.
    """
    n_robots = len(stats["reward_per_robot"])
    columns = {}
    for name, values in stats.items():
        if name in CORE_STATS or name in FEATURES:
            continue
        for key, value in values.items():
            if isinstance(value, (list, tuple)) and len(value) == n_robots:
                value = value[robot]
            if isinstance(value, (bool, np.bool_)):
                value = int(value)
            elif isinstance(value, (float, np.floating)):
                value = round(float(value), 6)
            elif not isinstance(value, (int, np.integer)):
                raise ValueError(f"feature {name!r}: stat {key!r} = {value!r} cannot be a metrics column; make "
                                 f"it a number or a list of one number per robot ({n_robots})")
            columns[f"{name}.{key}"] = value
    return columns


def summarize(rows: list[dict], n_robots: int, *, wall_time: float, timings: dict | None = None) -> dict:
    """Per robot and team: mean total reward and tiles cleaned over the last 10 % of episodes (at least one).

    Also: episodes, env steps, wall time (s) and env steps per wall second (updates included).
    """
    episodes = sorted({r["episode"] for r in rows})
    steps = {r["episode"]: r["steps"] for r in rows}
    total_steps = int(sum(steps.values()))
    last = set(episodes[-max(1, int(np.ceil(0.1 * len(episodes)))):]) if episodes else set()
    per_robot = []
    for robot in range(n_robots):
        tail = [r for r in rows if r["robot"] == robot and r["episode"] in last]
        per_robot.append({
            "robot": robot,
            "mean_reward": float(np.mean([r["total_reward"] for r in tail])) if tail else None,
            "mean_tiles_cleaned": float(np.mean([r["tiles_cleaned"] for r in tail])) if tail else None,
        })
    team_reward = [sum(r["total_reward"] for r in rows if r["episode"] == e) for e in last]
    team_tiles = [sum(r["tiles_cleaned"] for r in rows if r["episode"] == e) for e in last]
    summary = {
        "episodes": len(episodes),
        "last_episodes_averaged": len(last),
        "env_steps": total_steps,
        "wall_time_s": round(wall_time, 2),
        "steps_per_second": round(total_steps / wall_time, 2) if wall_time > 0 else None,
        "robots": per_robot,
        "team": {"mean_reward": float(np.mean(team_reward)) if last else None,
                 "mean_tiles_cleaned": float(np.mean(team_tiles)) if last else None},
    }
    if timings:
        summary["time_s"] = {k: round(v, 2) for k, v in timings.items()}
    return summary


def _smooth(values: np.ndarray) -> tuple[np.ndarray, int]:
    """A running mean over ~5 % of the episodes, and its window."""
    window = max(1, len(values) // 20)
    return np.convolve(values, np.ones(window) / window, mode="valid"), window


def plot_run(run: RunDir, n_robots: int) -> list[Path]:
    """Writes the reference's figures (episode vs total reward, vs tiles cleaned per robot, vs cumulative steps); returns their paths."""
    from matplotlib.figure import Figure

    rows = run.read_metrics()
    if not rows:
        return []
    run.plots_dir.mkdir(parents=True, exist_ok=True)
    episodes = np.array(sorted({r["episode"] for r in rows}))
    paths = []
    for column, label in (("total_reward", "total reward"), ("tiles_cleaned", "tiles cleaned")):
        fig = Figure(figsize=(7, 4))
        ax = fig.add_subplot()
        for robot in range(n_robots):
            values = np.array([r[column] for r in rows if r["robot"] == robot], dtype=float)
            line, = ax.plot(episodes[:len(values)], values, alpha=0.3, lw=0.8)
            smooth, window = _smooth(values)
            ax.plot(episodes[window - 1:len(values)], smooth, color=line.get_color(),
                    label=f"robot {robot}" + (f" ({window}-episode mean)" if window > 1 else ""))
        ax.set_xlabel("episode")
        ax.set_ylabel(label)
        ax.legend()
        ax.grid(alpha=0.3)
        path = run.plots_dir / f"{column}.png"
        fig.savefig(path, dpi=100, bbox_inches="tight")
        paths.append(path)
    steps = np.array([next(r["steps"] for r in rows if r["episode"] == e) for e in episodes])
    fig = Figure(figsize=(7, 4))
    ax = fig.add_subplot()
    ax.plot(episodes, np.cumsum(steps))
    ax.set_xlabel("episode")
    ax.set_ylabel("cumulative env steps")
    ax.grid(alpha=0.3)
    path = run.plots_dir / "cumulative_steps.png"
    fig.savefig(path, dpi=100, bbox_inches="tight")
    paths.append(path)
    if any(r["curriculum_level"] is not None for r in rows):
        paths.append(plot_curriculum(run, rows))
    return paths


def plot_curriculum(run: RunDir, rows: list[dict]) -> Path:
    """Writes plots/curriculum.png from metrics.csv: the level per episode, the held-out success rates, the unlocks."""
    from matplotlib.figure import Figure

    first = {}
    for r in rows:
        first.setdefault(r["episode"], r)
    episodes = sorted(first)
    evaluated = [e for e in episodes if first[e]["success_rate"] is not None]
    fig = Figure(figsize=(7, 4))
    ax = fig.add_subplot()
    ax.plot(evaluated, [first[e]["success_rate"] for e in evaluated], marker="o", ms=3, label="held-out success rate")
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel("episode")
    ax.set_ylabel("held-out success rate")
    levels = ax.twinx()
    levels.step(episodes, [first[e]["curriculum_level"] for e in episodes], where="post", color="tab:orange")
    levels.set_ylabel("curriculum level (orange)")
    levels.yaxis.get_major_locator().set_params(integer=True)
    for e in episodes:
        if first[e]["unlocked"]:
            ax.axvline(e, color="tab:orange", alpha=0.4, ls="--")
    imitation = [e for e in episodes if first[e]["imitation"]]
    if imitation:
        ax.plot(imitation, [-0.03] * len(imitation), "|", color="tab:green", label="imitation episode")
    ax.legend(loc="upper left", fontsize=8)
    ax.grid(alpha=0.3)
    path = run.plots_dir / "curriculum.png"
    fig.savefig(path, dpi=100, bbox_inches="tight")
    return path
