"""Features in a batch of tile arenas: robot-steps/s of make_batch_env vectorised (BatchEnv) against looped.

    python experiments/bench_features.py [--features battery lidar marks radio] [--arenas 1024] [--robots 2]
                                         [--steps 200] [--looped-steps 3] [--repeats 3]

For each case of the chosen features (the marks: each kind, decay 0.01; the radio: ideal, random
error and rt-ALOHA at p = 0.3 with carrier sense, range 2 tiles and everyone in range; the battery:
the default, in a dirty 10 x 10 room with a base in two corners, ``ROOM``; the LiDAR: the default
36 beams, 2 m, 1 cm noise, with and without its mapping), the same batch two ways in one run:
``BatchEnv`` (``make_batch_env(marks=...)``, ``(comm=...)``, ``(battery=...)``, ``(lidar=...)``, the
feature's rules on B arenas at once) and ``LoopedBatchEnv`` (B single-arena tile envs in turn, as
every batch with the feature was before); then the batch without features for reference. As
``swarm-clean bench --backend tiles`` runs a batch: full local observations with IR noise but
without the whole private maps (``private_maps=False``, as the learners' views run it), rewards,
stats, next-step auto-reset, 1000-step episodes, random primitives on the reference 10 x 10
floor. Times are this process's CPU time (``time.process_time``), the best of ``--repeats`` runs
taken in turns: one core's figure. The load average is printed with them: on a busy machine the
figures drop.
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

import swarm_clean as sc
from swarm_clean.task.batch import BatchEnv
from swarm_clean.task.features.marks import KINDS
from swarm_clean.task.looped import LoopedBatchEnv

ROOM = sc.ArenaSpec.from_map("\n".join(["#" * 12, "#B" + "d" * 9 + "#"] + ["#" + "d" * 10 + "#"] * 8
                                        + ["#" + "d" * 9 + "B#", "#" * 12]))
CASES = {  # feature -> {case: (make_batch_env keyword, setting)}
    "battery": {"battery": ("battery", sc.BatteryConfig())},
    "lidar": {"36 beams": ("lidar", sc.LidarConfig()), "36 beams no map": ("lidar", sc.LidarConfig(mapping=False))},
    "marks": {kind: ("marks", sc.MarkConfig(kind=kind)) for kind in KINDS},
    "radio": {
        "ideal r=2": ("comm", sc.CommConfig(mode="ideal", range=2.0)),
        "ideal r=inf": ("comm", sc.CommConfig(mode="ideal", range=math.inf)),
        "random_error r=2": ("comm", sc.CommConfig(mode="random_error", range=2.0, error=0.1)),
        "rt_aloha r=2": ("comm", sc.CommConfig(mode="rt_aloha", range=2.0, p=0.3)),
        "rt_aloha r=inf": ("comm", sc.CommConfig(mode="rt_aloha", range=math.inf, p=0.3)),
    },
}


def timed(batch, steps: int, seed: int = 0) -> float:
    """Robot-steps per CPU second of ``steps`` batch steps of random primitives, after one untimed step
    (numba's first calls and the first allocations stay out of the figure)."""
    actions = np.random.default_rng(seed).integers(0, 3, size=(8, batch.n_arenas, batch.n_robots))
    batch.reset()
    batch.step(actions[0])
    start = time.process_time()
    for k in range(steps):
        batch.step(actions[k % 8])
    return steps * batch.n_arenas * batch.n_robots / (time.process_time() - start)


def load() -> str:
    """The 1, 5 and 15 minute load averages."""
    return " ".join(f"{value:.2f}" for value in os.getloadavg())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--features", nargs="+", choices=sorted(CASES), default=sorted(CASES))
    parser.add_argument("--arenas", type=int, default=1024)
    parser.add_argument("--robots", type=int, default=2)
    parser.add_argument("--steps", type=int, default=200, help="timed steps of the vectorised batch")
    parser.add_argument("--looped-steps", type=int, default=3, help="timed steps of the looped batch")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs of each batch; the best is printed")
    args = parser.parse_args()
    common = {"n_arenas": args.arenas, "seed": 0, "private_maps": False}  # as swarm-clean bench --backend tiles runs it
    print(f"{args.robots} robots, {args.arenas} arenas, reference 10x10 floor; load average at start {load()}")
    cases = {case: option for feature in args.features for case, option in CASES[feature].items()}
    batches = {}
    for case, (keyword, setting) in cases.items():
        arena = ROOM if keyword == "battery" else sc.ArenaSpec()
        batches[case, "vectorised"] = sc.make_batch_env(arena, args.robots, **{keyword: setting}, **common)
        assert isinstance(batches[case, "vectorised"], BatchEnv)
        batches[case, "looped"] = LoopedBatchEnv(arena, args.robots, args.arenas, seed=0,
                                                 env_options={"backend": "tiles", keyword: setting})
    batches["none", "vectorised"] = sc.make_batch_env(n_robots=args.robots, **common)
    best = dict.fromkeys(batches, 0.0)
    for _ in range(args.repeats):  # the cases take turns, so a change of the machine's load hits them alike
        for case, batch in batches.items():
            steps = args.looped_steps if case[1] == "looped" else args.steps
            best[case] = max(best[case], timed(batch, steps))
    print(f"{'case':>18s} {'vectorised':>12s} {'looped':>10s} {'speed-up':>9s}")
    for case in cases:
        fast, slow = best[case, "vectorised"], best[case, "looped"]
        print(f"{case:>18s} {fast:12,.0f} {slow:10,.0f} {fast / slow:8.0f}x")
    print(f"{'none':>18s} {best['none', 'vectorised']:12,.0f} (the reference floor)")
    print(f"robot-steps per CPU second (one core), the best of {args.repeats} runs each; load average at end {load()}")


if __name__ == "__main__":
    main()
