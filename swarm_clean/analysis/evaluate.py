"""The evaluation harness: run a team of policies for K seeded episodes and summarise them.

``run_episode`` plays one episode without learning and records, after every step, the share of
the initially dirty tiles that is clean, the share of free tiles visited, and the share each
robot *knows* to be clean (its private map). ``evaluate`` repeats it on seeds ``seed, seed+1,
…`` and ``compare`` does so for several policies on the same seeds.

Metrics, per episode (a run that never gets there counts as ``max_steps``):
- team: ``tiles_cleaned`` (sum over robots), ``steps_to_90`` / ``steps_to_100`` (steps until 90 %
  / all of the initially dirty tiles are clean), ``reached_100``, ``collisions`` (sum);
- robot i: its own ``tiles_cleaned`` and ``collisions``; its ``steps_to_90`` / ``steps_to_100`` /
  ``reached_100`` are when robot i's private map shows 90 % / all of the initially dirty tiles
  clean, i.e. when it knows the job is done (with one robot, or ideal radio, that is the team's).

Evaluations you can audit: ``Evaluation.summary()`` (one policy's entry of ``--json``, ``results_json``,
the demo's and ``experiments/run_all.py``'s evaluation.json) holds
- ``"team"`` ``{metric: {"mean", "std"}, …, "reached_100": fraction}`` and ``"robots"`` (one such dict
  per robot): the mean and the *population* standard deviation (ddof 0) over the episodes below;
- ``"episodes"``: one record per episode, in seed order: ``{"seed", "steps", "team": {metric: value},
  "robots": [{metric: value}, …], "features": {feature: {stat: value}}}`` (the features' figures are
  the episode's ``task.stats()`` entries beside the core ones: ``comm``, ``battery`` …);
- ``"backend"`` (``"physics"`` or ``"tiles"``), ``"version"`` (the swarm_clean package's) and, for a ``ppo:`` spec,
  ``"checkpoint": {"path", "sha256"}``: the folder evaluated and ``checkpoint_sha256`` of its files.
``audit_problems(entry)`` recomputes the means and stds from the episodes; ``swarm-clean runs check``
runs it on a run folder's evaluation.json.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import importlib.metadata
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from swarm_clean.analysis.registry import implied_settings, is_team_spec, load_team, team_requirements
from swarm_clean.learn.config import TrainConfig
from swarm_clean.maps.arena import ArenaSpec
from swarm_clean.policies.base import EnvSpec, Policy
from swarm_clean.runs.folder import RunDir
from swarm_clean.task.settings import EnvSettings
from swarm_clean.task.stats import CORE_STATS

METRICS = ("tiles_cleaned", "steps_to_90", "steps_to_100", "reached_100", "collisions")


def steps_to(curve: np.ndarray, fraction: float, max_steps: int) -> int:
    """First step at which ``curve`` reaches ``fraction``, or ``max_steps`` if it never does."""
    reached = np.flatnonzero(np.asarray(curve) >= fraction - 1e-9)
    return int(reached[0]) if reached.size else int(max_steps)


@dataclass
class EpisodeResult:
    """One episode; curves are indexed by step (0 = after reset, length steps + 1)."""

    seed: int | None
    max_steps: int
    cleaned_fraction: np.ndarray  # (steps + 1,) share of the initially dirty tiles now clean
    coverage: np.ndarray  # (steps + 1,) share of free tiles some robot has stood on
    known_clean: np.ndarray  # (steps + 1, n_robots) share each robot's map shows clean
    stats: dict  # the task's final ``stats()``

    @property
    def steps(self) -> int:
        """Steps the episode ran."""
        return len(self.cleaned_fraction) - 1

    def team_metrics(self) -> dict[str, float]:
        """The team's METRICS for this episode."""
        return {
            "tiles_cleaned": float(sum(self.stats["cleaned_per_robot"])),
            "steps_to_90": float(steps_to(self.cleaned_fraction, 0.9, self.max_steps)),
            "steps_to_100": float(steps_to(self.cleaned_fraction, 1.0, self.max_steps)),
            "reached_100": float(self.cleaned_fraction[-1] >= 1.0 - 1e-9),
            "collisions": float(sum(self.stats["collisions_per_robot"])),
        }

    def robot_metrics(self, robot: int) -> dict[str, float]:
        """Robot ``robot``'s METRICS for this episode (timings from what it knows, see module doc)."""
        known = self.known_clean[:, robot]
        return {
            "tiles_cleaned": float(self.stats["cleaned_per_robot"][robot]),
            "steps_to_90": float(steps_to(known, 0.9, self.max_steps)),
            "steps_to_100": float(steps_to(known, 1.0, self.max_steps)),
            "reached_100": float(known[-1] >= 1.0 - 1e-9),
            "collisions": float(self.stats["collisions_per_robot"][robot]),
        }

    def record(self, n_robots: int) -> dict:
        """This episode as plain data: seed, steps, team and per-robot METRICS, the features' figures."""
        return {"seed": self.seed, "steps": self.steps, "team": self.team_metrics(),
                "robots": [self.robot_metrics(r) for r in range(n_robots)],
                "features": _plain_data({k: v for k, v in self.stats.items() if k not in CORE_STATS})}


def run_episode(env, policies: Sequence[Policy], *, seed: int | None = None, max_steps: int | None = None,
                on_tick=None, tick_steps: int = 5) -> EpisodeResult:
    """Plays one episode of ``env`` with one policy per robot, no learning.

    ``seed`` reaches the policies through ``EnvSpec.seed`` (the env has its own seed). A policy
    with a ``target()`` method (the tile it heads for, or None) has it passed to the env's marks
    after every ``act`` (``Marks.intend``; "target" marks write it). The
    episode ends when the env ends it or after ``max_steps`` steps (at most ``env.max_steps``).
    ``on_tick(physics)`` is called every ``tick_steps`` physics steps (a renderer's frames).
    Raises ValueError when the team does not fit the env or a policy returns a malformed action.
    """
    policies = team_list(policies)
    _check_team(env, policies)
    max_steps = env.max_steps if max_steps is None else min(int(max_steps), env.max_steps)
    task = env.task
    maps = task.maps
    marks = task.feature("marks")

    def record():
        cleaned.append(1.0 - maps.dirty_remaining / maps.dirty_initial if maps.dirty_initial else 1.0)
        coverage.append(maps.coverage())
        known.append(maps.known_clean().tolist())

    cleaned, coverage, known = [], [], []
    timestep = env.reset()
    spec = EnvSpec.from_env(env, seed=seed)
    for robot, policy in enumerate(policies):
        policy.reset(robot, spec)
    record()
    steps = 0
    while not timestep.last() and steps < max_steps:
        actions = [policy.act(observation) for policy, observation in zip(policies, timestep.observation)]
        if marks is not None:  # "target" marks write where each planner is heading
            for robot, policy in enumerate(policies):
                if callable(getattr(policy, "target", None)):
                    marks.intend(robot, policy.target())
        timestep = env.step(_team_action(actions, policies, task.action_mode), on_tick=on_tick, tick_steps=tick_steps)
        steps += 1
        record()
    return EpisodeResult(seed=seed, max_steps=max_steps, cleaned_fraction=np.array(cleaned),
                         coverage=np.array(coverage), known_clean=np.array(known), stats=task.stats())


@dataclass
class Evaluation:
    """A team's episodes, all on the same settings; ``summary()`` is its JSON entry."""

    spec: str
    settings: EnvSettings  # the env every episode was built from (with its seed)
    episodes: list[EpisodeResult]
    checkpoint: dict | None = None  # a ppo: spec's {"path", "sha256"}: the checkpoint folder its team came from

    def summary(self) -> dict:
        """{"team": {metric: {"mean", "std"} …, "reached_100": fraction}, "robots": [{…}, …], "episodes",
        "backend", "version"[, "checkpoint"]} (see the module docstring)."""
        n_robots = self.settings.n_robots
        summary = {"team": _aggregate([e.team_metrics() for e in self.episodes]),
                   "robots": [_aggregate([e.robot_metrics(r) for e in self.episodes]) for r in range(n_robots)],
                   "episodes": [e.record(n_robots) for e in self.episodes],
                   "backend": self.settings.backend, "version": importlib.metadata.version("swarm_clean")}
        if self.checkpoint is not None:
            summary["checkpoint"] = dict(self.checkpoint)
        return summary

    def mean_curve(self, name: str = "cleaned_fraction") -> tuple[np.ndarray, np.ndarray]:
        """(mean, std) over episodes of a curve, each held at its last value up to max_steps."""
        max_steps = self.settings.max_steps
        curves = [np.pad(getattr(e, name), (0, max_steps + 1 - len(getattr(e, name))), mode="edge")
                  for e in self.episodes]
        return np.mean(curves, axis=0), np.std(curves, axis=0)


def team_list(policies) -> list[Policy]:
    """``policies`` as a list; a spec string is refused (load it with ``load_team`` first)."""
    if isinstance(policies, str):
        raise ValueError(f"policies={policies!r} is a spec; give the team itself: load_team({policies!r}, n_robots)")
    return list(policies)


def resolve_settings(spec: str, settings: EnvSettings | None = None, **changes) -> EnvSettings:
    """The settings to run ``spec`` on: ``settings`` (default: the spec's own, a PPO run's, else
    ``EnvSettings()``) with the ``changes`` that are not None (``arena``, ``n_robots``, ``comm`` …).
    """
    base = settings if settings is not None else implied_settings(spec) or EnvSettings()
    return base.replace(**changes)


def fit_team(settings: EnvSettings, team: Sequence[Policy], spec: str) -> EnvSettings:
    """``settings`` with the action mode and observation the team declares; ValueError on a clash."""
    action_mode, observation = team_requirements(team)
    if observation is not None and settings.observation not in (None, observation):
        raise ValueError(f"policy {spec!r} needs observation={observation!r}, "
                         f"but {settings.observation!r} was asked for")
    return settings.replace(action_mode=action_mode, observation=observation)


def load_fitted_team(spec: str, settings: EnvSettings, *,
                     deterministic: bool = False) -> tuple[EnvSettings, list[Policy]]:
    """The team ``spec`` for ``settings.n_robots`` robots, and the settings fitted to it (``fit_team``)."""
    team = load_team(spec, settings.n_robots, deterministic=deterministic)
    return fit_team(settings, team, spec), team


def evaluate(spec: str, *, episodes: int = 5, seed: int = 0, deterministic: bool = False,
             settings: EnvSettings | None = None, arena: ArenaSpec | None = None, n_robots: int | None = None,
             max_steps: int | None = None, **changes) -> Evaluation:
    """Runs the team ``spec`` for ``episodes`` episodes on seeds seed, seed+1, …

    Each episode gets a fresh env (``settings.make_env(seed=seed+k)``), so any two teams see the
    same start poses. The settings are ``resolve_settings``'s: ``settings`` or the spec's own, with
    ``arena``, ``n_robots``, ``max_steps`` and other EnvSettings fields (``comm``, ``reward`` …)
    given here; the action mode and observation come from what the policies declare.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    settings = resolve_settings(spec, settings, arena=arena, n_robots=n_robots, max_steps=max_steps, **changes)
    settings, team = load_fitted_team(spec, settings, deterministic=deterministic)
    folder = evaluated_checkpoint(spec)  # hashed now, beside the loading: a later change shows in runs check
    checkpoint = None if folder is None else {"path": str(folder), "sha256": checkpoint_sha256(folder)}
    results = [run_episode(settings.make_env(seed=seed + k), team, seed=seed + k) for k in range(episodes)]
    return Evaluation(spec=spec, settings=settings, episodes=results, checkpoint=checkpoint)


def evaluated_checkpoint(spec: str) -> Path | None:
    """The checkpoint folder a single ``ppo:RUN_DIR[@K]`` spec loads (``load_run``'s rule: the run's newest
    intact one), or None for any other spec."""
    spec = spec.strip()
    if not spec.startswith("ppo:") or is_team_spec(spec):
        return None
    head, sep, tail = spec[len("ppo:"):].rpartition("@")
    run = RunDir(Path(head if sep and tail.isdigit() else spec[len("ppo:"):]).expanduser())
    return run.intact_checkpoint(TrainConfig.from_run(run).robots)


def checkpoint_sha256(folder: str | Path) -> str:
    """SHA-256 over a checkpoint folder's robot_<i>.zip files (by robot) and state.pt: each file's name and bytes."""
    folder = Path(folder)
    robots = sorted(folder.glob("robot_*.zip"), key=lambda p: int(p.stem.split("_")[1]))
    digest = hashlib.sha256()
    for path in [*robots, folder / "state.pt"]:
        digest.update(path.name.encode() + b"\0")
        digest.update(path.read_bytes())
    return digest.hexdigest()


def audit_problems(entry: dict) -> list[str]:
    """What in one policy's ``summary()`` entry its "episodes" do not give back, one line each."""
    episodes = entry["episodes"]
    expected = {"team": _aggregate([e["team"] for e in episodes])}
    expected.update({f"robot {r}": _aggregate([e["robots"][r] for e in episodes])
                     for r in range(len(entry.get("robots", [])))})
    stored = {"team": entry.get("team", {})} | {f"robot {r}": s for r, s in enumerate(entry.get("robots", []))}
    problems = []
    for who, aggregate in expected.items():
        for metric, value in aggregate.items():
            for part, recomputed in ({"mean": value} if metric == "reached_100" else value).items():
                given = stored[who].get(metric)
                given = given if metric == "reached_100" else (given or {}).get(part)
                if given is None or not math.isclose(given, recomputed, rel_tol=1e-9, abs_tol=1e-9):
                    problems.append(f"{who} {metric} {part} is {given}, its {len(episodes)} episodes give "
                                    f"{recomputed}")
    return problems


def shared_settings(specs: Sequence[str]) -> EnvSettings:
    """The settings all of ``specs`` run on by default: the env the first PPO run trained in (arena,
    team size, steps, radio, marks, perception, patch radius, compass, battery, LiDAR), else
    ``EnvSettings()``. Its action mode and observation kind are left open: each team declares its own
    (``fit_team``), so a planner beside a PPO run reads the same floor through its own inputs."""
    implied = next(filter(None, (implied_settings(spec) for spec in specs)), None)
    if implied is None:
        return EnvSettings()
    return dataclasses.replace(implied, action_mode=None, observation=None)


def compare(specs: Sequence[str], *, settings: EnvSettings | None = None, **kwargs) -> dict[str, Evaluation]:
    """``evaluate`` for each spec on the same seeds and settings; keyword arguments as there.

    Without ``settings``, ``shared_settings(specs)`` apply to every spec, so every team runs on
    the same floor.
    """
    if not specs:
        raise ValueError("compare needs at least one policy spec")
    if len(set(specs)) != len(specs):
        raise ValueError(f"policy specs repeat: {list(specs)}; give each once")
    if settings is None:
        settings = shared_settings(specs)
    return {spec: evaluate(spec, settings=settings, **kwargs) for spec in specs}


# --- output ---------------------------------------------------------------------------------------

def results_json(evaluations: dict[str, Evaluation]) -> dict:
    """{POLICY_SPEC: summary} for every evaluation (the shape ``--json`` writes)."""
    return {spec: evaluation.summary() for spec, evaluation in evaluations.items()}


def write_json(evaluations: dict[str, Evaluation], path: str | Path) -> None:
    """Writes ``results_json`` to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(results_json(evaluations), indent=2) + "\n")


def write_csv(evaluations: dict[str, Evaluation], path: str | Path) -> None:
    """One row per (policy, episode, robot or "team") with the raw METRICS and the episode's steps."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as file:
        writer = csv.writer(file)
        writer.writerow(["policy", "episode", "seed", "robot", *METRICS, "steps"])
        for spec, evaluation in evaluations.items():
            for k, episode in enumerate(evaluation.episodes):
                rows = [("team", episode.team_metrics())]
                rows += [(str(r), episode.robot_metrics(r)) for r in range(evaluation.settings.n_robots)]
                for robot, metrics in rows:
                    writer.writerow([spec, k, episode.seed, robot, *(_plain(metrics[m]) for m in METRICS),
                                     episode.steps])


def format_table(evaluations: dict[str, Evaluation]) -> str:
    """A plain-text table: one line for each team and each robot, mean ± std over episodes."""
    header = ["policy", "who", "tiles cleaned", "steps to 90%", "steps to 100%", "reached 100%", "collisions"]
    lines = []
    for spec, evaluation in evaluations.items():
        summary = evaluation.summary()
        entries = [("team", summary["team"])] + [(f"robot {r}", s) for r, s in enumerate(summary["robots"])]
        for who, entry in entries:
            lines.append([spec, who, _mean_std(entry["tiles_cleaned"]), _mean_std(entry["steps_to_90"]),
                          _mean_std(entry["steps_to_100"]), f"{entry['reached_100']:.0%}",
                          _mean_std(entry["collisions"])])
    widths = [max(len(str(row[c])) for row in [header] + lines) for c in range(len(header))]
    table = "\n".join("  ".join(str(cell).ljust(w) for cell, w in zip(row, widths)).rstrip()
                      for row in [header] + lines)
    if any(e.settings.n_robots > 1 for e in evaluations.values()):
        table += ("\n(robot rows: steps until that robot's own map shows 90 % / 100 % of the dirt clean; "
                  "without a radio it rarely learns in time)")
    return table


def plot_progress(evaluations: dict[str, Evaluation], path: str | Path) -> None:
    """Saves cleaned fraction and coverage vs step (mean ± std over episodes), one line per policy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(11, 4), sharex=True)
    for spec, evaluation in evaluations.items():
        for axis, curve in zip(axes, ("cleaned_fraction", "coverage")):
            mean, std = evaluation.mean_curve(curve)
            steps = np.arange(len(mean))
            label = spec if evaluation.settings.action_mode == "discrete" else f"{spec} (0.1 s wheel steps)"
            line, = axis.plot(steps, mean, label=label)
            axis.fill_between(steps, np.clip(mean - std, 0, 1), np.clip(mean + std, 0, 1),
                              color=line.get_color(), alpha=0.2)
    some = next(iter(evaluations.values()))
    for axis, title in zip(axes, ("dirty tiles cleaned", "free tiles visited")):
        axis.set_xlabel("env step (one primitive per robot)")
        axis.set_ylabel("fraction")
        axis.set_ylim(0, 1.02)
        axis.set_title(title)
        axis.grid(alpha=0.3)
    axes[0].legend(fontsize="small")
    episodes = len(some.episodes)
    figure.suptitle(f"{some.settings.n_robots} robot(s), {episodes} episode(s) each, same seeds")
    figure.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=120)
    plt.close(figure)


# --- internals ------------------------------------------------------------------------------------

def _check_team(env, policies: list) -> None:
    if len(policies) != env.n_robots:
        raise ValueError(f"{len(policies)} policies for {env.n_robots} robots; give one per robot")
    action_mode, observation = team_requirements(policies)
    if action_mode != env.task.action_mode:
        raise ValueError(f"the policies act in {action_mode!r} mode but the env was built with "
                         f"action_mode={env.task.action_mode!r}")
    if observation is not None and observation != env.task.observation_mode:
        raise ValueError(f"the policies need observation={observation!r} but the env gives "
                         f"{env.task.observation_mode!r}")


def _team_action(actions: list, policies: list, action_mode: str) -> np.ndarray:
    checked = []
    for robot, (action, policy) in enumerate(zip(actions, policies)):
        value = np.asarray(action)
        if action_mode == "discrete":
            if value.size != 1 or not np.issubdtype(value.dtype, np.number) or value.item() not in (0, 1, 2):
                raise ValueError(f"robot {robot}'s policy {type(policy).__name__} returned {action!r}; in discrete "
                                 "mode act() must return one int: 0 FORWARD, 1 TURN_LEFT or 2 TURN_RIGHT")
            checked.append(int(value.item()))
        else:
            if value.size != 2 or not np.issubdtype(value.dtype, np.number) or not np.isfinite(value).all():
                raise ValueError(f"robot {robot}'s policy {type(policy).__name__} returned {action!r}; in wheels "
                                 "mode act() must return two finite wheel speeds [left, right] in rad/s")
            checked.append(value.astype(float).reshape(2))
    return np.array(checked)


def _aggregate(per_episode: list[dict[str, float]]) -> dict:
    out = {}
    for metric in METRICS:
        values = np.array([m[metric] for m in per_episode])
        out[metric] = float(values.mean()) if metric == "reached_100" else {
            "mean": float(values.mean()), "std": float(values.std())}
    return out


def _plain_data(value):
    """``value`` with numpy scalars and arrays, and tuples, turned into JSON's numbers and lists."""
    if isinstance(value, dict):
        return {str(k): _plain_data(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain_data(v) for v in value]
    return value.item() if isinstance(value, np.generic) else value


def _mean_std(entry: dict) -> str:
    return f"{entry['mean']:.1f} ± {entry['std']:.1f}"


def _plain(value: float):
    return int(value) if float(value).is_integer() else value
