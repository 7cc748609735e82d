"""Controllers: the Policy protocol, the built-in baselines and the communication paper's ``cep`` agent.

The strings ``--policy`` accepts (``grassfire``, ``ppo:DIR``, your own registered names) are
resolved by ``swarm_clean.analysis.registry``, a layer above the learners whose trained robots it loads.
"""

from swarm_clean.policies.base import EnvSpec, Policy
from swarm_clean.policies.baselines import BoustrophedonPolicy, BraitenbergPolicy, GrassfirePolicy, RandomPolicy
from swarm_clean.policies.cep import CEPPolicy

__all__ = ["Policy", "EnvSpec", "RandomPolicy", "BraitenbergPolicy", "GrassfirePolicy", "BoustrophedonPolicy",
           "CEPPolicy"]
