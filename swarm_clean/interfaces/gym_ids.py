"""The package's Gymnasium ids, registered when ``swarm_clean`` is imported.

Gymnasium's contract for a third-party env: after ``import swarm_clean`` (or with
``gym.make("swarm_clean:swarm_clean/Clean-v0")``, which imports it), ``gym.make("swarm_clean/Clean-v0")``
works. Registering needs only gymnasium and an entry point string; the env's own module
(``swarm_clean.interfaces.adapters``, with MuJoCo) loads at the first ``gym.make``.
"""

from __future__ import annotations

import gymnasium

# Registered Gymnasium ids and the make_env settings each one stands for (gym.make kwargs override them).
GYM_IDS = {
    "swarm_clean/Clean-v0": {},
    "swarm_clean/CleanWheels-v0": {"action_mode": "wheels"},
    "swarm_clean/CleanPaper-v0": {"observation": "paper"},
}
ENTRY_POINT = "swarm_clean.interfaces.adapters:CleaningGymEnv"


def register() -> None:
    """Registers every id of ``GYM_IDS`` that Gymnasium does not know yet."""
    for env_id, settings in GYM_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point=ENTRY_POINT, kwargs=settings)


register()
