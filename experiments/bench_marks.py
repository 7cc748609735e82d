"""Marks in a batch of tile arenas: robot-steps/s of make_batch_env vectorised (BatchEnv) against looped.

    python experiments/bench_marks.py [--arenas 1024] [--robots 2] [--steps 200] [--looped-steps 3] [--repeats 3]

For each mark kind (decay 0.01, the default), the same batch two ways in one run: ``BatchEnv``
(``make_batch_env(marks=...)``, the marks' rules on B floors at once) and ``LoopedBatchEnv`` (B
single-arena tile envs in turn, as every batch with marks was before); then the batch without
marks for reference. As ``swarm-clean bench --backend tiles`` runs a batch: full local
observations with IR noise but without the whole private maps (``private_maps=False``, as the
learners' views run it), rewards, stats, next-step auto-reset, 1000-step episodes, random
primitives on the reference 10 x 10 floor. Times are this process's CPU
time (``time.process_time``), the best of ``--repeats`` runs taken in turns: one core's figure. The load average is
printed with them: on a busy machine the figures drop.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import swarm_clean as sc
from swarm_clean.task.batch import BatchEnv
from swarm_clean.task.features.marks import KINDS
from swarm_clean.task.looped import LoopedBatchEnv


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arenas", type=int, default=1024)
    parser.add_argument("--robots", type=int, default=2)
    parser.add_argument("--steps", type=int, default=200, help="timed steps of the vectorised batch")
    parser.add_argument("--looped-steps", type=int, default=3, help="timed steps of the looped batch")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs of each batch; the best is printed")
    args = parser.parse_args()
    common = {"n_arenas": args.arenas, "seed": 0, "private_maps": False}  # as swarm-clean bench --backend tiles runs it
    print(f"{args.robots} robots, {args.arenas} arenas, reference 10x10 floor; load average at start "
          f"{' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    batches = {}
    for kind in KINDS:
        marks = sc.MarkConfig(kind=kind)
        batches[kind, "vectorised"] = sc.make_batch_env(n_robots=args.robots, marks=marks, **common)
        assert isinstance(batches[kind, "vectorised"], BatchEnv)
        batches[kind, "looped"] = LoopedBatchEnv(sc.ArenaSpec(), args.robots, args.arenas, seed=0,
                                                 env_options={"backend": "tiles", "marks": marks})
    batches["none", "vectorised"] = sc.make_batch_env(n_robots=args.robots, **common)
    best = dict.fromkeys(batches, 0.0)
    for _ in range(args.repeats):  # the cases take turns, so a change of the machine's load hits them alike
        for case, batch in batches.items():
            steps = args.looped_steps if case[1] == "looped" else args.steps
            best[case] = max(best[case], timed(batch, steps))
    print(f"{'marks':>10s} {'vectorised':>12s} {'looped':>10s} {'speed-up':>9s}")
    for kind in KINDS:
        fast, slow = best[kind, "vectorised"], best[kind, "looped"]
        print(f"{kind:>10s} {fast:12,.0f} {slow:10,.0f} {fast / slow:8.0f}x")
    print(f"{'none':>10s} {best['none', 'vectorised']:12,.0f}")
    print(f"robot-steps per CPU second (one core), the best of {args.repeats} runs each; load average at end "
          f"{' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
