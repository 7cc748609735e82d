"""Training runs: the folder a run writes, its metrics, checkpoints, summary and plots.

The config a run is made from is ``swarm_clean.learn.config.TrainConfig`` (``TrainConfig.from_run``).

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

import contextlib
import csv
import fcntl
import json
import os
import shutil
import warnings
import zipfile
from pathlib import Path

from swarm_clean.task.rewards import COMPONENTS

# An imitation episode (swarm_clean.learn.imitation) has imitation 1 and the robot's network's
# cross-entropy and agreement with the expert; other episodes have 0 and empty cells (read as None).
IMITATION_COLUMNS = ("imitation", "imitation_loss", "expert_agreement")
# With a curriculum (swarm_clean.learn.curriculum): the room level the episode was drawn from, and on the
# episode after which the held-out rooms were evaluated, the success rate and whether it unlocked
# the next level (1); other episodes have an empty success_rate and unlocked 0; runs without a
# curriculum leave curriculum_level empty too.
CURRICULUM_COLUMNS = ("curriculum_level", "success_rate", "unlocked")
METRIC_COLUMNS = ("episode", "robot", "total_reward", "tiles_cleaned", "steps", "collisions",
                  "wall_time") + COMPONENTS + IMITATION_COLUMNS + CURRICULUM_COLUMNS
_INTEGER_COLUMNS = ("episode", "robot", "steps", "tiles_cleaned", "collisions", "imitation", "curriculum_level",
                    "unlocked")
ABSENT_VALUES = {"imitation": 0, "imitation_loss": None, "expert_agreement": None,  # also for older runs' files
           "curriculum_level": None, "success_rate": None, "unlocked": 0}
CHECKPOINTS_KEPT = 2
RUN_FILES = ("config.yaml", "metrics.csv", "summary.json", "checkpoints", "tensorboard", "plots")
LOCK_FILE = ".lock"
CHECKPOINT_STATE_KEYS = ("episodes_done", "env_steps", "wall_time", "timings", "torch_rng", "numpy_rng")


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def cached_result(path: Path, settings: dict):
    """The result stored at ``path`` by ``store_result`` under the same ``settings``; None if absent or stale.

    The experiment scripts keep one JSON file per finished condition, so a sweep stopped halfway
    resumes where it was and a change of settings recomputes instead of reusing old figures.
    """
    if not path.exists():
        return None
    cached = json.loads(path.read_text())
    return cached["result"] if cached.get("settings") == settings else None


def store_result(path: Path, settings: dict, result) -> None:
    """Writes ``result`` with the ``settings`` it was computed under, atomically (see ``cached_result``)."""
    _atomic_write_text(path, json.dumps({"settings": settings, "result": result}))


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

    def run_files(self) -> list[str]:
        """The names of the run files (config, metrics, checkpoints, …) the folder already holds."""
        return [name for name in RUN_FILES if (self.path / name).exists()]

    def claim(self, overwrite: bool = False) -> None:
        """Readies the folder for a new run: refuses one holding another run's files unless ``overwrite`` (which clears them)."""
        if self.path.exists() and not self.path.is_dir():
            raise ValueError(f"{self.path} is a file, not a run folder; choose another --out")
        found = self.run_files()
        if found and not overwrite:
            what = "already holds a run" if "config.yaml" in found else f"holds files of another run ({', '.join(found)})"
            raise ValueError(f"{self.path} {what}; pass --resume to continue it, --overwrite to clear it "
                             "and start again, or choose another --out")
        for name in found:
            target = self.path / name
            shutil.rmtree(target) if target.is_dir() else target.unlink()

    @contextlib.contextmanager
    def lock(self):
        """Holds the folder's lock file while the block runs; a second process gets a ValueError.

        The lock is an ``flock`` on ``.lock``, so a process that dies releases it.
        """
        self.path.mkdir(parents=True, exist_ok=True)
        with open(self.path / LOCK_FILE, "a+") as file:
            try:
                fcntl.flock(file, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                file.seek(0)
                holder = file.read().strip() or "another process"
                raise ValueError(f"{self.path} is in use by {holder}; wait for it to finish or stop it "
                                 "(two processes must not write one run)") from None
            file.seek(0)
            file.truncate()
            file.write(f"pid {os.getpid()}\n")
            file.flush()
            try:
                yield
            finally:
                file.truncate(0)
                fcntl.flock(file, fcntl.LOCK_UN)

    def require_run(self) -> None:
        """Raises a ValueError naming the folder unless it holds a run (its config.yaml)."""
        if not self.holds_run():
            raise ValueError(f"{self.path} holds no training run (no config.yaml)")

    def write_config(self, config) -> None:
        """Writes ``config.yaml`` atomically from a config with ``to_yaml()`` (a ``TrainConfig``)."""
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

    def checkpoint_problem(self, checkpoint: Path, n_robots: int) -> str | None:
        """What is wrong with ``checkpoint`` (a file missing, a damaged zip, an unreadable state.pt), or None."""
        for robot in range(n_robots):
            path = checkpoint / f"robot_{robot}.zip"
            if not path.is_file():
                return f"{path.name} is missing"
            try:
                with zipfile.ZipFile(path) as archive:
                    damaged = archive.testzip()
                    names = set(archive.namelist())
            except (zipfile.BadZipFile, OSError) as error:
                return f"{path.name} is not a readable zip ({error})"
            if damaged is not None:
                return f"{path.name} is damaged ({damaged} fails its checksum)"
            if not {"data", "policy.pth"} <= names:
                return f"{path.name} is not a PPO checkpoint (no data / policy.pth)"
        try:
            import torch

            state = torch.load(checkpoint / "state.pt", weights_only=False)
        except Exception as error:  # torch raises many types for a truncated or foreign file
            return f"state.pt does not load ({type(error).__name__}: {str(error).splitlines()[0] if str(error) else ''})"
        missing = [k for k in CHECKPOINT_STATE_KEYS if not isinstance(state, dict) or k not in state]
        if missing:
            return f"state.pt lacks {missing}"
        if state["episodes_done"] != self.checkpoint_episodes(checkpoint):
            return f"state.pt says {state['episodes_done']} episodes, the folder name {checkpoint.name}"
        return None

    def intact_checkpoint(self, n_robots: int) -> Path | None:
        """The newest checkpoint without a ``checkpoint_problem`` (a warning names each one skipped), or None."""
        for checkpoint in reversed(self.checkpoints()):
            problem = self.checkpoint_problem(checkpoint, n_robots)
            if problem is None:
                return checkpoint
            warnings.warn(f"{self.path}: skipping checkpoint {checkpoint.name}: {problem}", stacklevel=2)
        return None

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
        """metrics.csv as a list of rows (numbers parsed), in file order.

        A torn last row (the power went while it was written) is left out; a bad row elsewhere
        is a ValueError naming its line.
        """
        if not self.metrics_path.is_file():
            return []
        with self.metrics_path.open(newline="") as f:
            reader = csv.DictReader(f)
            raw = list(reader)
            features = [k for k in reader.fieldnames or () if k not in METRIC_COLUMNS]  # user features' stats
        rows = []
        for line, row in enumerate(raw, start=2):
            try:
                rows.append({k: ABSENT_VALUES[k] if k in ABSENT_VALUES and row.get(k, "") == "" else
                             (int(row[k]) if k in _INTEGER_COLUMNS else float(row[k])) for k in METRIC_COLUMNS}
                            | {k: float(row[k]) for k in features})
            except (KeyError, TypeError, ValueError):
                if line - 2 == len(raw) - 1:
                    break
                raise ValueError(f"{self.metrics_path}: line {line} is not a metrics row ({row!r})") from None
        return rows

    def truncate_metrics(self, episodes_done: int) -> None:
        """Keeps the rows of episodes up to ``episodes_done`` (a torn last row goes too): the episodes
        after the last checkpoint are about to be rerun."""
        if not self.metrics_path.is_file():
            return
        rows = [row for row in self.read_metrics() if row["episode"] <= episodes_done]
        tmp = self.metrics_path.with_name(".metrics.csv.tmp")
        with tmp.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=metrics_header(self.metrics_path) or METRIC_COLUMNS)
            writer.writeheader()
            writer.writerows(rows)
        os.replace(tmp, self.metrics_path)

    def open_metrics(self) -> "MetricsLog":
        """An appending writer for metrics.csv (header written when the file is new)."""
        return MetricsLog(self.metrics_path)

    # --- summary and plots ---------------------------------------------------------------------
    def write_summary(self, summary: dict) -> None:
        _atomic_write_text(self.summary_path, json.dumps(summary, indent=2) + "\n")


def metrics_header(path: Path) -> list[str] | None:
    """The columns of the metrics file ``path``; None while it has none (absent or empty)."""
    if not path.is_file() or path.stat().st_size == 0:
        return None
    with path.open(newline="") as f:
        return next(csv.reader(f))


class MetricsLog:
    """Appends one row per (episode, robot) to metrics.csv, flushed after each episode.

    The columns are ``METRIC_COLUMNS``, then those of a run's own features (``report.feature_columns``)
    as the first episode's rows give them; a new file gets its header with that first episode.
    """

    def __init__(self, path: Path):
        self._header = metrics_header(path)
        self._file = path.open("a", newline="")

    def write_episode(self, rows: list[dict]) -> None:
        """Writes one episode's rows and flushes them to disk."""
        if self._header is None:
            self._header = list(METRIC_COLUMNS) + [k for k in rows[0] if k not in METRIC_COLUMNS]
            csv.writer(self._file).writerow(self._header)
        csv.DictWriter(self._file, fieldnames=self._header).writerows(rows)
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()


