"""Checkpoints written before the package was layered load as they did.

A stable-baselines3 zip pickles its policy class and features extractor by module path; until
December 2026 those were flat modules (``swarm_clean.ippo.MixturePolicy``,
``swarm_clean.networks.CNNExtractor``, ...). ``old_module_names()`` points the old names at the
modules the classes live in now for as long as a checkpoint loads, and removes them after.
"""

from __future__ import annotations

import contextlib
import importlib
import sys

# old flat module -> its home now (only the modules whose classes a checkpoint pickles)
OLD_MODULES = {
    "swarm_clean.ippo": "swarm_clean.learn.mixture",
    "swarm_clean.networks": "swarm_clean.learn.networks",
    "swarm_clean.encoders": "swarm_clean.learn.encoders",
}


@contextlib.contextmanager
def old_module_names():
    """While inside, ``import swarm_clean.ippo`` (and the others in ``OLD_MODULES``) give their new homes."""
    added = []
    for old, new in OLD_MODULES.items():
        if old not in sys.modules:
            sys.modules[old] = importlib.import_module(new)
            added.append(old)
    try:
        yield
    finally:
        for old in added:
            sys.modules.pop(old, None)
