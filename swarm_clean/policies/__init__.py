"""Controllers: the Policy protocol, the built-in baselines and the spec registry behind --policy."""

from swarm_clean.policies.base import EnvSpec, Policy
from swarm_clean.policies.baselines import BoustrophedonPolicy, BraitenbergPolicy, GrassfirePolicy, RandomPolicy
from swarm_clean.policies.cep import CEPPolicy
from swarm_clean.policies.registry import BUILTIN_POLICIES, load_policy, load_team, register_policy

__all__ = ["Policy", "EnvSpec", "load_policy", "load_team", "register_policy", "BUILTIN_POLICIES",
           "RandomPolicy", "BraitenbergPolicy", "GrassfirePolicy", "BoustrophedonPolicy", "CEPPolicy"]
