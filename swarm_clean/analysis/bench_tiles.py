"""The tile backend's benchmark: robot-steps per second of ``make_batch_env``, beside VMAS in the same run.

Our case: B arenas of the cleaning task on tiles with everything a learner gets — full local
observations (IR with its noise, the 5 x 5 private-map patch, position, heading), rewards by
component, stats, auto-reset — random primitives. VMAS's ``navigation`` scenario (discrete
actions, LiDAR, collisions), when VMAS is installed, with the same agents and batch size on torch
with one thread. Times are this process's CPU time (``time.process_time``), so the figure is one
core's work whatever else the machine runs.
"""

from __future__ import annotations

import time

import numpy as np

from swarm_clean.analysis.bench import rss_mb
from swarm_clean.maps.arena import ArenaSpec
from swarm_clean.task.batch import estimated_bytes
from swarm_clean.task.batch_env import make_batch_env

# (robots, floor, arenas): the two targets and their neighbours.
CASES = ((1, "10x10", 4096), (2, "10x10", 4096), (6, "20x20", 1024))


def floor(name: str) -> ArenaSpec:
    """'10x10' -> the reference floor; another 'COLSxROWS' -> 30 % dirt, obstacles on ~3 % of the tiles."""
    cols, rows = (int(v) for v in name.lower().split("x"))
    if (cols, rows) == (10, 10):
        return ArenaSpec()
    return ArenaSpec(rows=rows, cols=cols, dirt=0.3, obstacles=max(1, cols * rows * 3 // 100), seed=0)


def bench_tiles(n_robots: int, arena: ArenaSpec, n_arenas: int, steps: int = 200, seed: int = 0,
                private_maps: bool = False, ir_noise: bool = True) -> dict:
    """Robot-steps/s of ``make_batch_env`` over ``steps`` steps (after a warm-up step), and its memory.

    ``private_maps=False`` as the learners' views use it (the whole maps are in no learner's vector).
    """
    before = rss_mb()
    env = make_batch_env(arena, n_robots, n_arenas=n_arenas, seed=seed, private_maps=private_maps, ir_noise=ir_noise)
    env.reset()
    rng = np.random.default_rng(seed)
    actions = rng.integers(0, 3, size=(8, n_arenas, n_robots))
    env.step(actions[0])
    start = time.process_time()
    ended = 0
    for k in range(steps):
        _, _, terminated, truncated = env.step(actions[k % 8])
        ended += int((terminated | truncated).sum())
    cpu = time.process_time() - start
    return {"robot_steps_per_s": steps * n_arenas * n_robots / cpu, "env_steps_per_s": steps * n_arenas / cpu,
            "episodes_ended": ended, "rss_mb_added": rss_mb() - before,
            "estimated_mb": estimated_bytes(arena, n_robots, n_arenas) / 2 ** 20}


def bench_vmas(n_agents: int, n_envs: int, steps: int = 50, seed: int = 0) -> dict | None:
    """Agent-steps/s of VMAS's ``navigation`` (discrete actions) on one CPU thread; None without VMAS."""
    try:
        import torch
        import vmas
    except ImportError:
        return None
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        env = vmas.make_env(scenario="navigation", num_envs=n_envs, device="cpu", continuous_actions=False,
                            n_agents=n_agents, seed=seed)
        env.reset()
        generator = torch.Generator().manual_seed(seed)
        actions = [[torch.randint(0, 5, (n_envs,), generator=generator) for _ in range(n_agents)] for _ in range(8)]
        env.step(actions[0])
        start = time.process_time()
        for k in range(steps):
            env.step(actions[k % 8])
        cpu = time.process_time() - start
    finally:
        torch.set_num_threads(threads)
    return {"agent_steps_per_s": steps * n_envs * n_agents / cpu, "vmas_version": getattr(vmas, "__version__", "?")}


def run_tiles_benchmark(cases=CASES, steps: int = 200, vmas_steps: int = 30, seed: int = 0) -> dict:
    """Every case on tiles and, where VMAS is installed, VMAS's navigation beside it."""
    rows = []
    for n_robots, floor_name, n_arenas in cases:
        ours = bench_tiles(n_robots, floor(floor_name), n_arenas, steps, seed)
        quiet = bench_tiles(n_robots, floor(floor_name), n_arenas, steps, seed, ir_noise=False)
        theirs = bench_vmas(n_robots, n_arenas, vmas_steps, seed)
        rows.append({"robots": n_robots, "floor": floor_name, "arenas": n_arenas, **ours,
                     "robot_steps_per_s_without_ir_noise": quiet["robot_steps_per_s"],
                     "vmas_agent_steps_per_s": None if theirs is None else theirs["agent_steps_per_s"],
                     "ratio_over_vmas": None if theirs is None else ours["robot_steps_per_s"] / theirs["agent_steps_per_s"]})
    return {"cases": rows, "steps": steps, "seed": seed}
