"""A recurrent actor: sb3-contrib's RecurrentPPO (an LSTM policy), trained on tiles, judged in MuJoCo.

    python experiments/recurrent.py --seeds 3 --timesteps 400000            # train + evaluate seeds 1..3
    python experiments/recurrent.py --seeds 3 --timesteps 400000 --report   # ... and the report

The learner is sb3-contrib's ``RecurrentPPO("MlpLstmPolicy")``, one network shared by the team (the
parameter-sharing recipe): it trains on the batched tile backend through its SB3 view
(``swarm_clean.interfaces.vector.sb3_vec_env``), where every (arena, robot) is one env with its own
LSTM state. Everything but the memory is the tuned portable learner's
(``LEARNER_CONFIG``, ``experiments/results/learners/portable_shared_2robots_update_min/``): 2 robots
on the reference 10 x 10 floor, its observation (``observation: portable`` with ``compass``,
``ego_map`` and ``blocked``: IR, heading, tile, the 5 x 5 patch in the floor's and the robot's
frame, the compass in tiles, the blocked bit; 65 values), its reward table and 1000-step episodes,
64 arenas, a rollout of 128 env steps per arena (its ``update: every:128``), its PPO settings (γ,
learning rate, entropy, epochs, minibatch) and its ReLU 128 x 128 actor and critic layers, here
after an LSTM of ``LSTM_HIDDEN`` units (one for the actor, one for the critic, sb3-contrib's
default). Seed S seeds RecurrentPPO (``seed=S``: torch, the sampling) and the tile batch; torch
runs on one thread, so the same seed gives the same model and the same evaluation.

Each seed's folder ``OUT/seed_S/`` holds ``model.zip`` (the final model only), ``progress.csv``
(SB3's logger, one row per rollout, with the training episodes' figures), ``metrics.csv`` (one row
per training episode of an arena), ``timing.json`` (wall and CPU time, machine load),
``config.json`` and ``evaluation.json``. A seed with an ``evaluation.json`` is finished and skipped
on a rerun, one with a model but no evaluation is only evaluated, any other trains from its start.

Evaluation is the learners' (``experiments/learners/run.py``): in the physics, the judge, on the
unseen seeds 5000..5009, one episode each, the team's actions sampled from its policy (each robot
from its own generator, seeded from the episode's seed), through the package's harness
(``run_episode``, ``Evaluation.summary``: tiles cleaned, steps to 90 % and 100 % of the dirt,
collisions). ``RecurrentRobot`` is that policy: one per robot, each with its own LSTM state, reset
at every episode's start. It loads a model from its argument, else from ``$RECURRENT_MODEL``, else
``results/recurrent/seed_1/model.zip``; the CLI runs it beside the portable learner, whose run
gives the env its compass, ego map and blocked bit (``shared_settings``)::

    RECURRENT_MODEL=experiments/results/recurrent/seed_1/model.zip swarm-clean evaluate \\
        --policy ppo:experiments/results/learners/portable_shared_2robots_update_min/seed_200 \\
        --policy experiments/recurrent.py:RecurrentRobot --episodes 10 --seed 5000

``--lstm-hidden 0`` trains the control without memory instead: SB3's own ``PPO("MlpPolicy")`` through
the same view with the same settings and layers, judged through the package's ``PPOPolicy`` (run it
with ``--out results/recurrent/mlp_control``: the report lists such subfolders beside the study).

``--report`` evaluates random primitives on the same floors (``random.json``), reads the portable
learner's and the planners' committed evaluations, and writes ``experiments/reports/recurrent.md``.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import hashlib
import json
import os
import resource
import sys
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results" / "recurrent"
REPORT = HERE / "reports" / "recurrent.md"
LEARNER_CONFIG = HERE / "learners" / "portable_shared_2robots_update_min.yaml"
LEARNER_RESULTS = HERE / "results" / "learners" / "portable_shared_2robots_update_min"
DEFAULT_MODEL = RESULTS / "seed_1" / "model.zip"
MODEL_VARIABLE = "RECURRENT_MODEL"
EVAL_SEED, EVAL_EPISODES = 5000, 10
N_ARENAS = 64  # the portable learner's n_envs
N_STEPS = 128  # env steps per arena between updates: the portable learner's update: every:128
LSTM_HIDDEN = 128  # as wide as the layers after it
METRICS = ("tiles_cleaned", "steps_to_90", "steps_to_100", "reached_100", "collisions")


# --- the setting ----------------------------------------------------------------------------------

def learner_settings(floor: str | None = None, max_steps: int | None = None):
    """The portable learner's TrainConfig, on ``--floor RxC`` (reference dirt, no obstacles below 6 x 6)
    and ``max_steps`` when given."""
    from swarm_clean.learn.config import TrainConfig
    from swarm_clean.maps.arena import ArenaSpec

    config = TrainConfig.from_yaml(LEARNER_CONFIG)
    changes = {} if max_steps is None else {"steps": int(max_steps)}
    if floor is not None:
        rows, _, cols = floor.lower().partition("x")
        if not (rows.isdigit() and cols.isdigit()):
            raise ValueError(f"--floor={floor!r} must be ROWSxCOLS, e.g. 5x5")
        changes["arena"] = ArenaSpec.from_dict({"rows": int(rows), "cols": int(cols), "dirt": "reference",
                                                "obstacles": "reference" if min(int(rows), int(cols)) >= 6 else "none"})
    return dataclasses.replace(config, **changes)


def setting(learner, n_arenas: int, n_steps: int, lstm_hidden: int, eval_episodes: int) -> dict:
    """Everything a seed's result depends on but the seed and the budget, as stored in its config.json."""
    ppo = learner.ppo
    transitions = n_arenas * learner.robots * n_steps
    return {"learner_config": str(LEARNER_CONFIG.relative_to(ROOT)), "arena": learner.arena.to_dict(),
            "robots": learner.robots, "max_steps": learner.steps, "observation": learner.observation,
            "features": {name: getattr(learner, name) for name in ("compass", "ego_map", "blocked")},
            "reward": learner.reward.to_dict(), "n_arenas": n_arenas, "lstm_hidden": lstm_hidden,
            "ppo": {"n_steps": n_steps, "batch_size": min(ppo.batch_size, transitions), "n_epochs": ppo.n_epochs,
                    "learning_rate": ppo.learning_rate, "gamma": ppo.gamma, "gae_lambda": ppo.gae_lambda,
                    "ent_coef": ppo.ent_coef, "clip_range": ppo.clip_range, "vf_coef": ppo.vf_coef,
                    "max_grad_norm": ppo.max_grad_norm, "normalize_advantage": ppo.normalize_advantage},
            "net_arch": list(ppo.net_arch), "activation": "ReLU",
            "eval_seed": EVAL_SEED, "eval_episodes": eval_episodes}


def vec_options(learner) -> dict:
    """``sb3_vec_env``'s keyword arguments for the env the learner trains on (but arena and team size)."""
    from swarm_clean.task.features.registry import FEATURES

    settings = learner.env_settings()
    return {"observation": settings.observation, "reward": settings.reward, "max_steps": settings.max_steps,
            "patch_radius": settings.patch_radius, "perception": settings.perception, "features": settings.features,
            **{name: getattr(settings, name) for name in FEATURES}}


def judge_settings(learner):
    """The EnvSettings of the evaluation: the learner's env in the physics, the observation as the team asks."""
    return dataclasses.replace(learner.env_settings(), backend="physics", observation=None)


# --- training ------------------------------------------------------------------------------------

def _episode_figures_callback(n_robots: int, folder: Path):
    """A callback that writes every finished training episode to metrics.csv and their means to progress.csv."""
    from stable_baselines3.common.callbacks import BaseCallback

    class EpisodeFigures(BaseCallback):
        """Sums each arena's rewards over its episode; at the episode's end, one metrics.csv row."""

        def _on_training_start(self) -> None:
            self.returns = np.zeros(self.training_env.num_envs)
            self.rollout: list[dict] = []
            self.file = (folder / "metrics.csv").open("w", newline="")
            self.writer = csv.DictWriter(self.file, fieldnames=["episode", "timesteps", "arena", "steps",
                                                                "tiles_cleaned", "cleaned_fraction", "team_return"])
            self.writer.writeheader()
            self.episodes = 0

        def _on_step(self) -> bool:
            self.returns += self.locals["rewards"]
            for env in np.flatnonzero(self.locals["dones"]).tolist():
                if env % n_robots:
                    continue  # the arena's robots end together: one row, from its robot 0
                stats = self.locals["infos"][env]["episode_stats"]
                dirty = stats["dirty_initial"]
                self.episodes += 1
                row = {"episode": self.episodes, "timesteps": self.num_timesteps, "arena": env // n_robots,
                       "steps": stats["steps"], "tiles_cleaned": int(sum(stats["cleaned_per_robot"])),
                       "cleaned_fraction": 1.0 - stats["dirty_remaining"] / dirty if dirty else 1.0,
                       "team_return": float(self.returns[env:env + n_robots].sum())}
                self.writer.writerow(row)
                self.rollout.append(row)
            self.returns[np.asarray(self.locals["dones"], bool)] = 0.0
            return True

        def _on_rollout_end(self) -> None:
            self.logger.record("rollout/episodes", self.episodes)
            if self.rollout:
                for key in ("steps", "tiles_cleaned", "cleaned_fraction", "team_return"):
                    self.logger.record(f"rollout/episode_{key}_mean", float(np.mean([r[key] for r in self.rollout])))
            self.rollout = []

        def _on_training_end(self) -> None:
            self.file.close()

    return EpisodeFigures()


def train_seed(seed: int, timesteps: int, config: dict, learner, folder: Path) -> dict:
    """Trains seed ``seed`` into ``folder`` (model.zip, progress.csv, metrics.csv); returns its timing."""
    import torch
    from sb3_contrib import RecurrentPPO
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import configure

    from swarm_clean.interfaces.vector import sb3_vec_env

    torch.set_num_threads(1)
    for stale in ("progress.csv", "metrics.csv"):  # an unfinished earlier try starts afresh
        (folder / stale).unlink(missing_ok=True)
    with warnings.catch_warnings():  # SB3 notes that the batch has no render_mode; it renders nothing
        warnings.filterwarnings("ignore", message="The `render_mode` attribute")
        env = sb3_vec_env(learner.arena, learner.robots, n_arenas=config["n_arenas"], seed=seed,
                          **vec_options(learner))
    policy_kwargs = {"activation_fn": torch.nn.ReLU, "net_arch": {"pi": config["net_arch"], "vf": config["net_arch"]}}
    if config["lstm_hidden"]:
        algorithm, policy = RecurrentPPO, "MlpLstmPolicy"
        policy_kwargs["lstm_hidden_size"] = config["lstm_hidden"]
    else:  # the control without memory: SB3's own PPO through the same view, with the same settings
        algorithm, policy = PPO, "MlpPolicy"
    load, start, cpu = os.getloadavg(), time.perf_counter(), _cpu_seconds()
    try:
        model = algorithm(policy, env, seed=seed, device="cpu", verbose=0, policy_kwargs=policy_kwargs, **config["ppo"])
        model.set_logger(configure(str(folder), ["csv"]))
        model.learn(total_timesteps=timesteps, callback=_episode_figures_callback(learner.robots, folder))
        model.save(folder / "model.zip")
    finally:
        env.close()
    wall = time.perf_counter() - start
    return {"train_wall_s": wall, "train_cpu_s": _cpu_seconds() - cpu, "timesteps": int(model.num_timesteps),
            "robot_steps_per_s": model.num_timesteps / wall, "load_before": load, "load_after": os.getloadavg()}


def _cpu_seconds() -> float:
    """CPU seconds of this process (the tile batch and the learner both run in it)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    return own.ru_utime + own.ru_stime


# --- the policy the judge runs -------------------------------------------------------------------

_MODELS: dict[Path, object] = {}  # one loaded network per file, shared by the robots that act from it


def load_model(path: str | Path):
    """The RecurrentPPO saved at ``path`` (loaded once per process)."""
    from sb3_contrib import RecurrentPPO

    path = Path(path).expanduser().resolve()
    if not path.is_file():
        raise ValueError(f"recurrent model {path} not found; train one (python experiments/recurrent.py) or set "
                         f"${MODEL_VARIABLE} to a model.zip")
    if path not in _MODELS:
        model = RecurrentPPO.load(path, device="cpu")
        model.policy.set_training_mode(False)
        _MODELS[path] = model
    return _MODELS[path]


class RecurrentRobot:
    """One robot driven by a trained RecurrentPPO: observation dict -> action, with its own LSTM state.

    The state (the actor LSTM's hidden and cell vectors) starts at zero at every ``reset`` and is
    carried from one ``act`` to the next; robots sharing a network each keep their own. Actions are
    sampled from the policy (``deterministic`` takes the most likely), from a generator seeded by
    (``env_spec.seed``, ``robot_id``), so an episode replays exactly.
    """

    action_mode = "discrete"
    observation = "portable"

    def __init__(self, model_path: str | Path | None = None, *, deterministic: bool = False):
        self.model = load_model(model_path or os.environ.get(MODEL_VARIABLE) or DEFAULT_MODEL)
        self.deterministic = deterministic
        self.state = None
        self.episode_start = True
        self._generator = None

    def reset(self, robot_id: int, env_spec) -> None:
        """Zeroes the LSTM state, seeds sampling, and checks the env gives the 65 values it was trained on."""
        import torch

        from swarm_clean.task.observations import flat_entries

        expected = self.model.observation_space.shape[0]
        size = sum(int(np.prod(shape)) for _, shape, _ in flat_entries(env_spec.observation_spec))
        if env_spec.observation != self.observation or size != expected:
            raise ValueError(f"recurrent robot {robot_id} was trained on observation='portable' with compass, "
                             f"ego_map and blocked ({expected} values), the env gives {env_spec.observation!r} "
                             f"({size} values); evaluate it beside the portable learner's run "
                             f"(--policy ppo:{LEARNER_RESULTS.relative_to(ROOT)}/seed_200), whose env it takes")
        layers, _, hidden = self.model.policy.lstm_hidden_state_shape
        self.state = (torch.zeros(layers, 1, hidden), torch.zeros(layers, 1, hidden))
        self.episode_start = True
        self._generator = None
        if env_spec.seed is not None:
            seed = int(np.random.SeedSequence([int(env_spec.seed) % 2 ** 63, robot_id]).generate_state(1)[0])
            self._generator = torch.Generator().manual_seed(seed)

    def act(self, observation: dict) -> int:
        """The robot's action (0 FORWARD, 1 TURN_LEFT, 2 TURN_RIGHT); advances its LSTM state by one step."""
        import torch

        from swarm_clean.learn.trained import one_thread
        from swarm_clean.task.observations import flatten_observation

        if self.state is None:
            raise ValueError("RecurrentRobot.act before reset: call reset(robot_id, env_spec) at the episode's start")
        with torch.no_grad(), one_thread():
            features = torch.as_tensor(flatten_observation(observation)[None])
            start = torch.tensor([float(self.episode_start)])
            distribution, self.state = self.model.policy.get_distribution(features, self.state, start)
            probs = distribution.distribution.probs[0]
        self.episode_start = False
        if self.deterministic:
            return int(torch.argmax(probs))
        return int(torch.multinomial(probs, 1, generator=self._generator))


# --- evaluation ----------------------------------------------------------------------------------

def evaluate_team(make_team, settings, seeds: list[int], spec: str) -> dict:
    """The learners' evaluation.json entry (``Evaluation.summary`` with each episode's ``cleaned_share``) of
    the team ``make_team()`` on ``settings`` in the physics, one episode per seed."""
    from swarm_clean.analysis.evaluate import Evaluation, fit_team, run_episode

    team = make_team()
    settings = fit_team(settings, team, spec)
    results = [run_episode(settings.make_env(seed=seed), team, seed=seed) for seed in seeds]
    summary = Evaluation(spec=spec, settings=settings, episodes=results).summary()
    for record, episode in zip(summary["episodes"], results):
        record["cleaned_share"] = float(episode.cleaned_fraction[-1])
    return summary


def eval_seeds(config: dict) -> list[int]:
    """The evaluation episodes' seeds."""
    return [config["eval_seed"] + k for k in range(config["eval_episodes"])]


def evaluate_seed(config: dict, learner, folder: Path) -> dict:
    """The evaluation.json of the model in ``folder``: its team in the physics on the evaluation seeds."""
    import torch

    from swarm_clean.learn.trained import PPOPolicy

    torch.set_num_threads(1)
    path = folder / "model.zip"
    if config["lstm_hidden"]:
        make_team = lambda: [RecurrentRobot(path) for _ in range(learner.robots)]
    else:  # the control: the package's PPO policy, sampled and seeded per episode and robot as RecurrentRobot
        shared = PPOPolicy.from_checkpoint(path, observation=learner.observation)
        make_team = lambda: [shared.for_robot() for _ in range(learner.robots)]
    summary = evaluate_team(make_team, judge_settings(learner), eval_seeds(config),
                            "experiments/recurrent.py:RecurrentRobot")
    summary["model"] = {"path": str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path),
                        "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}
    return summary


def run_seed(seed: int, timesteps: int, config: dict, learner, out: Path) -> None:
    """Trains and evaluates one seed, or skips what is already finished."""
    from seed_folders import train_and_evaluate

    folder = out / f"seed_{seed}"
    evaluation = train_and_evaluate(folder, {"seed": seed, "timesteps": timesteps, **config}, f"{timesteps} robot-steps",
                                    lambda: train_seed(seed, timesteps, config, learner, folder),
                                    lambda: evaluate_seed(config, learner, folder), _cpu_seconds)
    if evaluation is None:
        return
    timing = json.loads((folder / "timing.json").read_text())
    team = evaluation["team"]
    print(f"seed {seed}: {team['tiles_cleaned']['mean']:.1f} tiles, 90 % after {team['steps_to_90']['mean']:.0f} "
          f"steps, {team['reached_100']:.0%} of the floors clean (train {timing.get('train_wall_s', 0):.0f} s)",
          flush=True)


# --- the report ------------------------------------------------------------------------------------

def random_evaluation(config: dict, learner, out: Path) -> dict:
    """random.json: random primitives on the evaluation floors (computed once per setting, then read)."""
    from swarm_clean.analysis.registry import load_team

    path = out / "random.json"
    if path.exists():
        stored = json.loads(path.read_text())
        if stored["config"] == config:
            return stored
    start, load = time.perf_counter(), os.getloadavg()
    summary = evaluate_team(lambda: load_team("random", learner.robots), judge_settings(learner), eval_seeds(config),
                            "random")
    stored = {"config": config, **summary, "wall_s": time.perf_counter() - start, "load_before": load,
              "load_after": os.getloadavg()}
    path.write_text(json.dumps(stored, indent=2) + "\n")
    return stored


def _per_seed(evaluations: list[dict], metric: str) -> list[float]:
    """Each evaluation's mean of ``metric`` over its episodes: one value per training seed."""
    return [float(np.mean([e["team"][metric] for e in entry["episodes"]])) for entry in evaluations]


def _per_episode(entry: dict, metric: str) -> list[float]:
    return [float(e["team"][metric]) for e in entry["episodes"]]


def plot_learning(folders: list[Path], others: list[Path], path: Path) -> None:
    """Steps per training episode against robot-steps and against wall time, one line per seed (the mean
    of the episodes that ended in each rollout); ``others`` (the kept runs' seeds) dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for folder in [*folders, *others]:
        with (folder / "progress.csv").open() as file:
            rows = [r for r in csv.DictReader(file) if r.get("rollout/episode_steps_mean")]
        kept = folder.parent.name != folders[0].parent.name
        label = f"{folder.parent.name} {folder.name}" if kept else folder.name
        episode_steps = [float(r["rollout/episode_steps_mean"]) for r in rows]
        for axis, key in zip(axes, ("time/total_timesteps", "time/time_elapsed")):
            axis.plot([float(r[key]) for r in rows], episode_steps, linestyle="--" if kept else "-",
                      linewidth=1 if kept else 1.5, label=label.replace("_", " "))
    axes[0].set_ylabel("env steps per training episode (1000: not clean)")
    axes[0].set_xlabel("robot-steps (transitions)")
    axes[1].set_xlabel("wall time (s)")
    for axis in axes:
        axis.set_yscale("log")
        axis.grid(alpha=0.3)
    axes[1].legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)


ANSWER_MARK = "(to be written from the figures above)"


def write_report(config: dict, timesteps: int, seeds: int, learner, out: Path, report: Path) -> None:
    """The study's report (markdown) with its learning-curve plot in ``out``."""
    from swarm_clean.analysis import spread

    folders = [out / f"seed_{s}" for s in range(1, seeds + 1) if (out / f"seed_{s}" / "evaluation.json").exists()]
    if not folders:
        raise SystemExit(f"no finished seed in {out}: train first")
    ours = [json.loads((f / "evaluation.json").read_text()) for f in folders]
    timings = [json.loads((f / "timing.json").read_text()) for f in folders]
    portable_files = sorted(LEARNER_RESULTS.glob("seed_*/evaluation.json"), key=lambda p: int(p.parent.name[5:]))
    portable = [json.loads(p.read_text()) for p in portable_files]
    portable_summaries = [json.loads((p.parent / "summary.json").read_text()) for p in portable_files]
    planners = json.loads((LEARNER_RESULTS / "baselines.json").read_text())
    random = random_evaluation(config, learner, out)
    link = lambda p: os.path.relpath(p, report.parent)
    others = sorted(p.parent for p in out.glob("*/seed_*/evaluation.json"))  # the kept runs' seeds
    plot_learning(folders, others, out / "learning_curve.png")
    arena = config["arena"]
    env = judge_settings(learner).replace(observation="portable").make_env(seed=0)
    dirty = int(env.task.maps.dirty_initial)
    env.close()
    floor = (f"{arena['rows']} × {arena['cols']} ({dirty} dirty tiles, dirt {arena['dirt']}, obstacles "
             f"{arena['obstacles']}; the portable learner's)")

    def fmt(values, digits=1):
        found = spread.summary(values)
        return f"{found['mean']:.{digits}f} ± {found['std']:.{digits}f}"

    def clean(entries):
        episodes = [e for entry in entries for e in entry["episodes"]]
        return f"{sum(int(e['team']['reached_100']) for e in episodes)} of {len(episodes)}"

    rows = {"**recurrent (LSTM)**": (lambda m: _per_seed(ours, m), ours, f"{len(ours)} seeds"),
            "portable learner (MLP)": (lambda m: _per_seed(portable, m), portable, f"{len(portable)} seeds"),
            "grassfire": (lambda m: _per_episode(planners["grassfire"], m), [planners["grassfire"]], "episodes"),
            "boustrophedon": (lambda m: _per_episode(planners["boustrophedon"], m), [planners["boustrophedon"]],
                              "episodes"),
            "random": (lambda m: _per_episode(random, m), [random], "episodes")}
    done = max(t["timesteps"] for t in timings)
    portable_steps = int(np.mean([s["env_steps"] for s in portable_summaries])) * learner.robots
    portable_episodes = int(np.mean([s["episodes"] for s in portable_summaries]))
    train_wall = sum(t["train_wall_s"] for t in timings)
    loads = [t[k][0] for t in timings for k in ("load_before", "load_after", "eval_load_before", "eval_load_after")]
    lines = [
        "# A recurrent actor: RecurrentPPO (LSTM) on tiles, judged in the physics",
        "",
        "Does memory help the tuned portable learner? sb3-contrib's `RecurrentPPO(\"MlpLstmPolicy\")`, one network "
        "shared by the 2 robots, each robot with its own LSTM state, trained on the batched tile backend "
        "(`sb3_vec_env`) with everything but the memory as the portable shared 2-robot learner "
        f"([{LEARNER_CONFIG.name}](../learners/{LEARNER_CONFIG.name})), then judged in MuJoCo beside it and the "
        "planners. Script: [experiments/recurrent.py](../recurrent.py); results: "
        f"[{link(out)}/]({link(folders[0] / 'evaluation.json')}) (`seed_S/`: model, progress, metrics, timing, "
        "evaluation; `random.json`).",
        "",
        "```",
        f"python experiments/recurrent.py --seeds {seeds} --timesteps {timesteps} --report",
        "```",
        "",
        "## Setting",
        "",
        f"- Floor: {floor}, {config['robots']} robots, random start "
        f"poses per episode, episodes of at most {config['max_steps']} steps (or until clean); the learner's reward "
        f"table ({', '.join(f'{k} {v:g}' for k, v in config['reward'].items() if v)}).",
        f"- Observation: the portable learner's (`observation: {config['observation']}`, "
        f"{', '.join(k for k, v in config['features'].items() if v)}: 65 values per robot).",
        f"- Network: an LSTM of {config['lstm_hidden']} units over the observation, then {config['activation']} "
        f"{' × '.join(map(str, config['net_arch']))} layers, for the actor and (its own LSTM) the critic; the "
        f"portable learner has the same layers without the LSTM.",
        f"- PPO: {config['ppo']}; {config['n_arenas']} tile arenas × {config['robots']} robots = "
        f"{config['n_arenas'] * config['robots']} envs, so a rollout is "
        f"{config['n_arenas'] * config['robots'] * config['ppo']['n_steps']} transitions (the portable learner's "
        "16 384). RecurrentPPO's minibatches are whole sequences (padded), its LSTM state carried across rollouts.",
        f"- Budget: {timesteps} robot-steps asked per seed, {done} done (= {done // config['robots']} env steps); the "
        f"portable learner had {portable_steps} robot-steps ({portable_episodes} episodes): this is "
        f"{done / portable_steps:.0%} of its budget.",
        f"- Evaluation: in MuJoCo on the unseen seeds {config['eval_seed']}–"
        f"{config['eval_seed'] + config['eval_episodes'] - 1}"
        ", one episode each, actions sampled (as the portable learner is judged); the portable learner's and the "
        f"planners' figures are read from their committed files ([seed_200/evaluation.json]"
        f"({link(LEARNER_RESULTS / 'seed_200' / 'evaluation.json')}) and the other seeds', "
        f"[baselines.json]({link(LEARNER_RESULTS / 'baselines.json')})), random's evaluated here on the same "
        "floors and seeds.",
        "",
        "## Results",
        "",
        f"Mean ± std (ddof 1) over training seeds of each seed's mean over the {config['eval_episodes']} floors; for "
        "the planners and random over the episodes. Steps count as the episode's limit when never reached.",
        "",
        f"| team | over | tiles cleaned (of {dirty}) | steps to 90 % | steps to 100 % | floors clean | collisions | "
        "steps to 90 % / grassfire's |",
        "|---|---|---|---|---|---|---|---|",
    ]
    grassfire_90 = float(np.mean(rows["grassfire"][0]("steps_to_90")))
    for name, (values, entries, over) in rows.items():
        lines.append(f"| {name} | {over} | {fmt(values('tiles_cleaned'))} | {fmt(values('steps_to_90'))} | "
                     f"{fmt(values('steps_to_100'))} | {clean(entries)} | {fmt(values('collisions'))} | "
                     f"{np.mean(values('steps_to_90')) / grassfire_90:.2f} |")
    lines += ["", "## Beyond the spread?", "",
              "`swarm_clean.analysis.spread` (Welch's two-sided test, p < 0.05): the recurrent learner's per-seed "
              "values against the portable learner's per-seed values and the per-episode values of the planners "
              "and random.", "",
              "| recurrent against | tiles cleaned: Δ | p | beyond | steps to 90 %: Δ | p | beyond |",
              "|---|---|---|---|---|---|---|"]
    for name, (values, _, _) in list(rows.items())[1:]:
        cells = []
        for metric in ("tiles_cleaned", "steps_to_90"):
            found = spread.difference(spread.summary(rows["**recurrent (LSTM)**"][0](metric)),
                                      spread.summary(values(metric)))
            cells += [f"{found['delta']:+.1f}", spread.format_p(found["welch_p"]),
                      spread.VERDICT[found["beyond_spread"]]]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += other_runs(out, rows["**recurrent (LSTM)**"][0], rows["portable learner (MLP)"][0], fmt, clean, link)
    lines += ["", "## Per seed", "",
              "| seed | tiles cleaned | steps to 90 % | floors clean | robot-steps | train wall (s) | train CPU (s) | "
              "robot-steps/s | load (1 min) at start → end | last rollout's training episodes: steps |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for folder, evaluation, timing in zip(folders, ours, timings):
        last = _last_progress(folder)
        lines.append(f"| {folder.name[5:]} | {np.mean(_per_episode(evaluation, 'tiles_cleaned')):.1f} | "
                     f"{np.mean(_per_episode(evaluation, 'steps_to_90')):.1f} | {clean([evaluation])} | "
                     f"{timing['timesteps']} | {timing['train_wall_s']:.0f} | {timing['train_cpu_s']:.0f} | "
                     f"{timing['robot_steps_per_s']:.0f} | {timing['load_before'][0]:.1f} → "
                     f"{timing['load_after'][0]:.1f} | {last} |")
    lines += ["", "## Learning curves", "",
              f"![env steps per training episode]({link(out / 'learning_curve.png')})", "",
              "From each seed's `progress.csv`: the mean length of the training episodes (on tiles) that ended in "
              "each rollout (an episode ends when the floor is clean, or at 1000 steps), against robot-steps and "
              "against wall time; the kept runs' seeds dashed.", "",
              "## Cost", "",
              f"- Training: {train_wall / 60:.1f} min of wall time for {len(folders)} seeds "
              f"({np.mean([t['robot_steps_per_s'] for t in timings]):.0f} robot-steps/s on average, one process, "
              "torch on one thread, `nice -n 5`); the portable learner's hand-written trainer did "
              f"{np.mean([s['env_steps'] * learner.robots / s['wall_time_s'] for s in portable_summaries]):.0f} "
              "robot-steps/s on the same machine (its summary.json; the load it ran at is not recorded).",
              f"- Evaluation in the physics: {sum(t['eval_wall_s'] for t in timings):.0f} s for the seeds, "
              f"{random['wall_s']:.0f} s for random.",
              f"- Machine load (`os.getloadavg()`, 1 min) at the starts and ends of training and evaluation: "
              f"{min(loads):.1f}–{max(loads):.1f} (two other sessions' jobs shared the 2 cores).",
              "", "## Does memory help?", "", ANSWER_MARK, ""]
    text = "\n".join(lines)
    previous = report.read_text() if report.exists() else ""
    if ANSWER_MARK not in previous and "## Does memory help?" in previous:  # keep the written answer
        text = text.replace(ANSWER_MARK, previous.split("## Does memory help?", 1)[1].strip())
    report.parent.mkdir(parents=True, exist_ok=True)
    report.write_text(text + ("\n" if not text.endswith("\n") else ""))
    print(f"wrote {report}")


def other_runs(out: Path, recurrent, portable, fmt, clean, link) -> list[str]:
    """A table of the other runs kept in ``out`` (the control without memory, another budget), each a folder
    of seed folders, against the study's recurrent seeds and the portable learner."""
    from swarm_clean.analysis import spread

    runs = {}
    for folder in sorted(p for p in out.iterdir() if p.is_dir() and not p.name.startswith("seed_")):
        seeds = sorted(folder.glob("seed_*/evaluation.json"))
        if seeds:
            runs[folder] = seeds
    if not runs:
        return []
    lines = ["", "## Other runs kept beside the study", "",
             "The same script with one setting changed, in subfolders of the results; `--lstm-hidden 0` is "
             "SB3's own `PPO(\"MlpPolicy\")` through the same tile view with the same settings and layers: the "
             "control that differs from the recurrent learner by the memory alone (the portable learner also "
             "differs by its trainer). Welch on steps to 90 % (per-seed values).", "",
             "| run | change | seeds | tiles cleaned | steps to 90 % | floors clean | train wall (s) per seed | "
             "against the recurrent: Δ, p | against the portable learner: Δ, p |",
             "|---|---|---|---|---|---|---|---|---|"]
    for folder, paths in runs.items():
        evaluations = [json.loads(p.read_text()) for p in paths]
        config = json.loads((paths[0].parent / "config.json").read_text())
        walls = [json.loads((p.parent / "timing.json").read_text())["train_wall_s"] for p in paths]
        change = [f"{config['timesteps']} robot-steps"]
        change.append("no LSTM (PPO, MlpPolicy)" if not config["lstm_hidden"] else f"LSTM {config['lstm_hidden']}")
        steps = _per_seed(evaluations, "steps_to_90")
        cells = []
        for other in (recurrent, portable):
            found = spread.difference(spread.summary(steps), spread.summary(other("steps_to_90")))
            cells.append(f"{found['delta']:+.1f}, {spread.format_p(found['welch_p'])}")
        lines.append(f"| [{folder.name}]({link(paths[0])}) | {'; '.join(change)} | {len(paths)} | "
                     f"{fmt(_per_seed(evaluations, 'tiles_cleaned'))} | {fmt(steps)} | {clean(evaluations)} | "
                     f"{np.mean(walls):.0f} | {cells[0]} | {cells[1]} |")
    return lines


def _last_progress(folder: Path) -> str:
    """The mean steps of the training episodes that ended in the last rollout that had one."""
    with (folder / "progress.csv").open() as file:
        rows = [r for r in csv.DictReader(file) if r.get("rollout/episode_steps_mean")]
    return f"{float(rows[-1]['rollout/episode_steps_mean']):.0f}" if rows else "–"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3, help="training seeds 1..N (default 3)")
    parser.add_argument("--timesteps", type=int, default=400_000, help="robot-steps (transitions) per seed")
    parser.add_argument("--out", type=Path, default=RESULTS,
                        help=f"results folder (default {RESULTS.relative_to(ROOT)})")
    parser.add_argument("--report", action="store_true", help="evaluate random and write the report")
    parser.add_argument("--report-file", type=Path, default=REPORT, help="where --report writes")
    parser.add_argument("--floor", help="ROWSxCOLS instead of the reference 10 x 10 floor (smoke runs)")
    parser.add_argument("--max-steps", type=int, help="steps per episode (default: the learner's 1000)")
    parser.add_argument("--n-arenas", type=int, default=N_ARENAS, help=f"tile arenas (default {N_ARENAS})")
    parser.add_argument("--n-steps", type=int, default=N_STEPS, help=f"env steps per arena per rollout ({N_STEPS})")
    parser.add_argument("--lstm-hidden", type=int, default=LSTM_HIDDEN,
                        help=f"LSTM units (default {LSTM_HIDDEN}; 0: SB3's PPO without memory, the control)")
    parser.add_argument("--eval-episodes", type=int, default=EVAL_EPISODES, help="evaluation episodes per seed")
    args = parser.parse_args(argv)
    if (args.seeds < 0 or args.timesteps < 1 or args.n_arenas < 1 or args.n_steps < 2 or args.lstm_hidden < 0
            or args.eval_episodes < 1 or (args.max_steps is not None and args.max_steps < 1)):
        parser.error("--seeds >= 0, --timesteps >= 1, --n-arenas >= 1, --n-steps >= 2, --lstm-hidden >= 0, "
                     "--eval-episodes >= 1, --max-steps >= 1")
    try:
        learner = learner_settings(args.floor, args.max_steps)
    except ValueError as error:
        parser.error(str(error))
    config = setting(learner, args.n_arenas, args.n_steps, args.lstm_hidden, args.eval_episodes)
    args.out.mkdir(parents=True, exist_ok=True)
    for seed in range(1, args.seeds + 1):
        run_seed(seed, args.timesteps, config, learner, args.out)
    if args.report:
        write_report(config, args.timesteps, args.seeds, learner, args.out, args.report_file)
    return 0


if __name__ == "__main__":
    sys.exit(main())
