"""Observation entries: what a learner makes of each key of a robot's observation dict.

Every key a robot's observation can hold is declared once, by the part of the task that adds it
(an observation mode in ``observing``, a ``Feature`` subclass in its ``entries``), as an
``ObservationEntry``: flattened into the learner's float32 vector times ``scale``, or left out of
it (``flat=False``: the integer tile, whole-arena maps, who wrote a mark). Declaring happens when
the class is defined, so a user's own Feature is known wherever its class is. The flattener
(``swarm_clean.task.observations``) reads this table; a key nobody declared is a ValueError there,
never silently dropped.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable


@dataclass(frozen=True)
class ObservationEntry:
    """One observation key: ``flat`` entries go into the learner's vector, multiplied by ``scale``
    (chosen so the values lie within about [-1, 1])."""

    key: str
    scale: float = 1.0
    flat: bool = True


_ENTRIES: dict[str, ObservationEntry] = {}
_OWNERS: dict[str, str] = {}  # key -> the class that declared it first, for messages


def declare(entries: Iterable[ObservationEntry], owner: str) -> None:
    """Adds ``owner``'s entries to the table; a key declared before with another scale or flatness is a ValueError."""
    for entry in entries:
        if not isinstance(entry, ObservationEntry):
            raise ValueError(f"{owner}.entries must hold ObservationEntry values, got {entry!r}")
        known = _ENTRIES.get(entry.key)
        if known is not None and known != entry:
            raise ValueError(f"{owner} declares observation entry {entry!r}, but {_OWNERS[entry.key]} declared "
                             f"{known!r}; give the entry another key")
        _ENTRIES.setdefault(entry.key, entry)
        _OWNERS.setdefault(entry.key, owner)


def entry(key: str) -> ObservationEntry:
    """The declared entry of observation key ``key``; a ValueError names a key nobody declared."""
    found = _ENTRIES.get(key)
    if found is None:
        raise ValueError(f"observation entry {key!r} is declared by no observation mode or Feature: add "
                         f"ObservationEntry({key!r}) to its Feature's entries (flat=False keeps it out of the "
                         "learner's vector)")
    return found
