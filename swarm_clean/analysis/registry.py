"""Policy specs: the strings ``--policy`` accepts, and the policies they load.

A spec is one of
- a built-in name: ``random``, ``braitenberg``, ``grassfire``, ``boustrophedon``, ``grassfire+return``,
  ``boustrophedon+return``, ``cep``;
- ``module:Class`` (an importable module) or ``path/to/file.py:Class`` (any file);
- ``ppo:RUN_DIR`` (robot i gets the run's robot i; a ``sharing: shared`` run's one network drives a team of any
  size), or ``ppo:RUN_DIR@K`` (every robot gets robot K);
- a team: ``0=ppo:runs/x,1=grassfire`` or ``0-3=grassfire,4=random``, every robot assigned once.

``Class`` is called with no arguments, once per robot, and must give an object with ``reset``
and ``act`` (see ``swarm_clean.policies.base.Policy``). Every failure is a ValueError that names
the part of the spec that failed.
"""

from __future__ import annotations

import dataclasses

import importlib
import importlib.util
import re
import sys
from pathlib import Path
from typing import Any, Callable

from swarm_clean.core.memory import require_memory
from swarm_clean.learn.config import TrainConfig
from swarm_clean.policies.base import Policy
from swarm_clean.policies.baselines import BoustrophedonPolicy, BraitenbergPolicy, GrassfirePolicy, RandomPolicy
from swarm_clean.policies.cep import CEPPolicy
from swarm_clean.policies.homing import BoustrophedonReturnPolicy, GrassfireReturnPolicy
from swarm_clean.task.actions import ACTION_MODES
from swarm_clean.task.observing import OBSERVATIONS

BUILTIN_POLICIES: dict[str, Callable[[], Policy]] = {
    "random": RandomPolicy,
    "braitenberg": BraitenbergPolicy,
    "grassfire": GrassfirePolicy,
    "boustrophedon": BoustrophedonPolicy,
    "grassfire+return": GrassfireReturnPolicy,  # these two need a battery (make_env(battery=...))
    "boustrophedon+return": BoustrophedonReturnPolicy,
    "cep": CEPPolicy,
}

# A team spec's ids expand to a dict entry each before the team size is known: tracemalloc's peak for
# team_assignment("0-N=random") was 155 B an id at N = 1e5 and 129 B at N = 1e6; rounded up.
BYTES_PER_TEAM_ID = 160
_ASSIGNMENT = re.compile(r"^\s*(\d+)\s*(?:-\s*(\d+)\s*)?=(.*)$")
_FORMS = "a built-in name (" + ", ".join(BUILTIN_POLICIES) + "), module:Class, path/to/file.py:Class or ppo:RUN_DIR"

# A robot's policy is made by calling a factory with its robot id.
Factory = Callable[[int], Policy]


def register_policy(name: str, factory: Callable[[], Policy]) -> None:
    """Makes ``factory`` (a class or a no-argument callable) available as the built-in ``name``."""
    if not re.fullmatch(r"[A-Za-z_][\w-]*", name) or name == "ppo":
        raise ValueError(f"policy name {name!r} must be a plain word (letters, digits, _ or -), not 'ppo'")
    BUILTIN_POLICIES[name] = factory


def is_team_spec(spec: str) -> bool:
    """True when ``spec`` assigns policies to robots by id (``0=…,1=…``)."""
    return bool(_ASSIGNMENT.match(spec))


def team_assignment(spec: str, n_robots: int | None = None) -> dict[int, str]:
    """Robot id -> single spec for a team spec like ``0=ppo:runs/x,1-2=grassfire``.

    Ranges are checked against ``n_robots`` (else against the machine's free memory) before they are expanded.
    """
    assignment: dict[int, str] = {}
    named = 0
    for part in spec.split(","):
        match = _ASSIGNMENT.match(part)
        if not match or not match.group(3).strip():
            raise ValueError(f"policy {spec!r}: team part {part.strip()!r} must read ID=SPEC or FIRST-LAST=SPEC, "
                             "e.g. 0=ppo:runs/x,1=grassfire")
        first = int(match.group(1))
        last = int(match.group(2)) if match.group(2) is not None else first
        if last < first:
            raise ValueError(f"policy {spec!r}: robot range {first}-{last} is empty; write FIRST-LAST with FIRST <= LAST")
        if n_robots is not None and last >= n_robots:
            beyond = max(first, n_robots)
            ids = list(range(beyond, last + 1)) if last - beyond < 10 else f"{beyond}..{last}"
            raise ValueError(f"policy {spec!r} assigns robot(s) {ids}, but the team has {n_robots} "
                             f"(ids 0..{n_robots - 1}); change --robots or the spec")
        named += last - first + 1
        require_memory(f"policy {spec!r}: a team of {named} robot ids", named * BYTES_PER_TEAM_ID,
                       "name fewer robots")
        for robot in range(first, last + 1):
            if robot in assignment:
                raise ValueError(f"policy {spec!r}: robot {robot} is assigned twice")
            assignment[robot] = match.group(3).strip()
    return assignment


def load_policy(spec: str, robot_id: int = 0, *, deterministic: bool = False) -> Policy:
    """A fresh policy for robot ``robot_id`` under ``spec`` (any form the CLI accepts).

    ``deterministic`` makes learned policies take their most likely action instead of sampling.
    """
    _check_spec(spec)
    single = spec
    if is_team_spec(spec):
        assignment = team_assignment(spec)
        if robot_id not in assignment:
            raise ValueError(f"policy {spec!r} gives no policy to robot {robot_id}")
        single = assignment[robot_id]
    return policy_factory(single, deterministic=deterministic)(robot_id)


def load_team(spec: str, n_robots: int, *, deterministic: bool = False) -> list[Policy]:
    """One fresh policy per robot for a team of ``n_robots`` under ``spec``.

    The team's policies must agree on their action mode and observation (see ``team_requirements``).
    """
    _check_spec(spec)
    if is_team_spec(spec):
        assignment = team_assignment(spec, n_robots)
        missing = [r for r in range(n_robots) if r not in assignment]
        if missing:
            raise ValueError(f"policy {spec!r} gives no policy to robot(s) {missing}; "
                             f"assign every robot 0..{n_robots - 1}, e.g. 0-{n_robots - 1}=grassfire")
    else:
        assignment = {r: spec for r in range(n_robots)}
    factories: dict[str, Factory] = {}
    team = []
    for robot in range(n_robots):
        single = assignment[robot]
        if single not in factories:
            factories[single] = policy_factory(single, deterministic=deterministic)
        team.append(factories[single](robot))
    team_requirements(team)
    return team


def policy_factory(spec: str, *, deterministic: bool = False) -> Factory:
    """The factory (robot id -> fresh Policy) of a single (non-team) spec; loads classes and runs once."""
    spec = spec.strip()
    if not spec:
        raise ValueError(f"empty policy spec; use {_FORMS}")
    if spec == "ppo":
        raise ValueError("policy 'ppo' needs its run folder: ppo:RUN_DIR (the --out of swarm-clean train)")
    if spec.startswith("ppo:"):
        return _ppo_factory(spec, deterministic)
    if spec in BUILTIN_POLICIES:
        factory = BUILTIN_POLICIES[spec]
        return lambda robot: _instantiate(factory, spec)
    if ":" not in spec:
        raise ValueError(f"policy {spec!r} is not a built-in; use {_FORMS}")
    source, name = spec.rsplit(":", 1)
    if not name.isidentifier():
        raise ValueError(f"policy {spec!r}: {name!r} after the last ':' is not a class name")
    if source.endswith(".py") or "/" in source or "\\" in source:
        module = _import_file(source, spec)
    else:
        module = _import_module(source, spec)
    if not hasattr(module, name):
        defined = sorted(k for k, v in vars(module).items() if isinstance(v, type) and not k.startswith("_"))
        listed = ", ".join(defined[:10]) + (", …" if len(defined) > 10 else "")
        raise ValueError(f"policy {spec!r}: {source} has no {name!r} (its classes: {listed or 'none'})")
    factory = getattr(module, name)
    return lambda robot: _instantiate(factory, spec)


def team_requirements(policies: list[Any]) -> tuple[str, str | None]:
    """(action_mode, observation) the policies declare; observation None when none asks for one.

    A policy declares them as attributes ``action_mode`` ("discrete" default, or "wheels") and
    ``observation`` ("local", "portable" or "paper"). Raises ValueError when team members disagree.
    """
    modes = {getattr(p, "action_mode", "discrete") for p in policies}
    if len(modes) > 1:
        raise ValueError("the team mixes action modes " + _who(policies, "action_mode", "discrete")
                         + "; one env runs one mode, so give every robot a policy of the same mode")
    observations = {getattr(p, "observation", None) for p in policies} - {None}
    if len(observations) > 1:
        raise ValueError("the team mixes observations " + _who(policies, "observation", None)
                         + "; one env gives one observation kind, so pick policies that agree")
    return modes.pop(), (observations.pop() if observations else None)


def implied_settings(spec: str):
    """The ``EnvSettings`` a spec implies (a PPO run's: arena, robots, steps, observation, radio), else None.

    For a team, the first ``ppo:`` part in robot order decides. The backend is always the physics,
    the judge, whatever the run trained on (a tile-trained team is evaluated in MuJoCo unless
    ``backend="tiles"`` is asked for).
    """
    parts = team_assignment(spec) if is_team_spec(spec) else {0: spec.strip()}
    for robot in sorted(parts):
        if parts[robot].startswith("ppo:"):

            run_dir, _ = _ppo_target(parts[robot])
            try:
                config = TrainConfig.from_run(run_dir)
            except ValueError as error:
                raise ValueError(f"policy {parts[robot]!r}: {error}") from None
            return dataclasses.replace(config.env_settings(), backend="physics")
    return None


# --- internals ------------------------------------------------------------------------------------

def _check_spec(spec) -> None:
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(f"policy spec must be a non-empty string such as 'grassfire' or 'ppo:RUN_DIR', got {spec!r}")


def _instantiate(factory: Callable[[], Any], spec: str) -> Policy:
    try:
        policy = factory()
    except Exception as error:  # a user's constructor may raise anything; report it on one line
        raise ValueError(f"policy {spec!r}: creating it failed: {type(error).__name__}: {error}") from None
    missing = [m for m in ("reset", "act") if not callable(getattr(policy, m, None))]
    if missing:
        raise ValueError(f"policy {spec!r}: {type(policy).__name__} is not a Policy, it lacks "
                         f"{' and '.join(m + '()' for m in missing)} (see swarm_clean.Policy)")
    mode = getattr(policy, "action_mode", "discrete")
    if mode not in ACTION_MODES:
        raise ValueError(f"policy {spec!r}: action_mode={mode!r} must be one of {list(ACTION_MODES)}")
    observation = getattr(policy, "observation", None)
    if observation is not None and observation not in OBSERVATIONS:
        raise ValueError(f"policy {spec!r}: observation={observation!r} must be one of {list(OBSERVATIONS)}")
    return policy


def _import_module(name: str, spec: str):
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as error:
        if error.name and name.startswith(error.name):
            raise ValueError(f"policy {spec!r}: module {name!r} not found (is it on PYTHONPATH? "
                             "or give a file: path/to/file.py:Class)") from None
        raise ValueError(f"policy {spec!r}: importing {name} failed: {type(error).__name__}: {error}") from None
    except Exception as error:
        raise ValueError(f"policy {spec!r}: importing {name} failed: {type(error).__name__}: {error}") from None


def _import_file(source: str, spec: str):
    path = Path(source).expanduser()
    if not path.is_file():
        raise ValueError(f"policy {spec!r}: file {str(path)!r} not found")
    module_name = f"swarm_clean_user_policy_{abs(hash(str(path.resolve())))}"
    module_spec = importlib.util.spec_from_file_location(module_name, path)
    if module_spec is None or module_spec.loader is None:
        raise ValueError(f"policy {spec!r}: {path} is not an importable Python file")
    module = importlib.util.module_from_spec(module_spec)
    sys.modules[module_name] = module  # dataclasses and pickling look classes up here
    sys.path.insert(0, str(path.resolve().parent))  # so the file can import its neighbours, as a script would
    try:
        module_spec.loader.exec_module(module)
    except Exception as error:
        del sys.modules[module_name]
        raise ValueError(f"policy {spec!r}: importing {path} failed: {type(error).__name__}: {error}") from None
    finally:
        sys.path.remove(str(path.resolve().parent))
    return module


def _ppo_target(spec: str) -> tuple[Path, int | None]:
    """(run folder, fixed run robot or None) of ``ppo:RUN_DIR[@K]``."""
    target = spec[len("ppo:"):]
    robot = None
    head, sep, tail = target.rpartition("@")
    if sep and tail.isdigit():
        target, robot = head, int(tail)
    if not target:
        raise ValueError(f"policy {spec!r}: give the run folder, ppo:RUN_DIR")
    path = Path(target).expanduser()
    if not path.is_dir():
        raise ValueError(f"policy {spec!r}: run folder {str(path)!r} not found")
    return path, robot


def _ppo_module(spec: str):
    try:
        from swarm_clean.learn import trained as ppo  # torch and SB3 load only for a ppo: spec
    except ImportError as error:
        raise ValueError(f"policy {spec!r}: the PPO policies are unavailable ({error})") from None
    return ppo


def _ppo_factory(spec: str, deterministic: bool) -> Factory:
    run_dir, fixed_robot = _ppo_target(spec)
    try:
        run = _ppo_module(spec).load_run(run_dir, deterministic=deterministic)
    except ValueError as error:
        raise ValueError(f"policy {spec!r}: {error}") from None
    except Exception as error:  # a damaged checkpoint zip, a run from another version
        raise ValueError(f"policy {spec!r}: loading the run failed: {type(error).__name__}: {error}") from None
    n_trained = len(run.policies)
    shared = run.config.sharing == "shared"  # one network for the team: it drives a team of any size

    def make(robot: int) -> Policy:
        source = fixed_robot if fixed_robot is not None else 0 if shared else robot
        if source >= n_trained:
            raise ValueError(f"policy {spec!r}: the run trained {n_trained} robot(s), so it has no robot {source}; "
                             f"use ppo:{run_dir}@K to give every robot the run's robot K")
        return run.policies[source].for_robot()  # robots sharing a network each sample on their own

    return make


def _who(policies: list[Any], attribute: str, default) -> str:
    return "(" + ", ".join(f"robot {i}: {type(p).__name__} {getattr(p, attribute, default)}"
                           for i, p in enumerate(policies)) + ")"
