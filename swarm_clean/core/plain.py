"""Typed settings from and to plain data: mappings (YAML, JSON), numbers, and "AxB" text.

Every settings dataclass of the package (``ArenaSpec``, ``RewardConfig``, ``CommConfig``,
``TrainConfig`` …) is read with ``from_mapping`` and written with ``to_dict``, so an unknown key
or a value of the wrong kind is reported the same way everywhere. This module imports nothing
else from the package, so any module may use it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping, TypeVar

import numpy as np
import yaml

T = TypeVar("T")


def check_keys(owner: str, cls: type, values: Any) -> None:
    """Raises ValueError unless ``values`` is a mapping whose keys are all fields of the dataclass ``cls``."""
    if not isinstance(values, Mapping):
        raise ValueError(f"{owner} must be a mapping of keys to values, got {values!r}")
    known = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(str(key) for key in set(values) - set(known))
    if unknown:
        raise ValueError(f"unknown {owner} key(s) {unknown}; valid keys are {known}")


def from_mapping(cls: type[T], values: Any, owner: str | None = None, **converters) -> T:
    """An instance of the dataclass ``cls`` from a mapping of its fields; unknown keys are a ValueError.

    ``converters`` maps a field name to a function applied to that field's value when present
    (e.g. a nested mapping to its own dataclass); ``owner`` names the mapping in messages.
    """
    if isinstance(values, cls):
        return values
    check_keys(owner or cls.__name__, cls, values)
    values = dict(values)
    for name, convert in converters.items():
        if name in values:
            values[name] = convert(values[name])
    return cls(**values)


def plain(value: Any) -> Any:
    """``value`` as YAML/JSON data: dataclasses via ``to_dict`` (or their fields), tuples as lists."""
    if hasattr(value, "to_dict") and dataclasses.is_dataclass(value):
        return value.to_dict()
    if dataclasses.is_dataclass(value):
        return to_dict(value)
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, Mapping):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, np.generic):
        return value.item()
    return value


def to_dict(instance: Any) -> dict[str, Any]:
    """A dataclass's fields, in order, as plain data (nested dataclasses and tuples included)."""
    return {f.name: plain(getattr(instance, f.name)) for f in dataclasses.fields(instance)}


def check_number(owner: str, name: str, value, *, minimum=None, maximum=None, integer: bool = False,
                 exclusive_minimum: bool = False) -> None:
    """Raises ValueError naming ``owner.name`` unless ``value`` is a finite number (an integer) in range.

    numpy scalars count as numbers; booleans and complex numbers do not.
    """
    kinds = (int, np.integer) if integer else (int, float, np.integer, np.floating)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, kinds):
        raise ValueError(f"{owner}.{name} must be {'an integer' if integer else 'a number'}, got {value!r}")
    if not integer and not math.isfinite(value):
        raise ValueError(f"{owner}.{name} must be a finite number, got {value!r}")
    if minimum is not None and (value <= minimum if exclusive_minimum else value < minimum):
        raise ValueError(f"{owner}.{name} must be {'>' if exclusive_minimum else '>='} {minimum}, got {value!r}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{owner}.{name} must be <= {maximum}, got {value!r}")


def parse_pair(value: str, flag: str, names: tuple[str, str], example: str, *,
               maximum: int | None = None) -> tuple[int, int]:
    """Two positive integers from text 'AxB' (e.g. '10x10'); a ValueError names ``flag`` and the form."""
    form = f"{names[0]}x{names[1]}"
    try:
        first, second = (int(v) for v in str(value).lower().split("x"))
    except ValueError:
        raise ValueError(f"{flag}={value!r}: write it as {form}, e.g. {example}") from None
    if first <= 0 or second <= 0:
        raise ValueError(f"{flag}={value!r}: {names[0]} and {names[1]} must be positive, e.g. {example}")
    if maximum is not None and (first > maximum or second > maximum):
        raise ValueError(f"{flag}={value!r}: {names[0]} and {names[1]} must be at most {maximum}")
    return first, second


class UniqueKeyLoader(yaml.SafeLoader):
    """YAML's safe loader, refusing a mapping that gives one key twice (YAML would keep the last silently)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(None, None, f"key {key!r} is given twice",
                                                        key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep)
