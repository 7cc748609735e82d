"""Core benchmark: env throughput against a bare mj_step loop on the same compiled model.

Times are this process's CPU time (``time.process_time``): the cost on one core, unaffected by
whatever else the machine runs; on an idle machine they match wall time.
"""

from __future__ import annotations

import math
import os
import time

import mujoco
import numpy as np

from swarm_clean.maps import rooms
from swarm_clean.maps.arena import ArenaSpec
from swarm_clean.task.environment import make_env
from swarm_clean.task.features.battery import BatteryConfig
from swarm_clean.task.features.lidar import Lidar, LidarConfig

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
    """Runs ``steps`` random discrete steps, then replays the same physics without the task.

    The replay is a bare ``mj_step`` loop over the same compiled model from the same state with
    the same wheel commands, so it simulates exactly the same motion. Returns env steps/s,
    simulated seconds per CPU second, and two ratios of replay time over env time:
    ``raw_over_env`` for a bare loop that evaluates every sensor on every physics step, and
    ``python_share`` = 1 - (bare loop with the env's schedule: IR rays once per control
    period) / env time, the cost of the task's own Python.
    """
    env = make_env(arena, n_robots, max_steps=10**9, seed=seed)
    env.reset()
    physics = env.physics
    model = physics.model.ptr
    start = mujoco.MjData(model)
    start.qpos[:], start.qvel[:], start.time = physics.data.qpos, physics.data.qvel, physics.data.time
    commands = physics.command_log = []  # (physics steps, wheel targets) for every call into MuJoCo
    rng = np.random.RandomState(seed)
    actions = rng.choice(3, size=(steps, n_robots), p=[0.6, 0.2, 0.2])
    cpu_start = time.process_time()
    for action in actions:
        env.step(action)
    env_cpu = time.process_time() - cpu_start
    physics.command_log = None
    sim_time = physics.time() - start.time
    n_physics = sum(n for n, _ in commands)

    def replay(sensors_every_step: bool) -> float:
        data = mujoco.MjData(model)
        data.qpos[:], data.qvel[:], data.time = start.qpos, start.qvel, start.time
        mujoco.mj_forward(model, data)
        cpu = time.process_time()
        for nstep, ctrl in commands:
            data.ctrl[:] = ctrl
            if not sensors_every_step and nstep > 1:
                model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_SENSOR
                mujoco.mj_step(model, data, nstep=nstep - 1)
                model.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
                nstep = 1
            mujoco.mj_step(model, data, nstep=nstep)
        return time.process_time() - cpu

    raw_cpu, scheduled_cpu = replay(True), replay(False)
    return {
        "robots": n_robots, "tiles": f"{arena.cols}x{arena.rows}", "env_steps": steps,
        "physics_steps": n_physics, "env_steps_per_s": steps / env_cpu,
        "sim_s_per_wall_s": sim_time / env_cpu, "raw_sim_s_per_wall_s": sim_time / raw_cpu,
        "raw_over_env": raw_cpu / env_cpu, "python_share": 1.0 - scheduled_cpu / env_cpu,
    }


def bench_vacuum(n_robots: int, steps: int, seed: int = 0, repeats: int = 3) -> dict:
    """The vacuum on a level-4 room: env steps/s with a battery, without and with a 36-beam LiDAR (mapping on).

    Both envs take the same random actions from the same state, so they simulate the same motion
    (the LiDAR changes no physics); the battery is made large enough that nobody stops. Each
    variant runs ``repeats`` times, alternating, and keeps its fastest run: the machine is shared.
    ``lidar_overhead`` compares those two runs; ``lidar_share`` is measured inside the LiDAR run
    (CPU time in the LiDAR's scans and mapping over the rest of the env's), which a loaded
    machine disturbs less.
    """
    class TimedLidar(Lidar):
        """The LiDAR, adding up the CPU time of its scans and mapping."""

        cpu = 0.0

        def after_motion(self, task, physics):
            start = time.process_time()
            super().after_motion(task, physics)
            self.cpu += time.process_time() - start

    arena = rooms.generate(4, seed, bases=n_robots)
    layout = arena.layout()
    actions = np.random.RandomState(seed).choice(3, size=(steps, n_robots), p=[0.6, 0.2, 0.2])
    best, share = {}, math.inf
    for _ in range(repeats):
        for name in ("without", "with"):
            lidar = [TimedLidar(LidarConfig(beams=36), n_robots, layout)] if name == "with" else []
            env = make_env(arena, n_robots, battery=BatteryConfig(capacity=1e9), features=lidar,
                           max_steps=10**9, seed=seed)
            env.reset()
            if lidar:
                lidar[0].cpu = 0.0
            cpu = time.process_time()
            for action in actions:
                env.step(action)
            elapsed = time.process_time() - cpu
            best[name] = min(best.get(name, math.inf), elapsed)
            if lidar:
                share = min(share, lidar[0].cpu / (elapsed - lidar[0].cpu))
    mapped = env.task.stats()["lidar"]
    return {"robots": n_robots, "tiles": f"{arena.cols}x{arena.rows}", "env_steps": steps,
            "env_steps_per_s_without_lidar": steps / best["without"],
            "env_steps_per_s_with_lidar": steps / best["with"],
            "lidar_overhead": best["with"] / best["without"] - 1.0, "lidar_share": share,
            "cells_mapped": mapped["cells_mapped"], "mapping_accuracy": mapped["mapping_accuracy"]}


def run_benchmark(steps: int = 200, seed: int = 0) -> dict:
    """All core cases, the vacuum cases and the memory of one 6-robot env; figures are for one core of this machine."""
    results = {"machine": f"{os.cpu_count()} CPU(s)", "cases": {}, "vacuum": {}}
    for name, n, arena in CASES:
        results["cases"][name] = bench_case(n, arena, steps, seed)
    for n in (1, 3):
        results["vacuum"][f"{n} robot{'s' if n > 1 else ''} level 4"] = bench_vacuum(n, steps, seed)
    base = rss_mb()
    env = make_env(ArenaSpec(rows=20, cols=20), 6, seed=seed)
    env.reset()
    for _ in range(20):
        env.step(np.zeros(6, dtype=int))
    results["rss_mb_process_with_6_robot_env"] = rss_mb()
    results["rss_mb_added_by_6_robot_env"] = rss_mb() - base
    return results
