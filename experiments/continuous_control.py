"""Continuous control: stable-baselines3's PPO on the wheels, judged in MuJoCo beside the discrete teams.

    python experiments/continuous_control.py --seeds 5 --timesteps 120000      # train + evaluate seeds 1..5
    python experiments/continuous_control.py --seeds 5 --timesteps 120000 --report   # ... and the report

The learner is SB3's own ``PPO("MlpPolicy")`` (its diagonal Gaussian policy) on
``swarm_clean/CleanWheels-v0``: one e-puck on the reference 10 x 10 floor of reference runs 1/2
(``run2_1robot_1000x600.yaml``: 32 dirty tiles, obstacles at (2, 2) and (7, 7)), reading the
package's flat observation (tile, position, heading, the 8 IR values, the 5 x 5 private-map patch)
and setting both wheel speeds every ``WHEEL_PERIOD`` simulated seconds. The action is rescaled
to [-1, 1] (``gymnasium.wrappers.RescaleAction``) so that the Gaussian's unit starting spread
covers the wheels' whole range. Training runs ``WORKERS`` worker arenas (``SubprocVecEnv``), the
episodes ``EPISODE_SECONDS`` simulated seconds long, with the reward table ``REWARD`` (why: see
the constants). Seed S seeds SB3 (``seed=S``: the policy, its sampling) and the worker arenas
(arena k resets first with seed S + k, then goes on from its own stream); torch uses one thread,
so the same seed gives the same model and the same evaluation.

Each seed's folder ``OUT/seed_S/`` holds ``model.zip`` (the final model only), ``metrics.csv``
(one row per training episode, from SB3's ``Monitor``), ``progress.csv`` (SB3's logger, one row
per update), ``evaluation.json`` and ``timing.json`` (wall and CPU time, machine load). A seed with
an ``evaluation.json`` is finished and skipped on a rerun; one with a model but no evaluation is
only evaluated; any other is trained again from its start (SB3's ``learn`` is not resumed in the
middle of a run).

Evaluation is in the physics on the unseen seeds 5000..5009, one episode each, for
``EPISODE_SECONDS`` of simulated time: the tiles cleaned and the share of the dirt cleaned against
simulated seconds, and the seconds until 90 % of the dirt is clean (``EPISODE_SECONDS`` when never).
A wheels step is one wheel period, a discrete step a whole motion primitive (about 1.4 s for the
planners): policies are compared by simulated seconds, read from the MuJoCo clock
(``physics.time()``) before every action and at the episode's end. ``--report`` also evaluates, on
the same floors and seeds, the ``braitenberg`` wheels baseline, random wheel speeds, and the
discrete teams (random primitives, grassfire, boustrophedon, the committed PPO teams of reference
runs 1 and 2) through the package's evaluator (``run_episode``, ``load_team``), then writes
``experiments/reports/continuous_control.md`` with two plots beside ``comparison.json`` in OUT.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import resource
import shutil
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results" / "continuous"
REPORT = HERE / "reports" / "continuous_control.md"
REFERENCE_CONFIG = HERE / "run2_1robot_1000x600.yaml"
EVAL_SEED, EVAL_EPISODES = 5000, 10

# 0.3 s: a tile (0.2 m) takes about 5 periods at full speed, a quarter turn in place about one, and
# the robot moves at most 4 cm between two IR readings (the IR sees 7 cm). The task holds the speeds
# for round(period / 0.1 s) control periods, so the period must be a multiple of 0.1 s.
WHEEL_PERIOD = 0.3
# 10 simulated minutes: grassfire cleans the floor in about 3, braitenberg reaches 90 % in about 9.
EPISODE_SECONDS = 600.0
# The reference table pays per step, and a wheels step is a third of a second, not a primitive:
# - step -0.03: -0.1 per simulated second, about the reference's time cost (-0.1 per ~1.4 s primitive);
# - stuck off: it pays from the 5th step on one tile, and crossing a tile takes ~5 wheel periods;
# - out_of_bounds / collision -1: paid for every period that ends touching a wall or an obstacle
#   (-3.3 per second pressed against it), not once per blocked primitive as -5 / -2 are;
# - cleaned +5 and new_tile +0.2 as in the reference: the cleaning itself is the reward.
REWARD = {"step": -0.03, "stuck": 0.0, "out_of_bounds": -1.0, "collision": -1.0, "cleaned": 5.0, "new_tile": 0.2}
WORKERS = 2  # worker arenas (processes); this machine has 2 cores
PPO_SETTINGS = {"n_steps": 1024, "batch_size": 256, "n_epochs": 10, "learning_rate": 3e-4, "gamma": 0.99,
                "gae_lambda": 0.95, "ent_coef": 0.0, "clip_range": 0.2}
DISCRETE_MAX_STEPS = 1000  # the discrete teams' own episode length (more than EPISODE_SECONDS of motion)
DISCRETE_RUNS = {"ppo run 1": HERE / "results" / "full" / "run1_1robot_1000x300",
                 "ppo run 2": HERE / "results" / "full" / "run2_1robot_1000x600"}
MEAN_ACTION_FLOORS = 3  # the mean action is judged on the first 3 evaluation floors only (a diagnostic)
TIME_GRID_STEP = 10.0  # s between the points of the stored cleaning curves
INFO_KEYS = ("tiles_cleaned", "cleaned_fraction", "sim_seconds")


# --- the setting ----------------------------------------------------------------------------------

def reference_arena() -> dict:
    """The arena of reference run 2 (rows, cols, dirt, obstacles) as a plain mapping."""
    import yaml

    return dict(yaml.safe_load(REFERENCE_CONFIG.read_text())["arena"])


def floor_arena(floor: str | None) -> dict:
    """``--floor RxC`` as an arena mapping (reference dirt; reference obstacles from 6 x 6 on), or the
    reference floor."""
    if floor is None:
        return reference_arena()
    rows, _, cols = floor.lower().partition("x")
    if not (rows.isdigit() and cols.isdigit()):
        raise ValueError(f"--floor={floor!r} must be ROWSxCOLS, e.g. 5x5")
    rows, cols = int(rows), int(cols)
    return {"rows": rows, "cols": cols, "dirt": "reference",
            "obstacles": "reference" if min(rows, cols) >= 6 else "none"}


def setting(arena: dict, episode_seconds: float, eval_episodes: int, n_steps: int, workers: int,
            log_std_init: float | None = None) -> dict:
    """Everything a seed's result depends on but the seed and the budget, as stored in its config.json."""
    policy = {} if log_std_init is None else {"policy_kwargs": {"log_std_init": float(log_std_init)}}
    return {**policy, "arena": arena, "wheel_period": WHEEL_PERIOD, "episode_seconds": float(episode_seconds),
            "episode_steps": wheel_steps(episode_seconds), "reward": REWARD, "workers": workers,
            "ppo": {**PPO_SETTINGS, "n_steps": n_steps, "batch_size": min(PPO_SETTINGS["batch_size"],
                                                                          n_steps * max(workers, 1))},
            "eval_seed": EVAL_SEED, "eval_episodes": eval_episodes, "action_scale": "[-1, 1] -> +-6.28 rad/s"}


def wheel_steps(seconds: float) -> int:
    """Wheel periods in ``seconds`` of simulated time."""
    return max(1, round(seconds / WHEEL_PERIOD))


# --- the Gymnasium env the learner trains on ---------------------------------------------------------

def make_wheels_env(arena: dict, episode_steps: int):
    """``swarm_clean/CleanWheels-v0`` on ``arena`` with this study's period and reward, actions in [-1, 1]."""
    import gymnasium
    from gymnasium.wrappers import RescaleAction

    import swarm_clean.interfaces.adapters  # noqa: F401  (registers the Gymnasium ids)

    class EpisodeFigures(gymnasium.Wrapper):
        """Adds the episode's tiles cleaned, clean share and simulated seconds to its last info."""

        def step(self, action):
            observation, reward, terminated, truncated, info = self.env.step(action)
            if "stats" in info:
                stats, dirty = info["stats"], info["stats"]["dirty_initial"]
                info = {**info, "tiles_cleaned": int(sum(stats["cleaned_per_robot"])),
                        "cleaned_fraction": 1.0 - stats["dirty_remaining"] / dirty if dirty else 1.0,
                        "sim_seconds": float(self.env.unwrapped.env.physics.time())}
            return observation, reward, terminated, truncated, info

    env = gymnasium.make("swarm_clean/CleanWheels-v0", arena=arena, reward=REWARD, wheel_period=WHEEL_PERIOD,
                         max_steps=episode_steps, disable_env_checker=True)
    return RescaleAction(EpisodeFigures(env), -1.0, 1.0)


# --- training ------------------------------------------------------------------------------------

def train_seed(seed: int, timesteps: int, config: dict, folder: Path) -> dict:
    """Trains seed ``seed`` into ``folder`` (model.zip, metrics.csv, progress.csv); returns its timing."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    torch.set_num_threads(1)
    for stale in ("monitor", "progress.csv", "metrics.csv"):  # an unfinished earlier try starts afresh
        path = folder / stale
        shutil.rmtree(path) if path.is_dir() else path.unlink(missing_ok=True)
    workers = config["workers"]
    vec_env = make_vec_env(make_wheels_env, n_envs=max(workers, 1), seed=seed,
                           env_kwargs={"arena": config["arena"], "episode_steps": config["episode_steps"]},
                           vec_env_cls=SubprocVecEnv if workers else DummyVecEnv, monitor_dir=str(folder / "monitor"),
                           monitor_kwargs={"info_keywords": INFO_KEYS})
    load, start, cpu = os.getloadavg(), time.perf_counter(), _cpu_seconds()
    try:
        model = PPO("MlpPolicy", vec_env, seed=seed, device="cpu", verbose=0, **config["ppo"],
                    policy_kwargs=config.get("policy_kwargs"))
        model.set_logger(configure(str(folder), ["csv"]))
        model.learn(total_timesteps=timesteps)
        model.save(folder / "model.zip")
    finally:
        vec_env.close()
    wall = time.perf_counter() - start
    write_metrics(folder, max(workers, 1))
    return {"train_wall_s": wall, "learner_cpu_s": _cpu_seconds() - cpu, "timesteps": int(model.num_timesteps),
            "steps_per_s": model.num_timesteps / wall, "load_before": load, "load_after": os.getloadavg()}


def _cpu_seconds() -> float:
    """CPU seconds of this process: the learner (the worker arenas run in the forkserver's children)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    return own.ru_utime + own.ru_stime


def write_metrics(folder: Path, n_envs: int) -> None:
    """metrics.csv: the Monitor rows of every worker arena, one per episode, in the order they ended.

    The arenas step in lock step, so an episode that ended at an arena's k-th step ended at the
    run's timestep n_envs x k; ties go by arena.
    """
    rows = []
    for arena in range(n_envs):
        with (folder / "monitor" / f"{arena}.monitor.csv").open() as file:
            next(file)  # Monitor's JSON header
            arena_steps = 0
            for episode, row in enumerate(csv.DictReader(file)):
                arena_steps += int(row["l"])
                rows.append({"timesteps": n_envs * arena_steps, "arena": arena, "arena_episode": episode + 1,
                             "return": float(row["r"]), "length": int(row["l"]),
                             **{key: float(row[key]) for key in INFO_KEYS}})
    rows.sort(key=lambda r: (r["timesteps"], r["arena"]))
    with (folder / "metrics.csv").open("w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=["episode", *rows[0]] if rows else ["episode"])
        writer.writeheader()
        for number, row in enumerate(rows, start=1):
            writer.writerow({"episode": number, **row})


# --- evaluation ----------------------------------------------------------------------------------

class WheelsPPO:
    """A trained wheels PPO as a package Policy: a sample of its Gaussian (or its mean), rescaled to rad/s.

    Sampling draws from torch's generator, reseeded from the episode's seed at every reset, so an
    evaluation repeats exactly.
    """

    action_mode = "wheels"
    observation = "local"

    def __init__(self, model, deterministic: bool = False):
        self.model, self.deterministic = model, deterministic

    def reset(self, robot_id: int, env_spec) -> None:
        """Reseeds torch's generator from the episode's seed."""
        import torch

        torch.manual_seed(int(env_spec.seed) * 1000 + robot_id)

    def act(self, observation: dict) -> np.ndarray:
        """[left, right] rad/s."""
        from swarm_clean.core.epuck import MAX_WHEEL_SPEED
        from swarm_clean.task.observations import flatten_observation

        action, _ = self.model.predict(flatten_observation(observation), deterministic=self.deterministic)
        return np.clip(action, -1.0, 1.0) * MAX_WHEEL_SPEED


class RandomWheels:
    """Uniform random wheel speeds, drawn afresh every wheel period from the episode's seed."""

    action_mode = "wheels"
    observation = "local"

    def reset(self, robot_id: int, env_spec) -> None:
        """Reseeds the generator from the episode's seed and the robot."""
        self._random = np.random.RandomState([int(env_spec.seed) % 2**32, robot_id])

    def act(self, observation: dict) -> np.ndarray:
        """[left, right] rad/s, each uniform in the e-puck's range."""
        from swarm_clean.core.epuck import MAX_WHEEL_SPEED

        return self._random.uniform(-MAX_WHEEL_SPEED, MAX_WHEEL_SPEED, size=2)


class Clocked:
    """Passes a policy through, noting the simulated time before each of its actions."""

    def __init__(self, policy, env):
        self.policy, self.env, self.times = policy, env, []
        self.action_mode = getattr(policy, "action_mode", "discrete")
        self.observation = getattr(policy, "observation", None)

    def reset(self, robot_id: int, env_spec) -> None:
        """Resets the policy and the clock's record."""
        self.times = []
        self.policy.reset(robot_id, env_spec)

    def act(self, observation):
        """The policy's action."""
        self.times.append(float(self.env.physics.time()))
        return self.policy.act(observation)


def timed_episode(settings, policy, seed: int, horizon: float) -> tuple[dict, object]:
    """One episode of ``policy`` on ``settings.make_env(seed)``: its record by simulated time, and the
    package evaluator's EpisodeResult (by steps)."""
    from swarm_clean.analysis.evaluate import run_episode

    env = settings.make_env(seed=seed)
    clocked = Clocked(policy, env)
    result = run_episode(env, [clocked], seed=seed)
    times = np.array(clocked.times + [float(env.physics.time())])  # times[k]: after step k (0 = reset)
    env.close()
    curve, dirty = result.cleaned_fraction, result.stats["dirty_initial"]
    within = times <= horizon + 1e-9
    reached = np.flatnonzero((curve >= 0.9 - 1e-9) & within)
    grid = np.arange(0.0, horizon + 1e-9, TIME_GRID_STEP)
    # The share clean at time t is the one after the last step that ended by t (held after the end).
    by_time = curve[np.searchsorted(times, grid + 1e-9, side="right") - 1]
    fraction = float(curve[within][-1])
    return {"seed": seed, "steps": result.steps, "sim_seconds": float(times[-1]),
            "tiles_cleaned": round(fraction * dirty), "cleaned_fraction": fraction,
            "seconds_to_90": float(times[reached[0]]) if reached.size else float(horizon),
            "reached_90": bool(reached.size), "collisions": int(sum(result.stats["collisions_per_robot"])),
            "cleaned_by_time": [float(v) for v in by_time]}, result


def evaluate_policy(make_policy, settings, seeds: list[int], horizon: float) -> dict:
    """Every seed's timed episode with a fresh policy, and the means over them."""
    episodes = [timed_episode(settings, make_policy(), seed, horizon)[0] for seed in seeds]
    return {"episodes": episodes, **means(episodes)}


def means(episodes: list[dict]) -> dict:
    """{"mean": {metric: value}} over episodes, "std" (population, as the package's evaluator)."""
    metrics = ("tiles_cleaned", "cleaned_fraction", "seconds_to_90", "reached_90", "collisions")
    return {"mean": {m: float(np.mean([e[m] for e in episodes])) for m in metrics},
            "std": {m: float(np.std([e[m] for e in episodes])) for m in metrics}}


def wheels_settings(config: dict):
    """The EnvSettings of the wheels episodes (the learner's, braitenberg's, random wheels')."""
    from swarm_clean.maps.arena import ArenaSpec
    from swarm_clean.task.rewards import RewardConfig
    from swarm_clean.task.settings import EnvSettings

    return EnvSettings(arena=ArenaSpec.from_dict(config["arena"]), action_mode="wheels", observation="local",
                       reward=RewardConfig.from_dict(REWARD), max_steps=config["episode_steps"],
                       wheel_period=WHEEL_PERIOD)


def eval_seeds(config: dict) -> list[int]:
    """The evaluation episodes' seeds."""
    return [config["eval_seed"] + k for k in range(config["eval_episodes"])]


def evaluate_seed(config: dict, folder: Path) -> dict:
    """The evaluation.json of the model in ``folder``: its sampled policy on every evaluation seed (what PPO
    optimised, as the discrete PPO teams are judged), and its mean action on the first MEAN_ACTION_FLOORS."""
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    model = PPO.load(folder / "model.zip", device="cpu")
    settings, seeds, horizon = wheels_settings(config), eval_seeds(config), config["episode_seconds"]
    sampled = evaluate_policy(lambda: WheelsPPO(model), settings, seeds, horizon)
    mean_action = evaluate_policy(lambda: WheelsPPO(model, deterministic=True), settings,
                                  seeds[:MEAN_ACTION_FLOORS], horizon)
    return {"policy": "wheels PPO, actions sampled from its Gaussian", "time_grid_s": time_grid(config),
            **sampled, "mean_action": {"policy": "wheels PPO, the Gaussian's mean (deterministic)", **mean_action}}


def time_grid(config: dict) -> list[float]:
    """The times of the stored cleaning curves, s."""
    return [float(t) for t in np.arange(0.0, config["episode_seconds"] + 1e-9, TIME_GRID_STEP)]


def run_seed(seed: int, timesteps: int, config: dict, out: Path) -> None:
    """Trains and evaluates one seed, or skips what is already finished."""
    from seed_folders import train_and_evaluate

    folder = out / f"seed_{seed}"
    evaluation = train_and_evaluate(folder, {"seed": seed, "timesteps": timesteps, **config}, f"{timesteps} steps",
                                    lambda: train_seed(seed, timesteps, config, folder),
                                    lambda: evaluate_seed(config, folder), _cpu_seconds)
    if evaluation is None:
        return
    timing = json.loads((folder / "timing.json").read_text())
    mean = evaluation["mean"]
    print(f"seed {seed}: {mean['tiles_cleaned']:.1f} tiles in {config['episode_seconds']:.0f} s, "
          f"90 % after {mean['seconds_to_90']:.0f} s (train {timing.get('train_wall_s', 0):.0f} s)", flush=True)


# --- the comparison and the report ------------------------------------------------------------------

def comparison_policies(config: dict) -> dict:
    """name -> (settings, spec or factory, kind) of every policy the learner is compared with."""
    from swarm_clean.maps.arena import ArenaSpec
    from swarm_clean.task.settings import EnvSettings

    discrete = EnvSettings(arena=ArenaSpec.from_dict(config["arena"]), action_mode="discrete",
                           observation="local", max_steps=DISCRETE_MAX_STEPS)
    wheels = wheels_settings(config)
    policies = {"braitenberg": (wheels, "braitenberg", "wheels"), "random wheels": (wheels, RandomWheels, "wheels"),
                "random": (discrete, "random", "discrete"), "grassfire": (discrete, "grassfire", "discrete"),
                "boustrophedon": (discrete, "boustrophedon", "discrete")}
    for name, run in DISCRETE_RUNS.items():
        for seed_dir in sorted(run.glob("seed_*")):
            policies[f"{name} {seed_dir.name.replace('_', ' ')}"] = (
                discrete, f"ppo:{seed_dir.relative_to(ROOT) if seed_dir.is_relative_to(ROOT) else seed_dir}",
                "discrete")
    return policies


def evaluate_comparison(config: dict, out: Path) -> dict:
    """comparison.json: every comparison policy on the evaluation seeds (computed once, then read)."""
    from swarm_clean.analysis.evaluate import Evaluation, checkpoint_sha256, evaluated_checkpoint
    from swarm_clean.analysis.registry import load_team

    path = out / "comparison.json"
    if path.exists():
        stored = json.loads(path.read_text())
        if stored["config"] == config:
            return stored
    entries, start, load = {}, time.perf_counter(), os.getloadavg()
    cwd = os.getcwd()
    os.chdir(ROOT)  # the ppo: specs are relative to the repository
    try:
        for name, (settings, spec, kind) in comparison_policies(config).items():
            factory = spec if callable(spec) else (lambda spec=spec: load_team(spec, 1)[0])
            policy_start = time.perf_counter()
            episodes, results = [], []
            for seed in eval_seeds(config):
                record, result = timed_episode(settings, factory(), seed, config["episode_seconds"])
                episodes.append(record)
                results.append(result)
            entry = {"kind": kind, "spec": spec if isinstance(spec, str) else spec.__name__,
                     "episodes": episodes, **means(episodes)}
            if isinstance(spec, str):  # the package evaluator's own record of the same episodes (by steps)
                folder = evaluated_checkpoint(spec)
                checkpoint = None if folder is None else {"path": str(folder), "sha256": checkpoint_sha256(folder)}
                evaluator = Evaluation(spec=spec, settings=settings, episodes=results, checkpoint=checkpoint).summary()
                entry["evaluator"] = {key: evaluator[key] for key in ("team", "checkpoint") if key in evaluator}
            entry["wall_s"] = time.perf_counter() - policy_start
            entries[name] = entry
            print(f"{name}: {entry['mean']['tiles_cleaned']:.1f} tiles, 90 % after "
                  f"{entry['mean']['seconds_to_90']:.0f} s ({entry['wall_s']:.0f} s)", flush=True)
    finally:
        os.chdir(cwd)
    stored = {"config": config, "time_grid_s": time_grid(config), "policies": entries,
              "wall_s": time.perf_counter() - start, "load_before": load, "load_after": os.getloadavg()}
    path.write_text(json.dumps(stored, indent=2) + "\n")
    return stored


def _seed_folders(out: Path, seeds: int) -> list[Path]:
    return [out / f"seed_{s}" for s in range(1, seeds + 1) if (out / f"seed_{s}" / "evaluation.json").exists()]


def plot_learning(folders: list[Path], path: Path) -> None:
    """Tiles cleaned and return per training episode against timesteps, one line per seed (the episodes
    that ended together averaged, then a running mean of 2 such points)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(11, 4))
    for folder in folders:
        with (folder / "metrics.csv").open() as file:
            rows = list(csv.DictReader(file))
        steps = np.array([int(r["timesteps"]) for r in rows])
        ends = np.unique(steps)  # the arenas' episodes that ended at the same timestep, averaged
        for axis, key in zip(axes, ("tiles_cleaned", "return")):
            values = np.array([float(r[key]) for r in rows])
            per_end = np.array([values[steps == end].mean() for end in ends])
            window = min(2, len(per_end))
            smooth = np.convolve(per_end, np.ones(window) / window, mode="valid")
            axis.plot(ends[window - 1:], smooth, label=folder.name.replace("_", " "))
    axes[0].set_ylabel("tiles cleaned per training episode")
    axes[1].set_ylabel("return per training episode")
    for axis in axes:
        axis.set_xlabel("timesteps (wheel periods)")
        axis.grid(alpha=0.3)
    axes[0].legend()
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)


def plot_cleaning(curves: dict[str, np.ndarray], grid: list[float], path: Path) -> None:
    """Mean share of the dirt cleaned against simulated time, one line per policy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(8, 5))
    for name, curve in curves.items():
        axis.plot(grid, curve, label=name, linewidth=2.5 if name.startswith("wheels PPO") else 1.2)
    axis.axhline(0.9, color="grey", linestyle=":", linewidth=1)
    axis.set_xlabel("simulated time (s)")
    axis.set_ylabel("share of the dirt cleaned (mean of 10 unseen floors)")
    axis.grid(alpha=0.3)
    axis.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)


def write_report(config: dict, timesteps: int, seeds: int, out: Path, report: Path) -> None:
    """The study's report (markdown) with its two plots in ``out``."""
    from swarm_clean.analysis import spread

    folders = _seed_folders(out, seeds)
    if not folders:
        raise SystemExit(f"no finished seed in {out}: train first")
    comparison = evaluate_comparison(config, out)
    seed_evals = {f.name: json.loads((f / "evaluation.json").read_text()) for f in folders}
    timings = {f.name: json.loads((f / "timing.json").read_text()) for f in folders}
    horizon = config["episode_seconds"]
    link = lambda p: os.path.relpath(p, report.parent)
    floor = (f"the reference 10 × 10 floor of runs 1/2 (`{REFERENCE_CONFIG.name}`: {_dirt_count(config)} dirty "
             "tiles, obstacles at (2, 2) and (7, 7))" if config["arena"] == reference_arena() else f"{config['arena']}")
    mean_floors = min(MEAN_ACTION_FLOORS, config["eval_episodes"])
    plot_learning(folders, out / "learning_curve.png")
    curves = {"wheels PPO (mean of seeds)": np.mean([np.mean([e["cleaned_by_time"] for e in ev["episodes"]], axis=0)
                                                     for ev in seed_evals.values()], axis=0)}
    curves.update({name: np.mean([e["cleaned_by_time"] for e in entry["episodes"]], axis=0)
                   for name, entry in comparison["policies"].items()})
    plot_cleaning(curves, comparison["time_grid_s"], out / "cleaning_curves.png")

    def per_seed(metric):  # one value per training seed: its mean over the evaluation episodes
        return spread.summary([ev["mean"][metric] for ev in seed_evals.values()])

    def per_episode(entry, metric):
        return spread.summary([e[metric] for e in entry["episodes"]])

    def group(prefix, metric):  # a discrete learner's seeds, one value each
        return spread.summary([e["mean"][metric] for n, e in comparison["policies"].items() if n.startswith(prefix)])

    def at(curve_episodes, seconds):
        index = min(round(seconds / TIME_GRID_STEP), len(comparison["time_grid_s"]) - 1)
        return float(np.mean([e["cleaned_by_time"][index] for e in curve_episodes]))

    def fmt(summary, digits=1):
        return f"{summary['mean']:.{digits}f} ± {summary['std']:.{digits}f}"

    train_wall = sum(t.get("train_wall_s", 0.0) for t in timings.values())
    eval_wall = sum(t.get("eval_wall_s", 0.0) for t in timings.values()) + comparison["wall_s"]
    loads = [t["load_before"][0] for t in timings.values() if "load_before" in t] + \
            [t["load_after"][0] for t in timings.values() if "load_after" in t]
    rate = np.mean([t["steps_per_s"] for t in timings.values() if "steps_per_s" in t])
    done = max(t.get("timesteps", timesteps) for t in timings.values())
    discrete_entries = [e for e in comparison["policies"].values() if e["kind"] == "discrete"]
    short_discrete = sum(x["sim_seconds"] < horizon - 1e-6 and x["cleaned_fraction"] < 1.0
                         for e in discrete_entries for x in e["episodes"])
    lines = [
        "# Continuous control: PPO on the wheels",
        "",
        "The testbed's first continuous-control learner: stable-baselines3's own `PPO(\"MlpPolicy\")` (its "
        "diagonal Gaussian policy) sets the e-puck's two wheel speeds every "
        f"{WHEEL_PERIOD} s of simulated time (`action_mode=\"wheels\"`, `swarm_clean/CleanWheels-v0`), trained "
        "in the MuJoCo physics and judged there beside the discrete learners and planners on the same unseen "
        "floors. Script: [experiments/continuous_control.py](../continuous_control.py); results: "
        f"[{link(out)}/]({link(out / 'comparison.json')}) (`seed_S/`: model, metrics, evaluation; "
        "`comparison.json`: the other policies' episodes).",
        "",
        "```",
        f"python experiments/continuous_control.py --seeds {seeds} --timesteps {timesteps} --report",
        "```",
        "",
        "## Setting",
        "",
        f"- Floor: {floor}, one robot, a random free start tile and heading per episode.",
        "- Observation: the package's flat vector (tile, position, heading, the 8 IR readings, the 5 × 5 "
        "private-map patch; 37 values). Action: [left, right] in [−1, 1], rescaled to ±6.28 rad/s "
        "(`RescaleAction`), held for one wheel period; SB3's Gaussian starts with σ = 1 there, i.e. "
        "noise over the whole wheel range.",
        f"- Wheel period {WHEEL_PERIOD} s: a tile takes about 5 periods at full speed, a quarter turn about one, "
        "and the robot moves at most 4 cm between two decisions (the IR reaches 7 cm). (The task holds the "
        "speeds for round(period / 0.1 s) control periods: periods that are not multiples of 0.1 s are "
        "rounded, 0.25 s gives 0.2 s.)",
        f"- Episodes: {horizon:.0f} s of simulated time = {config['episode_steps']} wheel periods (or until "
        "the floor is clean), in training and in evaluation.",
        f"- Reward per wheel period: {REWARD}. The reference table is written per primitive (~1.4 s): its "
        "`stuck` term pays from the 5th step on one tile, which in wheel periods punishes driving itself "
        "(a tile takes ~5 periods), so it is off; the step cost is −0.1 per simulated second, about the "
        "reference's per primitive; a wall or obstacle costs −1 for every period that ends in contact "
        "(−3.3 per second pressed against it) instead of −5/−2 per blocked primitive. Cleaning (+5 a "
        "tile, +0.2 a new tile) is what pays.",
        f"- PPO: {config['ppo']} (SB3's defaults otherwise: 64 × 64 tanh actor and critic, state-independent "
        f"log σ starting at 0); {config['workers']} worker arenas (`SubprocVecEnv`), "
        f"{timesteps} timesteps asked per seed, {done} done (SB3 ends with a whole rollout; "
        f"= {done * WHEEL_PERIOD / 3600:.1f} simulated hours), torch on "
        "1 thread. Seed S seeds SB3 and the arenas (S + k); the same seed gives the same model and evaluation.",
        f"- Evaluation: the {config['eval_episodes']} unseen seeds {EVAL_SEED}–{EVAL_SEED + config['eval_episodes'] - 1}"
        f", one episode each, {horizon:.0f} s of simulated time. The learner samples its actions from its "
        "Gaussian, the policy PPO optimised (torch's generator seeded from the episode's seed), as the "
        "discrete PPO teams sample from their ε-mixture; its mean action alone (deterministic) is judged on "
        f"the first {mean_floors} floors. Times are MuJoCo's clock (`physics.time()`), read before every action and at the "
        "end: a discrete step is a whole primitive (about 1.4 s for the planners), a wheels step one "
        "period, so every policy is compared by simulated seconds, not steps. Seconds to 90 % count "
        f"{horizon:.0f} s when 90 % is never reached. The discrete teams run their own episodes "
        f"({DISCRETE_MAX_STEPS} primitives, or until clean), cut at {horizon:.0f} s.",
        "- Resume: a rerun skips every seed with an `evaluation.json` and only evaluates one with a model; "
        "SB3's `learn` is not resumed in the middle of a run (an interrupted seed trains again from its start).",
        "",
        "## Results",
        "",
        f"Mean ± std; for the wheels PPO over its {len(folders)} training seeds (each seed's mean over the "
        f"{config['eval_episodes']} floors), for the policies that do not train over the episodes, for "
        "the discrete PPO runs over their committed seeds. "
        f"![share of the dirt cleaned against simulated time]({link(out / 'cleaning_curves.png')})",
        "",
        f"| policy | actions | tiles cleaned in {horizon:.0f} s (of {_dirt_count(config)}) | share at 120 s | "
        f"share at 300 s | share at {horizon:.0f} s | s to 90 % | floors at 90 % | contacts |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    all_seed_episodes = [e for ev in seed_evals.values() for e in ev["episodes"]]
    lines.append(_row("**wheels PPO**", "wheels", per_seed("tiles_cleaned"), all_seed_episodes, per_seed,
                      at, horizon, fmt))
    mean_action = {name: ev["mean_action"] for name, ev in seed_evals.items()}
    lines.append(_row(f"wheels PPO, mean action ({mean_floors} floors)", "wheels",
                      spread.summary([ev["mean"]["tiles_cleaned"] for ev in mean_action.values()]),
                      [e for ev in mean_action.values() for e in ev["episodes"]],
                      lambda m: spread.summary([ev["mean"][m] for ev in mean_action.values()]), at, horizon, fmt))
    for name, entry in comparison["policies"].items():
        lines.append(_row(name, entry["kind"], per_episode(entry, "tiles_cleaned"), entry["episodes"],
                          lambda m, entry=entry: per_episode(entry, m), at, horizon, fmt))
    lines += ["", "Contacts: the task's collision count, for wheels every period that ends touching a wall or an "
              "obstacle, for discrete teams every blocked primitive (the two do not compare). Discrete episodes "
              f"that ended before {horizon:.0f} s with dirt left (their {DISCRETE_MAX_STEPS} primitives used up): "
              f"{short_discrete} of {sum(len(e['episodes']) for e in discrete_entries)}.",
              "", f"Per training seed (sampled, each over the {config['eval_episodes']} floors; the mean action over "
              f"{mean_floors}):", "",
              f"| seed | tiles cleaned | share at {horizon:.0f} s | s to 90 % | floors at 90 % | contacts | "
              "mean action: tiles | final σ (left, right) | train wall (s) | steps/s | load (1 min) |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, ev in seed_evals.items():
        t = timings[name]
        lines.append(f"| {name.split('_')[1]} | {ev['mean']['tiles_cleaned']:.1f} | {ev['mean']['cleaned_fraction']:.3f} | "
                     f"{ev['mean']['seconds_to_90']:.0f} | {sum(e['reached_90'] for e in ev['episodes'])}/"
                     f"{len(ev['episodes'])} | {ev['mean']['collisions']:.1f} | {ev['mean_action']['mean']['tiles_cleaned']:.1f} | "
                     f"{', '.join(f'{v:.2f}' for v in _final_std(out / name))} | {t.get('train_wall_s', 0):.0f} | "
                     f"{t.get('steps_per_s', 0):.0f} | {t.get('load_before', [0])[0]:.1f} → "
                     f"{t.get('load_after', [0])[0]:.1f} |")
    lines += ["", "## Beyond the spread?", "",
              "`swarm_clean.analysis.spread` (Welch's two-sided test, p < 0.05): the wheels PPO's per-seed values "
              "against the per-episode values of the policies that do not train and the per-seed values of the "
              "discrete PPO runs. A verdict over 1 seed is n/a.", "",
              "| wheels PPO against | tiles cleaned: Δ | p | beyond | s to 90 %: Δ | p | beyond |",
              "|---|---|---|---|---|---|---|"]
    references = {"braitenberg": lambda m: per_episode(comparison["policies"]["braitenberg"], m),
                  "random wheels": lambda m: per_episode(comparison["policies"]["random wheels"], m),
                  "random (discrete)": lambda m: per_episode(comparison["policies"]["random"], m),
                  "grassfire": lambda m: per_episode(comparison["policies"]["grassfire"], m),
                  "boustrophedon": lambda m: per_episode(comparison["policies"]["boustrophedon"], m)}
    for prefix in DISCRETE_RUNS:
        if any(n.startswith(prefix) for n in comparison["policies"]):
            references[f"discrete {prefix} (its seeds)"] = lambda m, prefix=prefix: group(prefix, m)
    verdicts = {}
    for name, reference in references.items():
        cells = []
        for metric in ("tiles_cleaned", "seconds_to_90"):
            found = spread.difference(per_seed(metric), reference(metric))
            verdicts[(name, metric)] = found
            cells += [f"{found['delta']:+.1f}", spread.format_p(found["welch_p"]), spread.VERDICT[found["beyond_spread"]]]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += other_runs(out, per_seed, fmt, link)
    lines += ["", "## Learning curves", "",
              f"![tiles cleaned and return per training episode]({link(out / 'learning_curve.png')})", "",
              "From each seed's `metrics.csv` (SB3's `Monitor`: one row per training episode of "
              f"{horizon:.0f} s, its return, tiles cleaned, share of the dirt).", "",
              "## Cost", "",
              f"- Training: {train_wall / 60:.1f} min of wall time for {len(folders)} seeds "
              f"({rate:.0f} timesteps/s on average, {config['workers']} worker arenas + the learner's process on "
              f"this 2-core machine); evaluation: {eval_wall / 60:.1f} min (the seeds' and the comparison's).",
              f"- Machine load (`os.getloadavg()`, 1 min) at the starts and ends of the seeds' training: "
              f"{min(loads):.1f}–{max(loads):.1f} (another engineer's training shared the machine); at the "
              f"comparison: {comparison['load_before'][0]:.1f} → {comparison['load_after'][0]:.1f}.",
              "", "## What it learned", "", ANSWER_MARK, ""]
    text = "\n".join(lines)
    previous = report.read_text() if report.exists() else ""
    if ANSWER_MARK not in previous and "## What it learned" in previous:  # keep the written answer
        answer = previous.split("## What it learned", 1)[1].strip()
        text = text.replace(ANSWER_MARK, answer)
    report.parent.mkdir(parents=True, exist_ok=True)
    report.write_text(text)
    print(f"wrote {report}")


ANSWER_MARK = "(to be written from the figures above)"


def other_runs(out: Path, main_per_seed, fmt, link) -> list[str]:
    """A table of the other runs kept in ``out`` (a longer budget, a variant), each folder of seed
    folders, against this study's seeds."""
    from swarm_clean.analysis import spread

    runs = {}
    for folder in sorted(p for p in out.iterdir() if p.is_dir() and not p.name.startswith("seed_")):
        seeds = sorted(folder.glob("seed_*/evaluation.json"))
        if seeds:
            runs[folder] = [(s.parent, json.loads(s.read_text()), json.loads((s.parent / "config.json").read_text()))
                            for s in seeds]
    if not runs:
        return []
    lines = ["", "## Other runs kept beside the study", "",
             "The same script with one setting changed, in subfolders of the results; Welch against this "
             "study's 5 seeds (n/a for one seed).", "",
             "| run | change | seeds | tiles cleaned (sampled) | share at the end | mean action: tiles | final σ | "
             "train wall (s) per seed | against the study: Δ tiles, p |",
             "|---|---|---|---|---|---|---|---|---|"]
    for folder, seeds in runs.items():
        tiles = spread.summary([ev["mean"]["tiles_cleaned"] for _, ev, _ in seeds])
        share = spread.summary([ev["mean"]["cleaned_fraction"] for _, ev, _ in seeds])
        mean_action = spread.summary([ev["mean_action"]["mean"]["tiles_cleaned"] for _, ev, _ in seeds])
        sigma = np.mean([_final_std(path) for path, _, _ in seeds])
        walls = [json.loads((path / "timing.json").read_text()).get("train_wall_s", 0.0) for path, _, _ in seeds]
        config = seeds[0][2]
        change = [f"{config['timesteps']} timesteps"]
        if "policy_kwargs" in config:
            change.append(", ".join(f"{k} {v}" for k, v in config["policy_kwargs"].items()))
        found = spread.difference(tiles, main_per_seed("tiles_cleaned"))
        lines.append(f"| [{folder.name}]({link(seeds[0][0] / 'evaluation.json')}) | "
                     f"{'; '.join(change)} | {len(seeds)} | {fmt(tiles)} | {fmt(share, 3)} | {fmt(mean_action)} | "
                     f"{sigma:.2f} | {np.mean(walls):.0f} | {found['delta']:+.1f}, {spread.format_p(found['welch_p'])} |")
    return lines


def _final_std(folder: Path) -> list[float]:
    """The trained Gaussian's σ per wheel, in the [-1, 1] action units (1 = the whole wheel range)."""
    from stable_baselines3 import PPO

    model = PPO.load(folder / "model.zip", device="cpu")
    return [float(v) for v in model.policy.log_std.exp().detach().numpy()]


def _dirt_count(config: dict) -> int:
    """The floor's dirty tiles at the start."""
    env = wheels_settings(config).make_env(seed=0)
    count = env.task.maps.dirty_initial
    env.close()
    return int(count)


def _row(name, kind, tiles, episodes, metric, at, horizon, fmt) -> str:
    reached = sum(e["reached_90"] for e in episodes)
    return (f"| {name} | {kind} | {fmt(tiles)} | {at(episodes, 120):.3f} | {at(episodes, 300):.3f} | "
            f"{fmt(metric('cleaned_fraction'), 3)} | {fmt(metric('seconds_to_90'), 0)} | {reached}/{len(episodes)} | "
            f"{metric('collisions')['mean']:.1f} |")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5, help="training seeds 1..N (default 5)")
    parser.add_argument("--timesteps", type=int, default=120_000, help="timesteps (wheel periods) per seed")
    parser.add_argument("--out", type=Path, default=RESULTS, help=f"results folder (default {RESULTS.relative_to(ROOT)})")
    parser.add_argument("--report", action="store_true", help="evaluate the comparison policies and write the report")
    parser.add_argument("--report-file", type=Path, default=REPORT, help="where --report writes")
    parser.add_argument("--floor", help="ROWSxCOLS instead of the reference 10 x 10 floor (smoke runs)")
    parser.add_argument("--episode-seconds", type=float, default=EPISODE_SECONDS, help="simulated s per episode")
    parser.add_argument("--eval-episodes", type=int, default=EVAL_EPISODES, help="evaluation episodes per policy")
    parser.add_argument("--n-steps", type=int, default=PPO_SETTINGS["n_steps"], help="PPO rollout steps per arena")
    parser.add_argument("--workers", type=int, default=WORKERS,
                        help="worker arenas in their own processes (0: one arena in this process)")
    parser.add_argument("--log-std-init", type=float, help="the Gaussian's starting log σ (SB3's default 0)")
    args = parser.parse_args(argv)
    if args.seeds < 0 or args.timesteps < 1 or args.eval_episodes < 1 or args.n_steps < 2 or args.workers < 0:
        parser.error("--seeds >= 0, --timesteps >= 1, --eval-episodes >= 1, --n-steps >= 2, --workers >= 0")
    config = setting(floor_arena(args.floor), args.episode_seconds, args.eval_episodes, args.n_steps, args.workers,
                     args.log_std_init)
    args.out.mkdir(parents=True, exist_ok=True)
    for seed in range(1, args.seeds + 1):
        run_seed(seed, args.timesteps, config, args.out)
    if args.report:
        write_report(config, args.timesteps, args.seeds, args.out, args.report_file)
    return 0


if __name__ == "__main__":
    sys.exit(main())
