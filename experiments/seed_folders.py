"""A seed's folder in the experiments that train with a library's own learner (continuous_control.py, recurrent.py).

``open_seed`` refuses a folder that holds a run of other settings, says when the seed is finished,
and otherwise writes the settings and returns the timing kept so far, so a rerun skips what is done.
"""

from __future__ import annotations

import json
from pathlib import Path


def open_seed(folder: Path, stored: dict) -> dict | None:
    """The seed's ``timing.json`` so far ({} if none), or None when its ``evaluation.json`` exists."""
    config_path = folder / "config.json"
    if config_path.exists() and json.loads(config_path.read_text()) != stored:
        raise SystemExit(f"{folder} holds a run with other settings or budget ({config_path}); "
                         f"give another --out or remove that folder")
    if (folder / "evaluation.json").exists():
        print(f"seed {stored['seed']}: finished, skipped ({folder})", flush=True)
        return None
    folder.mkdir(parents=True, exist_ok=True)
    config_path.write_text(json.dumps(stored, indent=2) + "\n")
    timing_path = folder / "timing.json"
    return json.loads(timing_path.read_text()) if timing_path.exists() else {}


def train_and_evaluate(folder: Path, stored: dict, what: str, train, evaluate, cpu_seconds) -> dict | None:
    """One seed: ``open_seed``, then ``train()`` (its timing) unless ``model.zip`` is there, then ``evaluate()``.

    The evaluation's wall and CPU time (``cpu_seconds()``) and the load around it join ``timing.json``,
    and the evaluation goes to ``evaluation.json``. Returns it, or None for a seed already finished.
    """
    import os
    import time

    timing = open_seed(folder, stored)
    if timing is None:
        return None
    timing_path = folder / "timing.json"
    if not (folder / "model.zip").exists():
        print(f"seed {stored['seed']}: training {what} ...", flush=True)
        timing = train()
        timing_path.write_text(json.dumps(timing, indent=2) + "\n")
    start, load, cpu = time.perf_counter(), os.getloadavg(), cpu_seconds()
    evaluation = evaluate()
    timing.update(eval_wall_s=time.perf_counter() - start, eval_cpu_s=cpu_seconds() - cpu, eval_load_before=load,
                  eval_load_after=os.getloadavg())
    timing_path.write_text(json.dumps(timing, indent=2) + "\n")
    (folder / "evaluation.json").write_text(json.dumps(evaluation, indent=2) + "\n")
    return evaluation
