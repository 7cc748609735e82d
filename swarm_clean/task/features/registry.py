"""The built-in features by name, and a user's own features named by their class.

``FEATURES`` lists the built-ins in the order a task runs them: the compass, the egocentric map
patch, the blocked sensor and the battery read nothing the others write, the LiDAR maps what it sees before the radio sends the maps, and
marks read the maps last. Each name is a ``make_env`` keyword (``comm=``, ``marks=`` …), a field
of ``EnvSettings`` and ``TrainConfig`` (``with_feature_fields`` adds one per built-in) and a YAML
key; its value is the feature's setting (``Feature.setting``), None or false for off. A
learner's flat vector holds the entries in the same order: the robot's own, then the compass's,
the egocentric patch's, the blocked sensor's, the battery's, the LiDAR's and the marks' (``swarm_clean.task.observations``).

A user's own feature is a ``Feature`` subclass anywhere: pass instances to
``make_env(features=[...])``, or name the class in settings and YAML as a ``FeatureSpec``, so
every env (a worker process's too) builds its own::

    features:
      - my_package.sensors:DirtLeft               # 'module:Class', no setting
      - class: experiments/sensors.py:DirtLeft    # 'file.py:Class' (relative to the working folder),
        config: {threshold: 3}                    # with the fields of the class's ``config`` dataclass

A file is imported once per process as module ``swarm_clean_feature_<stem>_<hash of its path>``.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping

from swarm_clean.core.plain import plain
from swarm_clean.task.feature import Feature, FeatureSetup
from swarm_clean.task.features.battery import Battery
from swarm_clean.task.features.blocked import BlockedSensor
from swarm_clean.task.features.compass import TargetCompass
from swarm_clean.task.features.egocentric import EgoMap
from swarm_clean.task.features.lidar import Lidar
from swarm_clean.task.features.marks import Marks
from swarm_clean.task.features.radio import RadioChannel

FEATURES: dict[str, type[Feature]] = {kind.name: kind for kind in (TargetCompass, EgoMap, BlockedSensor, Battery, Lidar,
                                                                   RadioChannel, Marks)}
SPEC_FORM = "'module:Class', 'path/to/file.py:Class' or {class: ..., config: {...}}"


def off(kind: type[Feature]):
    """The setting that leaves the built-in ``kind`` out: False for an on/off feature, else None."""
    return False if kind.config is bool else None


def with_feature_fields(cls: type) -> type:
    """Adds a field per built-in feature (off by default) and ``features`` (FeatureSpecs, none by default)
    to the settings class ``cls``; apply it below ``@dataclass``."""
    for name, kind in FEATURES.items():
        cls.__annotations__[name] = "bool" if kind.config is bool else f"{kind.config.__name__} | None"
        setattr(cls, name, off(kind))
    cls.__annotations__["features"] = "tuple[FeatureSpec, ...]"
    cls.features = ()
    return cls


def parse_feature_fields(settings, owner: str) -> None:
    """Parses the feature fields ``with_feature_fields`` added, in place on the frozen dataclass ``settings``."""
    for name, kind in FEATURES.items():
        object.__setattr__(settings, name, kind.setting(getattr(settings, name), owner))
    object.__setattr__(settings, "features", parse_specs(settings.features, owner))


def build_features(values: Mapping[str, Any], extra: Iterable, setup: FeatureSetup, owner: str) -> list[Feature]:
    """The features of one env: the built-ins that ``values`` (name -> setting) turn on, in ``FEATURES``
    order, then ``extra``: Feature instances, or classes named in any form ``FeatureSpec.from_value`` reads."""
    unknown = sorted(set(values) - set(FEATURES))
    if unknown:
        raise ValueError(f"{owner} got unknown keyword(s) {unknown}; the built-in features are {list(FEATURES)}")
    features = []
    for name, kind in FEATURES.items():
        setting = kind.setting(values.get(name, off(kind)), owner)
        on = bool(setting) if kind.config is bool else setting is not None
        if on:
            features.append(kind.build(setting, setup))
    for feature in extra:
        if isinstance(feature, (FeatureSpec, str, Mapping)):
            feature = FeatureSpec.from_value(feature, f"{owner}.features").build(setup)
        if not isinstance(feature, Feature):
            raise ValueError(f"features must be swarm_clean.task.feature.Feature instances or name their class "
                             f"({SPEC_FORM}), got {type(feature).__name__}")
        features.append(feature)
    return features


@dataclass(frozen=True)
class FeatureSpec:
    """A user's own Feature named by its class, and its setting as plain data (a mapping of the class's
    ``config`` fields; None: none). Built afresh for every env (``build``)."""

    class_path: str  # 'module:Class' or 'path/to/file.py:Class'
    config: Any = None

    def __post_init__(self):
        self.setting()  # imports the class and checks the setting now, not at the first env

    @property
    def feature_class(self) -> type[Feature]:
        """The Feature subclass ``class_path`` names."""
        return load_feature_class(self.class_path)

    def setting(self) -> Any:
        """``config`` parsed by the class (``Feature.setting``); no config: its config's defaults (or on)."""
        kind = self.feature_class
        if self.config is None and kind.config is bool:
            return True
        return kind.setting({} if self.config is None else self.config, f"features[{self.class_path!r}]")

    def build(self, setup: FeatureSetup) -> Feature:
        """A fresh feature for one env."""
        return self.feature_class.build(self.setting(), setup)

    @classmethod
    def from_value(cls, value: Any, owner: str = "features") -> "FeatureSpec":
        """A spec from settings or YAML: a FeatureSpec, 'module:Class', or {class: ..., config: ...}."""
        if isinstance(value, FeatureSpec):
            return value
        if isinstance(value, str):
            return cls(value)
        if isinstance(value, Mapping) and "class" in value:
            unknown = sorted(str(key) for key in set(value) - {"class", "config"})
            if unknown:
                raise ValueError(f"unknown {owner} entry key(s) {unknown}; valid keys are ['class', 'config']")
            return cls(value["class"], value.get("config"))
        raise ValueError(f"{owner} entries must read {SPEC_FORM}, got {value!r}")

    def to_dict(self) -> dict[str, Any]:
        """The spec as plain data; ``from_value`` reads it back."""
        return {"class": self.class_path} | ({} if self.config is None else {"config": plain(self.config)})


def parse_specs(values: Any, owner: str) -> tuple[FeatureSpec, ...]:
    """``values`` (a list of specs in any form ``FeatureSpec.from_value`` reads; None: none) as FeatureSpecs."""
    if values is None:
        return ()
    if isinstance(values, (str, Mapping)) or not isinstance(values, Iterable):
        raise ValueError(f"{owner}.features must be a list, each entry {SPEC_FORM}; got {values!r}")
    return tuple(FeatureSpec.from_value(value, f"{owner}.features") for value in values)


def load_feature_class(class_path: str) -> type[Feature]:
    """The Feature subclass ``class_path`` names: 'package.module:Class', or 'path/to/file.py:Class'
    (relative to the working folder; the file is imported once per process)."""
    where, sep, name = str(class_path).rpartition(":")
    if not sep or not where or not name:
        raise ValueError(f"feature class {class_path!r} must read 'module:Class' or 'path/to/file.py:Class'")
    if where.endswith(".py"):
        module = _import_file(Path(where))
    else:
        try:
            module = importlib.import_module(where)
        except ImportError as error:
            raise ValueError(f"feature class {class_path!r}: cannot import module {where!r} ({error})") from None
    found = getattr(module, name, None)
    if not (isinstance(found, type) and issubclass(found, Feature)):
        raise ValueError(f"feature class {class_path!r}: {where} has no Feature subclass called {name!r}")
    return found


def _import_file(path: Path):
    path = path.resolve()
    if not path.is_file():
        raise ValueError(f"feature file {path} does not exist")
    digest = hashlib.sha256(str(path).encode()).hexdigest()[:12]
    stem = re.sub(r"\W", "_", path.stem)
    name = f"swarm_clean_feature_{stem}_{digest}"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module  # before running it: pickle finds the classes by this name
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[name]
            raise
    return sys.modules[name]
