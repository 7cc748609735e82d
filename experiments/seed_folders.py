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
