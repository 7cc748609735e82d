"""What runs are made from: the environment's settings, PPO's hyper-parameters and a training config.

``EnvSettings`` holds every ``make_env`` argument but the seed, parsed once where the user gives
them (CLI flags, a YAML file, Python) and passed down; ``TrainConfig`` is a whole training run
(one YAML file under experiments/), and gives its ``EnvSettings``. All of them are read from plain
data with ``from_dict`` (unknown keys are a ValueError naming them) and written with ``to_dict``.
"""

from __future__ import annotations

import dataclasses
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from swarm_clean.core.plain import UniqueKeyLoader, check_number, from_mapping, to_dict
from swarm_clean.learn.curriculum import CurriculumConfig
from swarm_clean.maps import rooms
from swarm_clean.maps.arena import ArenaSpec
from swarm_clean.runs.folder import RunDir
from swarm_clean.task.environment import check_backend
from swarm_clean.task.features.registry import FEATURES, parse_feature_fields, with_feature_fields
from swarm_clean.task.rewards import RewardConfig
from swarm_clean.task.settings import EnvSettings

UPDATE_HELP = "'episode', 'step' or 'every:N' (N env steps, N >= 1)"


POLICY_TYPES = ("mlp", "multi_encoder", "cnn", "relational")


@dataclass(frozen=True)
class RelationalConfig:
    """The attention part of ``ppo.policy: relational``: MHDPA blocks over the patch's entities.

    ``width`` is every entity's size (and the pooled output's); it must divide into ``heads``.
    """

    blocks: int = 2
    heads: int = 2
    width: int = 64

    def __post_init__(self):
        owner = "ppo.relational"
        check_number(owner, "blocks", self.blocks, minimum=1, maximum=4, integer=True)
        check_number(owner, "heads", self.heads, minimum=1, integer=True)
        check_number(owner, "width", self.width, minimum=1, integer=True)
        if self.width % self.heads:
            raise ValueError(f"ppo.relational.width={self.width} must be a multiple of heads={self.heads}")


CRITICS = ("local", "central")
MAX_WORKER_ARENAS = 64  # physics: one worker process per arena
MAX_BATCHED_ARENAS = 1 << 20  # tiles: one batch (its memory is checked when it is built)


@dataclass(frozen=True)
class PPOConfig:
    """One robot's PPO hyper-parameters: the reference's (Table I), SB3's defaults for the rest.

    ``policy``: the network before the actor and critic layers (``net_arch``): "mlp" (the
    flat observation, the reference), "multi_encoder" (one encoder per kind of observation,
    ``swarm_clean.learn.encoders``), "cnn" (a CNN over the map patch plus the robot's scalar inputs) or
    "relational" (the CNN's cells as entities for ``relational``'s attention blocks); see
    ``swarm_clean.learn.networks``. ``conv_channels``: the "cnn" and "relational" CNN's 3 x 3 layers.
    ``critic``: what the critic reads, "local" (the robot's observation, as the actor: the reference)
    or "central" (MAPPO's centralised critic, Yu et al. 2022: the observation and its arena's global
    state, ``swarm_clean.task.observations.global_state``; the actor still reads the observation only,
    so the trained team acts without it). "central" needs ``backend: tiles`` and ``policy: mlp``.
    ``update_gemm``: "torch" (autograd's floats, the default) or "onednn" (the update's GEMMs on
    oneDNN: on this AMD CPU about twice MKL's FLOP/s, floats differing in the last bits; mlp only).
    """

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
    normalize_reward: bool = False  # rewards / running std of the discounted return (SB3 VecNormalize's), learn.learner
    target_kl: float | None = None
    policy: str = "mlp"  # see POLICY_TYPES and swarm_clean.learn.networks / swarm_clean.learn.encoders
    conv_channels: tuple[int, ...] = (16, 32)
    relational: RelationalConfig = field(default_factory=RelationalConfig)
    critic: str = "local"  # or "central": the critic also reads the arena's global state (MAPPO)
    update_gemm: str = "torch"  # or "onednn": the update's GEMMs on oneDNN (faster here; floats not autograd's)

    def __post_init__(self):
        owner = "ppo"
        if self.policy not in POLICY_TYPES:
            raise ValueError(f"ppo.policy={self.policy!r} is not one of {list(POLICY_TYPES)}")
        if self.critic not in CRITICS:
            raise ValueError(f"ppo.critic={self.critic!r} is not one of {list(CRITICS)}")
        if self.critic == "central" and self.policy != "mlp":
            raise ValueError(f"ppo.critic='central' runs with ppo.policy 'mlp' only (got {self.policy!r})")
        if self.update_gemm not in ("torch", "onednn"):
            raise ValueError(f"ppo.update_gemm={self.update_gemm!r} is not one of ['torch', 'onednn']")
        if self.update_gemm == "onednn" and self.policy != "mlp":
            raise ValueError(f"ppo.update_gemm='onednn' runs with ppo.policy 'mlp' only (got {self.policy!r})")
        channels = self.conv_channels
        if (not isinstance(channels, (list, tuple)) or not channels
                or any(isinstance(n, bool) or not isinstance(n, int) or n < 1 for n in channels)):
            raise ValueError(f"ppo.conv_channels must be a list of positive channel counts, e.g. [16, 32], "
                             f"got {channels!r}")
        object.__setattr__(self, "conv_channels", tuple(channels))
        if not isinstance(self.relational, RelationalConfig):
            object.__setattr__(self, "relational", from_mapping(RelationalConfig, self.relational, "ppo.relational"))
        check_number(owner, "learning_rate", self.learning_rate, minimum=0, exclusive_minimum=True)
        check_number(owner, "gamma", self.gamma, minimum=0, maximum=1)
        check_number(owner, "clip_range", self.clip_range, minimum=0, exclusive_minimum=True)
        check_number(owner, "ent_coef", self.ent_coef, minimum=0)
        check_number(owner, "n_epochs", self.n_epochs, minimum=1, integer=True)
        check_number(owner, "batch_size", self.batch_size, minimum=2, integer=True)
        check_number(owner, "gae_lambda", self.gae_lambda, minimum=0, maximum=1)
        check_number(owner, "vf_coef", self.vf_coef, minimum=0)
        check_number(owner, "max_grad_norm", self.max_grad_norm, minimum=0, exclusive_minimum=True)
        for flag in ("normalize_advantage", "normalize_reward"):
            if not isinstance(getattr(self, flag), bool):
                raise ValueError(f"ppo.{flag} must be true or false, got {getattr(self, flag)!r}")
        if self.target_kl is not None:
            check_number(owner, "target_kl", self.target_kl, minimum=0, exclusive_minimum=True)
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
    when acting and in PPO's probability ratio, so the update stays on-policy (see swarm_clean.learn.mixture).
    """

    start: float = 0.9
    end: float = 0.05
    decay: float = 0.995

    def __post_init__(self):
        for name in ("start", "end", "decay"):
            check_number("epsilon", name, getattr(self, name), minimum=0, maximum=1)
        if self.end > self.start:
            raise ValueError(f"epsilon.end={self.end} must not exceed epsilon.start={self.start}")

    def value(self, episode: int) -> float:
        """Epsilon during ``episode`` (1-based)."""
        return max(self.end, self.start * self.decay ** (episode - 1))


EXPERTS = ("grassfire", "boustrophedon", "grassfire+return", "boustrophedon+return")  # +return: needs a battery
SHARING = ("independent", "shared")


@dataclass(frozen=True)
class ImitationConfig:
    """PRIMAL-style imitation: in some episodes a planner drives and every actor clones its actions.

    The first ``episodes`` episodes are imitation episodes; after them each episode is one with
    probability ``mix`` (drawn from the run's seed and the episode number). In an imitation episode
    ``expert`` ("grassfire", "boustrophedon", or with a battery "grassfire+return" or
    "boustrophedon+return", which also go home to their base) drives every robot; afterwards each network adds
    its robots' (observation, expert action) pairs to its memory of the latest ``memory`` pairs and
    takes ``epochs`` passes of cross-entropy minibatch steps over it, with PPO's optimiser, batch
    size and gradient clipping (see ``swarm_clean.learn.imitation``). The critic is not trained on them.
    """

    expert: str = "grassfire"
    episodes: int = 10
    mix: float = 0.0
    epochs: int = 4
    memory: int = 4096

    def __post_init__(self):
        if self.expert not in EXPERTS:
            raise ValueError(f"imitation.expert={self.expert!r} is not one of {list(EXPERTS)}")
        check_number("imitation", "episodes", self.episodes, minimum=0, integer=True)
        check_number("imitation", "mix", self.mix, minimum=0, maximum=1)
        check_number("imitation", "epochs", self.epochs, minimum=1, integer=True)
        check_number("imitation", "memory", self.memory, minimum=1, integer=True)

    def is_imitation_episode(self, episode: int, seed: int) -> bool:
        """Whether ``episode`` (1-based) of a run seeded ``seed`` is driven by the expert."""
        if episode <= self.episodes:
            return True
        return self.mix > 0 and np.random.default_rng([seed, episode, 0x1417]).random() < self.mix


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
@with_feature_fields
class TrainConfig:
    """Everything a training run is made from. The defaults are the reference's run 1.

    ``steps`` is the episode length (env steps, one primitive per robot each); ``episodes`` the
    run's total. ``update``: 'episode' (each learner updates once at the episode's end on all its
    transitions), 'step' (after every action) or 'every:N' (every N steps, and at the episode's
    end on what is left). ``perception``: "cross" or "tile" (see ``swarm_clean.task.tilemaps``).
    Every built-in feature has a field of its name (``swarm_clean.task.features.registry.FEATURES``):
    ``comm`` the radio, ``compass``, ``battery`` and ``lidar`` the robot vacuum's, ``marks`` marks
    on the floor; each its config (its mapping in YAML), null or false for off. ``features``: your
    own Features by class, each 'module:Class', 'path/file.py:Class' or {class: ..., config: {...}}
    (``swarm_clean.task.features.registry.FeatureSpec``); every env of the run builds its own.
    ``checkpoint_every``: episodes between checkpoints (one is always written at the end).
    ``n_envs``: arenas each robot's learner acts in at once. Every arena runs its own episode, so
    a round of K arenas is K of the run's ``episodes`` (numbered, seeded and logged one by one,
    at the epsilon of the round's first) and an 'episode' update uses all K; 'every:N' counts env
    steps of the round (K * N transitions per learner). Checkpoints fall at round ends. With
    K > 1 each arena plays the steps between two updates in its own worker process
    (``swarm_clean.learn.rollout``; a script that trains so needs the ``if __name__ == "__main__":``
    guard), acting from a generator seeded by (seed, episode); K = 1 steps in this process.
    With ``backend: tiles`` the K arenas are one batch instead (``swarm_clean.learn.batched``,
    up to ``MAX_BATCHED_ARENAS``): stepped in lock-step in this process, acting from the run's
    generator as K = 1 does, the transitions those of K tile envs stepped together.
    ``patch_radius``: the local map patch is (2r+1) x (2r+1) tiles.
    ``curriculum``: a CurriculumConfig (or its mapping): episodes then run on generated rooms of
    the unlocked level instead of ``arena``, which then only gives the tile size
    (``swarm_clean.learn.curriculum``; needs a battery).
    ``sharing``: "independent" (one network and optimiser per robot, the reference) or "shared"
    (one for the whole team, each robot acting on its own observation). ``imitation``: an
    ``ImitationConfig`` (or its mapping) for expert-driven behaviour-cloning episodes, None for off.
    ``backend``: what the run's envs run on, "physics" (MuJoCo, the reference) or "tiles" (the same
    task on tile kinematics, ``make_env(backend="tiles")``); configs without it train on the physics.
    ``torch_threads``: the threads of the learners' updates (1, the default, is right for the
    reference's small updates; a batched tile run's large minibatches go faster on every core).
    A run is reproduced bit for bit with the same number.
    ``update_min``: the fewest transitions a learner updates on (0, the reference: every chunk,
    however short). Fewer wait for the next chunk, or at a round's end for the next round
    (``loop.play_round``), so no update is a few arenas' last steps taken with a full update's
    epochs. ``update_threads``: independent learners updated at once, one thread each (with
    ``torch_threads: 1``: the robots' updates on separate cores); the same floats as one by one.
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
    perception: str = "cross"
    epsilon: EpsilonSchedule | None = field(default_factory=EpsilonSchedule)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    seed: int = 0
    checkpoint_every: int = 10
    n_envs: int = 1
    patch_radius: int = 2
    curriculum: CurriculumConfig | None = None
    sharing: str = "independent"
    imitation: ImitationConfig | None = None
    backend: str = "physics"
    torch_threads: int = 1
    update_min: int = 0
    update_threads: int = 1

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name or "/" in self.name:
            raise ValueError(f"name must be a non-empty string without '/', got {self.name!r}")
        if not isinstance(self.description, str):
            raise ValueError(f"description must be a string, got {self.description!r}")
        check_number("config", "robots", self.robots, minimum=1, integer=True)
        check_number("config", "steps", self.steps, minimum=1, integer=True)
        check_number("config", "episodes", self.episodes, minimum=1, integer=True)
        check_number("config", "seed", self.seed, minimum=0, maximum=2 ** 32 - 1, integer=True)
        check_number("config", "checkpoint_every", self.checkpoint_every, minimum=1, integer=True)
        check_number("config", "n_envs", self.n_envs, minimum=1, integer=True,
                     maximum=MAX_BATCHED_ARENAS if self.backend == "tiles" else MAX_WORKER_ARENAS)
        object.__setattr__(self, "update", parse_update(self.update))
        for name, cls in (("arena", ArenaSpec), ("reward", RewardConfig), ("ppo", PPOConfig)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"{name} must be a {cls.__name__}, got {getattr(self, name)!r}")
        if self.epsilon is not None and not isinstance(self.epsilon, EpsilonSchedule):
            raise ValueError(f"epsilon must be an EpsilonSchedule or None, got {self.epsilon!r}")
        parse_feature_fields(self, "config")
        if self.curriculum is not None:
            if isinstance(self.curriculum, Mapping):
                object.__setattr__(self, "curriculum", CurriculumConfig.from_dict(self.curriculum))
            if not isinstance(self.curriculum, CurriculumConfig):
                raise ValueError(f"curriculum must be a mapping of CurriculumConfig fields, got {self.curriculum!r}")
            if self.battery is None:
                raise ValueError("curriculum needs a battery (its success is a return to the base): add battery: {}")
        check_backend("config", self.backend, "discrete")
        check_number("config", "torch_threads", self.torch_threads, minimum=1, maximum=256, integer=True)
        check_number("config", "update_min", self.update_min, minimum=0, integer=True)
        check_number("config", "update_threads", self.update_threads, minimum=1, maximum=256, integer=True)
        if self.sharing not in SHARING:
            raise ValueError(f"sharing={self.sharing!r} is not one of {list(SHARING)}")
        if self.imitation is not None and not isinstance(self.imitation, ImitationConfig):
            object.__setattr__(self, "imitation", from_mapping(ImitationConfig, self.imitation, "imitation"))
        if self.imitation is not None and self.observation == "paper":
            raise ValueError(f"imitation's experts plan on the private map, which only observations 'local' and "
                             f"'portable' give (got {self.observation!r})")
        if self.imitation is not None and self.imitation.expert.endswith("+return") and self.battery is None:
            raise ValueError(f"imitation.expert={self.imitation.expert!r} goes home on its battery: add battery: {{}} "
                             "(or use a plain expert)")
        self.env_settings()  # checks the observation and that the robots fit the arena
        if self.ppo.critic == "central" and (self.backend != "tiles" or self.curriculum is not None):
            raise ValueError("ppo.critic='central' reads each arena's global state, which the batched tile trainer "
                             "gives: set backend: tiles (without a curriculum), or ppo.critic: local")
        if self.ppo.policy in ("cnn", "relational") and self.observation == "paper":
            raise ValueError(f"ppo.policy={self.ppo.policy!r} reads the robot's map patch, which only "
                             f"observations 'local' and 'portable' give (got {self.observation!r}); use "
                             "ppo.policy 'mlp'")

    @property
    def update_interval(self) -> int | None:
        """Env steps between updates inside an episode; None for once per episode."""
        if self.update == "episode":
            return None
        if self.update == "step":
            return 1
        return int(self.update.split(":")[1])

    def episode_seed(self, episode: int) -> int:
        """The env seed of ``episode`` (1-based): fixed by the run's seed, so a resumed run replays it."""
        return int(np.random.SeedSequence([self.seed, episode]).generate_state(1)[0])

    def env_settings(self) -> EnvSettings:
        """The settings of the env this config trains on (discrete actions)."""
        arena = self.arena
        if self.curriculum is not None:  # the first level's first room; episodes draw their own
            arena = rooms.generate(self.curriculum.levels[0], 0, bases=self.robots, tile_size=self.arena.tile_size)
        return EnvSettings(arena=arena, n_robots=self.robots, action_mode="discrete",
                           observation=self.observation, reward=self.reward, max_steps=self.steps,
                           perception=self.perception, patch_radius=self.patch_radius, features=self.features,
                           backend=self.backend,
                           **{name: getattr(self, name) for name in FEATURES})

    def make_env(self, seed: int | None = None, **overrides):
        """The multi-robot env this config trains on; ``overrides`` replace EnvSettings fields
        (e.g. ``max_steps``) or go to ``make_env`` (``start_poses``, ``motion``)."""
        names = {f.name for f in dataclasses.fields(EnvSettings)}
        settings = dataclasses.replace(self.env_settings(), **{k: v for k, v in overrides.items() if k in names})
        return settings.make_env(seed=seed, **{k: v for k, v in overrides.items() if k not in names})

    def scaled(self, factor: float) -> "TrainConfig":
        """A quick-look copy: episodes, steps, the update interval and checkpoint_every times ``factor``.

        Epsilon decays per episode, so its decay is raised to 1/factor: the scaled run explores as
        the full run does over the same share of its episodes.
        """
        check_number("scale", "factor", factor, minimum=0, exclusive_minimum=True, maximum=1000)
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
        return from_mapping(
            cls, values, "config", arena=ArenaSpec.from_dict, reward=RewardConfig.from_dict,
            ppo=lambda v: from_mapping(PPOConfig, v, "ppo"),
            curriculum=lambda v: None if v is None else CurriculumConfig.from_dict(v),
            epsilon=lambda v: None if v is None else from_mapping(EpsilonSchedule, v, "epsilon"))

    @classmethod
    def from_run(cls, run: "RunDir | str | os.PathLike") -> "TrainConfig":
        """The resolved config of a run folder (its ``config.yaml``)."""
        run = run if isinstance(run, RunDir) else RunDir(run)
        run.require_run()
        return cls.from_yaml(run.config_path)

    @classmethod
    def from_yaml(cls, path: str | os.PathLike) -> "TrainConfig":
        """Loads a YAML config file; errors name the file and the key."""
        path = Path(path)
        if path.is_dir():
            raise ValueError(f"config file {path} is a folder; give the YAML file inside it (e.g. {path}/config.yaml)")
        if not path.is_file():
            raise ValueError(f"config file {path} does not exist")
        try:
            values = yaml.load(path.read_text(), Loader=UniqueKeyLoader)
            if values is None:
                warnings.warn(f"{path} is empty: the run uses the defaults (the reference's run 1)", stacklevel=2)
            return cls.from_dict(values or {})
        except yaml.YAMLError as error:
            mark = getattr(error, "problem_mark", None)
            where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
            problem = " ".join(str(getattr(error, "problem", None) or error).split())
            raise ValueError(f"{path}: not valid YAML{where}: {problem}") from None
        except (ValueError, TypeError) as error:
            raise ValueError(f"{path}: {error}") from None

    def to_dict(self) -> dict[str, Any]:
        """The config as plain data (YAML friendly); ``from_dict`` reads it back."""
        return to_dict(self)

    def to_yaml(self) -> str:
        """The config as YAML text."""
        return yaml.safe_dump(self.to_dict(), sort_keys=False)
