"""Core benchmark: env throughput against a bare mj_step loop on the same compiled model."""

from __future__ import annotations

import os
import time

import mujoco
import numpy as np

from swarm_clean.arena import ArenaSpec
from swarm_clean.environment import make_env

# (name, robots, arena) as the issue asks: 1 and 2 robots on 10 x 10, 6 robots on 20 x 20.
CASES = (("1 robot 10x10", 1, ArenaSpec()), ("2 robots 10x10", 2, ArenaSpec()),
         ("6 robots 20x20", 6, ArenaSpec(rows=20, cols=20)))


def rss_mb() -> float:
    """Resident memory of this process in MB (Linux /proc)."""
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def bench_case(n_robots: int, arena: ArenaSpec, steps: int, seed: int = 0) -> dict:
    """Runs ``steps`` random discrete steps, then the same number of bare physics steps.

    Returns env steps/s, simulated seconds per wall second, and raw_over_env: the bare
    ``mj_step`` time over the env's time for the same physics steps (1.0 = no Python overhead).
    """
    env = make_env(arena, n_robots, max_steps=10**9, seed=seed)
    env.reset()
    rng = np.random.RandomState(seed)
    actions = rng.choice(3, size=(steps, n_robots), p=[0.6, 0.2, 0.2])
    physics = env.physics
    sim_start = physics.time()
    wall_start = time.perf_counter()
    for action in actions:
        env.step(action)
    env_wall = time.perf_counter() - wall_start
    sim_time = physics.time() - sim_start
    n_physics = int(round(sim_time / physics.timestep()))

    model = physics.model.ptr
    data = mujoco.MjData(model)
    data.qpos[:] = physics.data.qpos
    data.ctrl[:] = np.tile([4.0, 4.5], n_robots)  # moving robots, as in the env run
    mujoco.mj_forward(model, data)
    wall_start = time.perf_counter()
    mujoco.mj_step(model, data, nstep=n_physics)
    raw_wall = time.perf_counter() - wall_start
    return {
        "robots": n_robots, "tiles": f"{arena.cols}x{arena.rows}", "env_steps": steps,
        "physics_steps": n_physics, "env_steps_per_s": steps / env_wall,
        "sim_s_per_wall_s": sim_time / env_wall, "raw_sim_s_per_wall_s": sim_time / raw_wall,
        "raw_over_env": raw_wall / env_wall,
    }


def run_benchmark(steps: int = 200, seed: int = 0) -> dict:
    """All core cases plus the memory of one 6-robot env; figures are for one core of this machine."""
    results = {"machine": f"{os.cpu_count()} CPU(s)", "cases": {}}
    for name, n, arena in CASES:
        results["cases"][name] = bench_case(n, arena, steps, seed)
    base = rss_mb()
    env = make_env(ArenaSpec(rows=20, cols=20), 6, seed=seed)
    env.reset()
    for _ in range(20):
        env.step(np.zeros(6, dtype=int))
    results["rss_mb_process_with_6_robot_env"] = rss_mb()
    results["rss_mb_added_by_6_robot_env"] = rss_mb() - base
    return results
