"""make_batch_env: B arenas at once, arrays with a leading arena axis (``task.batch``, ``task.looped``)."""

from __future__ import annotations

from collections.abc import Mapping

from swarm_clean.core.memory import require_memory
from swarm_clean.core.plain import check_number
from swarm_clean.maps.arena import ArenaSpec
from swarm_clean.task.batch import BatchEnv, estimated_bytes
from swarm_clean.task.environment import _validate_start_poses, check_backend, check_settings
from swarm_clean.task.features.battery import Battery
from swarm_clean.task.features.battery import start_poses as base_start_poses
from swarm_clean.task.features.lidar import Lidar
from swarm_clean.task.features.marks import Marks
from swarm_clean.task.features.radio import RadioChannel
from swarm_clean.task.looped import LoopedBatchEnv
from swarm_clean.task.rewards import RewardConfig

AUTORESET = ("next_step", "same_step", "off")
DEVICES = ("cpu",)


def make_batch_env(arena: ArenaSpec | None = None, n_robots: int = 1, *, n_arenas: int = 1, backend: str = "tiles",
                   device: str = "cpu", seed: int | None = None, observation: str = "local",
                   reward: RewardConfig | Mapping | None = None, max_steps: int = 1000, patch_radius: int = 2,
                   perception: str = "cross", start_poses=None, new_floors: bool = False, ir_noise: bool = True,
                   autoreset: str = "next_step", private_maps: bool = True, features=(), **built_in) -> BatchEnv | LoopedBatchEnv:
    """B arenas of the cleaning task, stepped at once: ``reset()``, ``step(actions (B, n))``, ``stats(b)``.

    Args:
      n_arenas: B, the number of arenas (each with ``n_robots`` robots).
      backend: "tiles" (the default here: ``BatchEnv``, vectorised) or "physics" (B MuJoCo arenas in turn).
      device: "cpu" (the tile backend is numba and numpy code on the CPU).
      seed: arena b's k-th episode is ``make_env(..., seed=task.batch.episode_seed(seed, b, k))``'s first.
      new_floors: each episode on a new floor drawn from the seed (``task.batch.floor_spec``), for
        floors with random dirt or obstacles; a map's floor stays.
      autoreset: "next_step" (an ended arena restarts at its next step, dm_env's and Gymnasium's
        way), "same_step" (at once; its last observation in ``env.final_observation``, SB3's way) or
        "off" (it stands still until ``reset``; a trainer's round).
      private_maps: False leaves ``private_map`` (the whole map per robot, which no learner's vector
        holds) out of the observations: a copy less per step for the vectorised batch.
      features, **built_in: as for ``make_env``; the batch computes those of ``BatchEnv.FEATURES`` (``compass``,
        ``ego_map``, ``blocked``, each True), ``marks``, ``comm`` (the radio), ``battery`` and ``lidar`` (with
        its mapping) itself; your own (``features``) makes it a ``LoopedBatchEnv``.

    The other arguments are ``make_env``'s (discrete actions only). The memory a request needs is estimated first: more than the machine has free is refused.
    """
    arena = ArenaSpec() if arena is None else arena
    layout = check_settings("make_batch_env", arena=arena, n_robots=n_robots, action_mode="discrete",
                            observation=observation, max_steps=max_steps, wheel_period=0.1,
                            patch_radius=patch_radius, perception=perception)
    check_backend("make_batch_env", backend, "discrete")
    check_number("make_batch_env", "n_arenas", n_arenas, minimum=1, integer=True)
    if device not in DEVICES:
        raise ValueError(f"make_batch_env.device={device!r} is not one of {list(DEVICES)}: the tile backend runs "
                         "numba and numpy code on the CPU")
    if autoreset not in AUTORESET:
        raise ValueError(f"make_batch_env.autoreset={autoreset!r} is not one of {list(AUTORESET)}")
    if seed is not None:
        check_number("make_batch_env", "seed", seed, minimum=0, maximum=2 ** 32 - 1, integer=True)
    if isinstance(reward, Mapping):
        reward = RewardConfig.from_dict(reward)
    wanted = {name: value for name, value in built_in.items() if value not in (None, False)}
    marks = Marks.setting(wanted["marks"], "make_batch_env") if "marks" in wanted else None
    comm = RadioChannel.setting(wanted["comm"], "make_batch_env") if "comm" in wanted else None
    battery = Battery.setting(wanted["battery"], "make_batch_env") if "battery" in wanted else None
    lidar = Lidar.setting(wanted["lidar"], "make_batch_env") if "lidar" in wanted else None
    require_memory(f"make_batch_env: {n_arenas} arenas of {arena.cols} x {arena.rows} tiles with {n_robots} robots",
                   estimated_bytes(arena, n_robots, n_arenas, patch_radius, marks is not None, comm is not None,
                                   battery is not None, 0 if lidar is None else lidar.beams),
                   "use fewer arenas")
    vectorised = {name for name in BatchEnv.FEATURES if wanted.get(name) is True}  # what the batch computes itself
    if features or set(wanted) - vectorised - {"marks", "comm", "battery", "lidar"} or backend == "physics":
        options = dict(observation=observation, reward=reward, max_steps=max_steps, patch_radius=patch_radius,
                       perception=perception, start_poses=start_poses, features=features, backend=backend,
                       **built_in)
        if not ir_noise:
            options["ir_noise"] = False
        return LoopedBatchEnv(arena, n_robots, n_arenas, seed=seed, new_floors=new_floors, autoreset=autoreset,
                              env_options=options)
    if start_poses is None and battery is not None:  # as make_env: the robots start on their bases
        if not layout.bases:
            raise ValueError("make_batch_env.battery needs a charging base: draw a 'B' in the map (ArenaSpec.from_map) "
                             "or use swarm_clean.maps.rooms.generate")
        start_poses = base_start_poses(layout, n_robots)
    start_poses = _validate_start_poses(start_poses, layout, n_robots)
    return BatchEnv(arena, n_robots, int(n_arenas), seed=seed, observation=observation, reward=reward,
                    max_steps=max_steps, patch_radius=patch_radius, perception=perception, new_floors=new_floors,
                    ir_noise=ir_noise, autoreset=autoreset, start_poses=start_poses, private_maps=private_maps,
                    features=vectorised, marks=marks, comm=comm, battery=battery, lidar=lidar)
