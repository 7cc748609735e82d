"""swarm-clean bench: core throughput (env vs bare physics) and memory, as a table or JSON."""

from __future__ import annotations

import json
from pathlib import Path

from swarm_clean.interfaces.commands._args import check_output, integer, seed_argument


def run(args) -> int:
    from swarm_clean.analysis.bench import run_benchmark

    if args.json:
        check_output(args.json, "--json")
    if args.backend == "tiles":
        return run_tiles(args)
    if args.arenas or args.robots or args.floor:
        raise ValueError("--arenas, --robots and --floor choose the tile benchmark's cases: add --backend tiles")
    results = run_benchmark(steps=args.steps, seed=args.seed)
    print(f"{'case':16s} {'env steps/s':>11s} {'env speed':>10s} {'bare mj_step':>12s} {'raw/env':>8s} "
          f"{'python share':>12s}")
    for name, row in results["cases"].items():
        print(f"{name:16s} {row['env_steps_per_s']:11.1f} {row['sim_s_per_wall_s']:9.0f}x "
              f"{row['raw_sim_s_per_wall_s']:11.0f}x {row['raw_over_env']:8.2f} {row['python_share']:12.0%}")
    print("speeds are simulated seconds per CPU second of one core (x real time); 'bare mj_step' evaluates "
          "every sensor on every step, the env only once per control period")
    vacuum = results.get("vacuum", {})
    if vacuum:
        print(f"{'vacuum case':20s} {'steps/s no LiDAR':>16s} {'with LiDAR':>10s} {'A/B cost':>8s} "
              f"{'LiDAR share':>11s} {'mapping accuracy':>16s}")
    for name, row in vacuum.items():
        accuracy = sum(row["mapping_accuracy"]) / len(row["mapping_accuracy"])
        print(f"{name:20s} {row['env_steps_per_s_without_lidar']:16.1f} {row['env_steps_per_s_with_lidar']:10.1f} "
              f"{row['lidar_overhead']:8.0%} {row['lidar_share']:11.0%} {accuracy:16.1%}")
    if vacuum:
        print("vacuum: battery on, a generated level-4 room; LiDAR 36 beams with occupancy mapping. A/B cost: the "
              "fastest run with over without; LiDAR share: its CPU time over the rest of the env's in the same run")
    print(f"memory: {results['rss_mb_process_with_6_robot_env']:.0f} MB RSS for the process with one 6-robot env "
          f"({results['rss_mb_added_by_6_robot_env']:.1f} MB for the env itself)")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))
        print(f"wrote {args.json}")
    return 0


def run_tiles(args) -> int:
    """The batched tile backend, case by case, beside VMAS's navigation when VMAS is installed."""
    from swarm_clean.analysis.bench_tiles import CASES, floor, run_tiles_benchmark

    if args.arenas or args.robots or args.floor:
        arenas = args.arenas or [4096]
        robots = args.robots or [2]
        floors = args.floor or ["10x10"]
        for name in floors:
            floor(name)
        cases = [(n, f, b) for n in robots for f in floors for b in arenas]
    else:
        cases = list(CASES)
    results = run_tiles_benchmark(cases, steps=args.steps, seed=args.seed)
    print(f"{'robots':>6s} {'floor':>7s} {'arenas':>6s} {'robot-steps/s':>14s} {'IR noise off':>13s} "
          f"{'VMAS navigation':>16s} {'ratio':>6s} {'memory MB':>10s}")
    for row in results["cases"]:
        vmas = "not installed" if row["vmas_agent_steps_per_s"] is None else f"{row['vmas_agent_steps_per_s']:,.0f}"
        ratio = "" if row["ratio_over_vmas"] is None else f"{row['ratio_over_vmas']:.1f}x"
        print(f"{row['robots']:6d} {row['floor']:>7s} {row['arenas']:6d} {row['robot_steps_per_s']:14,.0f} "
              f"{row['robot_steps_per_s_without_ir_noise']:13,.0f} {vmas:>16s} {ratio:>6s} {row['estimated_mb']:10.0f}")
    print("one core's CPU time (time.process_time); ours: full local observations with IR noise (then without: the "
          "noise is numpy's legacy Gaussian, the stream the physics backend draws from), rewards by component, stats, "
          "auto-reset; VMAS: its navigation scenario, discrete actions, torch on one thread; ratio: ours with noise "
          "over VMAS")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))
        print(f"wrote {args.json}")
    return 0


def _floor(value: str) -> str:
    import argparse

    from swarm_clean.analysis.bench_tiles import floor

    try:
        floor(value)
    except (ValueError, TypeError):
        raise argparse.ArgumentTypeError(f"--floor takes COLSxROWS, e.g. 10x10 or 20x20; got {value!r}") from None
    return value


def register(subparsers) -> None:
    parser = subparsers.add_parser("bench", help="benchmark the simulation core (one core)")
    parser.add_argument("--backend", choices=("physics", "tiles"), default="physics",
                        help="physics: the MuJoCo env against a bare mj_step loop (default); tiles: the batched tile "
                             "backend (make_batch_env) in robot-steps/s, beside VMAS when it is installed")
    parser.add_argument("--arenas", type=integer(1, 10 ** 6), nargs="+", help="tiles: batch sizes (default 4096)")
    parser.add_argument("--robots", type=integer(1, 100), nargs="+", help="tiles: robots per arena (default 2)")
    parser.add_argument("--floor", type=_floor, nargs="+", help="tiles: floors COLSxROWS (default 10x10, the reference)")
    parser.add_argument("--steps", type=integer(1, 10 ** 6), default=300, help="env steps per case (default 300)")
    seed_argument(parser, default=0)
    parser.add_argument("--json", help="also write the figures to this JSON file")
    parser.set_defaults(run=run)
