"""Training runs: the config a run is made from, and the folder it writes.

A run folder holds::

    config.yaml      the resolved TrainConfig
    metrics.csv      one row per (episode, robot), flushed as each episode ends
    checkpoints/     episode_NNNNNN/ (robot_<i>.zip per robot + state.pt), written to a temp
                     folder and renamed, so a checkpoint is either complete or absent
    tensorboard/     robot_<i>/ event files
    plots/           total_reward.png, tiles_cleaned.png, cumulative_steps.png
    summary.json     per robot and team figures over the last 10 % of episodes
"""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from swarm_clean.arena import ArenaSpec
from swarm_clean.rewards import COMPONENTS, RewardConfig
from swarm_clean.task import OBSERVATIONS

METRIC_COLUMNS = ("episode", "robot", "total_reward", "tiles_cleaned", "steps", "collisions",
                  "wall_time") + COMPONENTS
UPDATE_HELP = "'episode', 'step' or 'every:N' (N env steps, N >= 1)"
CHECKPOINTS_KEPT = 2


def _check_number(owner: str, name: str, value, *, minimum=None, maximum=None, integer=False,
                  exclusive_minimum=False) -> None:
    kinds = (int, np.integer) if integer else (int, float, np.integer, np.floating)
    if isinstance(value, bool) or not isinstance(value, kinds):
        raise ValueError(f"{owner}.{name} must be {'an integer' if integer else 'a number'}, got {value!r}")
    if minimum is not None and (value <= minimum if exclusive_minimum else value < minimum):
        raise ValueError(f"{owner}.{name} must be {'>' if exclusive_minimum else '>='} {minimum}, got {value!r}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{owner}.{name} must be <= {maximum}, got {value!r}")


def _reject_unknown(owner: str, cls, values: Mapping) -> None:
    if not isinstance(values, Mapping):
        raise ValueError(f"{owner} must be a mapping of keys to values, got {values!r}")
    known = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise ValueError(f"unknown {owner} key(s) {unknown}; valid keys are {known}")


@dataclass(frozen=True)
class PPOConfig:
    """One robot's PPO hyper-parameters: the reference's (Table I), SB3's defaults for the rest."""

    learning_rate: float = 3e-4
    gamma: float = 0.99
    clip_range: float = 0.2
    ent_coef: float = 0.01
    net_arch: tuple[int, ...] = (128, 128)  # hidden layers (ReLU) of the actor and of the critic
    critic_arch: tuple[int, ...] | None = None  # the critic's own hidden layers (None: net_arch), e.g. (256, 256)
    n_epochs: int = 10
    batch_size: int = 64
    gae_lambda: float = 0.95
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    normalize_advantage: bool = True
    target_kl: float | None = None

    def __post_init__(self):
        owner = "ppo"
        _check_number(owner, "learning_rate", self.learning_rate, minimum=0, exclusive_minimum=True)
        _check_number(owner, "gamma", self.gamma, minimum=0, maximum=1)
        _check_number(owner, "clip_range", self.clip_range, minimum=0, exclusive_minimum=True)
        _check_number(owner, "ent_coef", self.ent_coef, minimum=0)
        _check_number(owner, "n_epochs", self.n_epochs, minimum=1, integer=True)
        _check_number(owner, "batch_size", self.batch_size, minimum=2, integer=True)
        _check_number(owner, "gae_lambda", self.gae_lambda, minimum=0, maximum=1)
        _check_number(owner, "vf_coef", self.vf_coef, minimum=0)
        _check_number(owner, "max_grad_norm", self.max_grad_norm, minimum=0, exclusive_minimum=True)
        if not isinstance(self.normalize_advantage, bool):
            raise ValueError(f"ppo.normalize_advantage must be true or false, got {self.normalize_advantage!r}")
        if self.target_kl is not None:
            _check_number(owner, "target_kl", self.target_kl, minimum=0, exclusive_minimum=True)
        layers = self.net_arch
        if (not isinstance(layers, (list, tuple)) or not layers
                or any(isinstance(n, bool) or not isinstance(n, int) or n < 1 for n in layers)):
            raise ValueError(f"ppo.net_arch must be a list of positive layer widths, e.g. [128, 128], got {layers!r}")
        object.__setattr__(self, "net_arch", tuple(layers))
        critic = self.critic_arch
        if critic is not None:
            if (not isinstance(critic, (list, tuple)) or not critic
                    or any(isinstance(n, bool) or not isinstance(n, int) or n < 1 for n in critic)):
                raise ValueError(f"ppo.critic_arch must be a list of positive layer widths, e.g. [256, 256], "
                                 f"or null for net_arch's, got {critic!r}")
            object.__setattr__(self, "critic_arch", tuple(critic))

    @property
    def critic_layers(self) -> tuple[int, ...]:
        """The critic's hidden layers: ``critic_arch``, else ``net_arch``."""
        return self.net_arch if self.critic_arch is None else self.critic_arch


@dataclass(frozen=True)
class EpsilonSchedule:
    """The reference's extra epsilon-greedy exploration: epsilon = max(end, start * decay**episode).

    Applied as a mixture inside each robot's policy, (1 - epsilon) * pi + epsilon * uniform, both
    when acting and in PPO's probability ratio, so the update stays on-policy (see swarm_clean.ippo).
    """

    start: float = 0.9
    end: float = 0.05
    decay: float = 0.995

    def __post_init__(self):
        for name in ("start", "end", "decay"):
            _check_number("epsilon", name, getattr(self, name), minimum=0, maximum=1)
        if self.end > self.start:
            raise ValueError(f"epsilon.end={self.end} must not exceed epsilon.start={self.start}")

    def value(self, episode: int) -> float:
        """Epsilon during ``episode`` (1-based)."""
        return max(self.end, self.start * self.decay ** (episode - 1))


def parse_update(value) -> str:
    """Normalises an update schedule ('episode', 'step', 'every:N' or {'every': N}) to its string form."""
    if isinstance(value, Mapping) and set(value) == {"every"}:
        value = f"every:{value['every']}"
    if value in ("episode", "step"):
        return value
    if isinstance(value, str) and value.startswith("every:"):
        try:
            interval = int(value.split(":", 1)[1])
        except ValueError:
            interval = 0
        if interval >= 1:
            return f"every:{interval}"
    raise ValueError(f"update={value!r} is not a schedule; use {UPDATE_HELP}")


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run is made from. The defaults are the reference's run 1.

    ``steps`` is the episode length (env steps, one primitive per robot each); ``episodes`` the
    run's total. ``update``: 'episode' (each learner updates once at the episode's end on all its
    transitions), 'step' (after every action) or 'every:N' (every N steps, and at the episode's
    end on what is left). ``comm``: None or a mapping for ``swarm_clean.comm.CommConfig``;
    ``marks``: None or a mapping for ``swarm_clean.marks.MarkConfig`` (marks on the floor).
    ``checkpoint_every``: episodes between checkpoints (one is always written at the end).
    """

    name: str = "reference_run1"
    description: str = ""
    robots: int = 1
    arena: ArenaSpec = field(default_factory=ArenaSpec)
    steps: int = 1000
    episodes: int = 300
    update: str = "episode"
    observation: str = "local"
    reward: RewardConfig = field(default_factory=RewardConfig)
    comm: dict | None = None
    marks: dict | None = None
    epsilon: EpsilonSchedule | None = field(default_factory=EpsilonSchedule)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    seed: int = 0
    checkpoint_every: int = 10

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name or "/" in self.name:
            raise ValueError(f"name must be a non-empty string without '/', got {self.name!r}")
        if not isinstance(self.description, str):
            raise ValueError(f"description must be a string, got {self.description!r}")
        _check_number("config", "robots", self.robots, minimum=1, integer=True)
        _check_number("config", "steps", self.steps, minimum=1, integer=True)
        _check_number("config", "episodes", self.episodes, minimum=1, integer=True)
        _check_number("config", "seed", self.seed, minimum=0, integer=True)
        _check_number("config", "checkpoint_every", self.checkpoint_every, minimum=1, integer=True)
        object.__setattr__(self, "update", parse_update(self.update))
        if self.observation not in OBSERVATIONS:
            raise ValueError(f"observation={self.observation!r} is not one of {list(OBSERVATIONS)}")
        for name, cls in (("arena", ArenaSpec), ("reward", RewardConfig), ("ppo", PPOConfig)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"{name} must be a {cls.__name__}, got {getattr(self, name)!r}")
        if self.epsilon is not None and not isinstance(self.epsilon, EpsilonSchedule):
            raise ValueError(f"epsilon must be an EpsilonSchedule or None, got {self.epsilon!r}")
        n_free = len(self.arena.layout().free_tiles())
        if self.robots > n_free:
            raise ValueError(f"robots={self.robots} is more than the {n_free} free tiles of the arena")
        if self.comm is not None:
            self.comm_config()  # validates the mapping
        if self.marks is not None:
            self.marks_config()

    @property
    def update_interval(self) -> int | None:
        """Env steps between updates inside an episode; None for once per episode."""
        if self.update == "episode":
            return None
        if self.update == "step":
            return 1
        return int(self.update.split(":")[1])

    def comm_config(self):
        """The ``swarm_clean.comm.CommConfig`` of ``comm``, or None when the radio is off."""
        if self.comm is None:
            return None
        from swarm_clean.comm import CommConfig

        if not isinstance(self.comm, Mapping):
            raise ValueError(f"comm must be a mapping of CommConfig keys (or null), got {self.comm!r}")
        return CommConfig.from_dict(self.comm)

    def marks_config(self):
        """The ``swarm_clean.marks.MarkConfig`` of ``marks``, or None when the floor has no marks."""
        if self.marks is None:
            return None
        from swarm_clean.marks import MarkConfig

        if not isinstance(self.marks, Mapping):
            raise ValueError(f"marks must be a mapping of MarkConfig keys (or null), got {self.marks!r}")
        return MarkConfig.from_dict(self.marks)

    def episode_seed(self, episode: int) -> int:
        """The env seed of ``episode`` (1-based): fixed by the run's seed, so a resumed run replays it."""
        return int(np.random.SeedSequence([self.seed, episode]).generate_state(1)[0])

    def make_env(self, seed: int | None = None, **overrides):
        """The multi-robot env this config trains on; keyword overrides go to ``make_env``."""
        from swarm_clean.environment import make_env

        kwargs = dict(arena=self.arena, n_robots=self.robots, observation=self.observation,
                      reward=self.reward, comm=self.comm_config(), marks=self.marks_config(),
                      max_steps=self.steps, seed=seed)
        kwargs.update(overrides)
        return make_env(**kwargs)

    def scaled(self, factor: float) -> "TrainConfig":
        """A quick-look copy: episodes, steps, the update interval and checkpoint_every times ``factor``.

        Epsilon decays per episode, so its decay is raised to 1/factor: the scaled run explores as
        the full run does over the same share of its episodes.
        """
        if isinstance(factor, bool) or not isinstance(factor, (int, float)) or not factor > 0:
            raise ValueError(f"scale must be a positive factor, got {factor!r}")
        update = self.update
        if self.update_interval not in (None, 1):
            update = f"every:{max(1, round(self.update_interval * factor))}"
        epsilon = self.epsilon
        if epsilon is not None:
            epsilon = dataclasses.replace(epsilon, decay=epsilon.decay ** (1.0 / factor))
        return dataclasses.replace(self, episodes=max(1, round(self.episodes * factor)),
                                   steps=max(1, round(self.steps * factor)), update=update, epsilon=epsilon,
                                   checkpoint_every=max(1, round(self.checkpoint_every * factor)))

    # --- (de)serialisation ------------------------------------------------------------------
    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "TrainConfig":
        """Builds a config from a mapping (e.g. parsed YAML); an unknown key or bad value is a ValueError naming it."""
        _reject_unknown("config", cls, values)
        values = dict(values)
        if "arena" in values:
            arena = values["arena"]
            if not isinstance(arena, ArenaSpec):
                _reject_unknown("arena", ArenaSpec, arena)
                values["arena"] = ArenaSpec.from_dict(arena)
        if "reward" in values and not isinstance(values["reward"], RewardConfig):
            _reject_unknown("reward", RewardConfig, values["reward"])
            values["reward"] = RewardConfig.from_dict(values["reward"])
        if "ppo" in values and not isinstance(values["ppo"], PPOConfig):
            _reject_unknown("ppo", PPOConfig, values["ppo"])
            values["ppo"] = PPOConfig(**values["ppo"])
        if values.get("epsilon") is not None and not isinstance(values["epsilon"], EpsilonSchedule):
            _reject_unknown("epsilon", EpsilonSchedule, values["epsilon"])
            values["epsilon"] = EpsilonSchedule(**values["epsilon"])
        return cls(**values)

    @classmethod
    def from_yaml(cls, path: str | os.PathLike) -> "TrainConfig":
        """Loads a YAML config file; errors name the file and the key."""
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"config file {path} does not exist")
        try:
            values = yaml.safe_load(path.read_text()) or {}
            return cls.from_dict(values)
        except yaml.YAMLError as error:
            raise ValueError(f"{path}: not valid YAML: {error}") from None
        except (ValueError, TypeError) as error:
            raise ValueError(f"{path}: {error}") from None

    def to_dict(self) -> dict[str, Any]:
        """The config as plain data (YAML friendly); ``from_dict`` reads it back."""
        return {
            "name": self.name, "description": self.description, "robots": self.robots,
            "arena": self.arena.to_dict(), "steps": self.steps, "episodes": self.episodes,
            "update": self.update, "observation": self.observation,
            "reward": dataclasses.asdict(self.reward), "comm": None if self.comm is None else dict(self.comm),
            "marks": None if self.marks is None else dict(self.marks),
            "epsilon": None if self.epsilon is None else dataclasses.asdict(self.epsilon),
            "ppo": {**dataclasses.asdict(self.ppo), "net_arch": list(self.ppo.net_arch),
                    "critic_arch": None if self.ppo.critic_arch is None else list(self.ppo.critic_arch)},
            "seed": self.seed, "checkpoint_every": self.checkpoint_every,
        }

    def to_yaml(self) -> str:
        """The config as YAML text."""
        return yaml.safe_dump(self.to_dict(), sort_keys=False)


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


class RunDir:
    """A run folder (see the module docstring for its layout)."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)

    @property
    def config_path(self) -> Path:
        return self.path / "config.yaml"

    @property
    def metrics_path(self) -> Path:
        return self.path / "metrics.csv"

    @property
    def summary_path(self) -> Path:
        return self.path / "summary.json"

    @property
    def checkpoints_dir(self) -> Path:
        return self.path / "checkpoints"

    @property
    def plots_dir(self) -> Path:
        return self.path / "plots"

    def tensorboard_dir(self, robot: int) -> Path:
        """Robot ``robot``'s TensorBoard folder."""
        return self.path / "tensorboard" / f"robot_{robot}"

    def holds_run(self) -> bool:
        """True when the folder already holds a run (a config.yaml)."""
        return self.config_path.is_file()

    def load_config(self) -> TrainConfig:
        """The run's resolved config."""
        if not self.holds_run():
            raise ValueError(f"{self.path} holds no training run (no config.yaml)")
        return TrainConfig.from_yaml(self.config_path)

    def write_config(self, config: TrainConfig) -> None:
        self.path.mkdir(parents=True, exist_ok=True)
        _atomic_write_text(self.config_path, config.to_yaml())

    # --- checkpoints ---------------------------------------------------------------------
    def checkpoints(self) -> list[Path]:
        """Complete checkpoint folders, oldest first."""
        if not self.checkpoints_dir.is_dir():
            return []
        return sorted(p for p in self.checkpoints_dir.iterdir()
                      if p.is_dir() and p.name.startswith("episode_") and p.name[8:].isdigit())

    def latest_checkpoint(self) -> Path | None:
        """The newest complete checkpoint folder, or None."""
        found = self.checkpoints()
        return found[-1] if found else None

    def robot_checkpoint(self, robot: int, checkpoint: Path | None = None) -> Path:
        """Robot ``robot``'s SB3 zip in ``checkpoint`` (default: the latest)."""
        checkpoint = checkpoint or self.latest_checkpoint()
        if checkpoint is None:
            raise ValueError(f"{self.path} has no checkpoint yet (checkpoints/episode_*/)")
        path = checkpoint / f"robot_{robot}.zip"
        if not path.is_file():
            raise ValueError(f"{checkpoint} has no checkpoint for robot {robot} ({path.name})")
        return path

    def checkpoint_path(self, episodes_done: int) -> Path:
        """The folder of the checkpoint taken after ``episodes_done`` episodes."""
        return self.checkpoints_dir / f"episode_{episodes_done:06d}"

    @staticmethod
    def checkpoint_episodes(checkpoint: Path) -> int:
        """The episodes done when ``checkpoint`` (an episode_NNNNNN folder) was taken."""
        name = Path(checkpoint).name
        if not (name.startswith("episode_") and name[8:].isdigit()):
            raise ValueError(f"{checkpoint} is not a checkpoint folder (checkpoints/episode_NNNNNN)")
        return int(name[8:])

    def write_checkpoint(self, episodes_done: int, write) -> Path:
        """Writes checkpoint ``episode_<episodes_done>`` atomically: ``write(folder)`` fills a temp folder, then it is renamed.

        Older checkpoints beyond the last ``CHECKPOINTS_KEPT`` are removed.
        """
        final = self.checkpoint_path(episodes_done)
        tmp = self.checkpoints_dir / f".{final.name}.tmp"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        write(tmp)
        if final.exists():  # re-saved after an interrupt at the same episode count
            trash = self.checkpoints_dir / f".{final.name}.old"
            shutil.rmtree(trash, ignore_errors=True)
            os.replace(final, trash)
            os.replace(tmp, final)
            shutil.rmtree(trash)
        else:
            os.replace(tmp, final)
        for old in self.checkpoints()[:-CHECKPOINTS_KEPT]:
            shutil.rmtree(old)
        return final

    # --- metrics ---------------------------------------------------------------------------
    def read_metrics(self) -> list[dict[str, float]]:
        """metrics.csv as a list of rows (numbers parsed), in file order."""
        if not self.metrics_path.is_file():
            return []
        with self.metrics_path.open(newline="") as f:
            return [{k: (int(v) if k in ("episode", "robot", "steps", "tiles_cleaned", "collisions")
                         else float(v)) for k, v in row.items()} for row in csv.DictReader(f)]

    def truncate_metrics(self, episodes_done: int) -> None:
        """Drops rows of episodes after ``episodes_done`` (run after the last checkpoint, so about to be rerun)."""
        if not self.metrics_path.is_file():
            return
        with self.metrics_path.open(newline="") as f:
            rows = [row for row in csv.DictReader(f) if int(row["episode"]) <= episodes_done]
        tmp = self.metrics_path.with_name(".metrics.csv.tmp")
        with tmp.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=METRIC_COLUMNS)
            writer.writeheader()
            writer.writerows(rows)
        os.replace(tmp, self.metrics_path)

    def open_metrics(self) -> "MetricsLog":
        """An appending writer for metrics.csv (header written when the file is new)."""
        return MetricsLog(self.metrics_path)

    # --- summary and plots ---------------------------------------------------------------------
    def write_summary(self, summary: dict) -> None:
        _atomic_write_text(self.summary_path, json.dumps(summary, indent=2) + "\n")


class MetricsLog:
    """Appends one row per (episode, robot) to metrics.csv, flushed after each episode."""

    def __init__(self, path: Path):
        new = not path.is_file() or path.stat().st_size == 0
        self._file = path.open("a", newline="")
        self._writer = csv.DictWriter(self._file, fieldnames=METRIC_COLUMNS)
        if new:
            self._writer.writeheader()
            self._file.flush()

    def write_episode(self, rows: list[dict]) -> None:
        """Writes one episode's rows and flushes them to disk."""
        self._writer.writerows(rows)
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()


def episode_rows(episode: int, stats: dict, wall_time: float) -> list[dict]:
    """The metrics rows of one finished episode, from ``task.stats()``; ``wall_time`` in s since the run began."""
    rows = []
    for robot, reward in enumerate(stats["reward_per_robot"]):
        row = {"episode": episode, "robot": robot, "total_reward": round(reward, 6),
               "tiles_cleaned": stats["cleaned_per_robot"][robot], "steps": stats["steps"],
               "collisions": stats["collisions_per_robot"][robot], "wall_time": round(wall_time, 3)}
        row.update({name: round(stats["reward_components"][name][robot], 6) for name in COMPONENTS})
        rows.append(row)
    return rows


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
    return paths
