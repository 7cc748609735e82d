"""Wireless robotic communication: radio channels and the private-map exchange they carry.

Chen & Hung's cleaning robots ("Wireless Robotic Communication for Collaborative Multi-Agent Systems", ICC 2019) broadcast their position and private map; a
receiver merges what it hears into its own map. Three channel models:

- ``"ideal"``: every robot within ``range`` of a sender receives it, every slot, no contention.
- ``"random_error"``: as ideal, but each directed link fails independently with probability ``error``.
- ``"rt_aloha"``: p-persistent real-time ALOHA on one shared channel: a robot with a neighbour in
  range transmits with probability ``p`` unless it senses the channel busy (a neighbour
  transmitted in the previous slot, with ``carrier_sense``); a listener receives only when exactly
  one robot in its range transmits (half duplex, two or more collide). No acknowledgement, no
  retransmission, no queue. ``error`` applies on top.

Range is in tiles: the Euclidean distance between the two robots' tile centres divided by the
tile size, as in the paper (robots at tiles (a, b) and (p, q) hear each other when
sqrt((a-p)^2 + (b-q)^2) <= r).

The merge rule. A private map holds TileState values, ordered UNKNOWN < FREE < DIRTY < CLEAN <
OBSTACLE (``tilemaps.MERGE_ORDER``; FREE is floor a LiDAR saw, its dirt unknown), and the
receiver keeps, tile by tile, the larger of its own and the received value. So unknown
tiles are filled in, obstacles are a union, and a tile that anyone saw clean is clean even if the
receiver's own (older or newer) look said DIRTY: dirt never comes back, so a DIRTY entry can only
be out of date. This is the paper's ``R_i(g) = min(R_i(g), R_j(g))`` on the reward map, where a
dirty tile carries a high reward and a cleaned one a low reward. Where the value is equal, the
newer ``learned_at`` wins. ``learned_at`` keeps the step the information was first observed
(not when it was heard), so relayed news keeps its age.

Time: ``slots_per_step`` channel slots follow every env step; slot ``k`` of step ``s`` is number
``s * slots_per_step + k``. Messages are delivered in the slot they are sent, with the sender's
tile and that slot as timestamp; their content is the sender's map, each entry stamped with the
step it was observed. An entry older than ``max_age`` slots (``slot - learned_at * slots_per_step
> max_age``) is ignored by the receiver.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from swarm_clean.core.plain import from_mapping, to_dict
from swarm_clean.maps.arena import ArenaLayout
from swarm_clean.task.feature import Feature, FeatureSetup
from swarm_clean.task.tilemaps import merge_maps

MODES = ("ideal", "random_error", "rt_aloha")


@dataclass(frozen=True)
class CommConfig:
    """The radio: channel model, range (tiles), access probability and link errors.

    Args:
      mode: "ideal", "random_error" or "rt_aloha" (see the module docstring).
      range: communication range in tiles, Euclidean between tile centres; ``math.inf`` for all.
      p: rt_aloha only: the probability that a robot with a neighbour in range transmits in a slot.
      error: the probability that one directed link drops a packet (random_error: must be > 0).
      carrier_sense: rt_aloha only: a robot whose neighbour transmitted in the previous slot only listens.
      max_age: received map entries older than this many slots are ignored (None: no limit).
      slots_per_step: channel slots after every env step.
    """

    mode: str = "ideal"
    range: float = 2.0
    p: float = 0.3
    error: float = 0.0
    carrier_sense: bool = True
    max_age: int | None = None
    slots_per_step: int = 1

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"CommConfig.mode={self.mode!r} is not one of {list(MODES)}")
        for name in ("range", "p", "error"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
                    or math.isnan(value):
                raise ValueError(f"CommConfig.{name} must be a number, got {value!r}")
        if self.range < 0:
            raise ValueError(f"CommConfig.range must be >= 0 tiles (math.inf: everyone), got {self.range}")
        if not 0.0 <= self.p <= 1.0:
            raise ValueError(f"CommConfig.p must be a probability in [0, 1], got {self.p}")
        if not 0.0 <= self.error <= 1.0:
            raise ValueError(f"CommConfig.error must be a probability in [0, 1], got {self.error}")
        if self.mode == "random_error" and self.error == 0.0:
            raise ValueError("CommConfig.error must be > 0 in mode 'random_error' (with error=0 use mode 'ideal')")
        if not isinstance(self.carrier_sense, (bool, np.bool_)):
            raise ValueError(f"CommConfig.carrier_sense must be true or false, got {self.carrier_sense!r}")
        if self.max_age is not None and (isinstance(self.max_age, bool)
                                         or not isinstance(self.max_age, (int, np.integer)) or self.max_age < 0):
            raise ValueError(f"CommConfig.max_age must be a non-negative integer of slots or None, "
                             f"got {self.max_age!r}")
        if isinstance(self.slots_per_step, bool) or not isinstance(self.slots_per_step, (int, np.integer)) \
                or self.slots_per_step < 1:
            raise ValueError(f"CommConfig.slots_per_step must be a positive integer, got {self.slots_per_step!r}")

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "CommConfig":
        """Builds a config from a mapping (e.g. YAML); an unknown key is a ValueError naming it."""
        return from_mapping(cls, values, "comm", range=_range)

    def to_dict(self) -> dict[str, Any]:
        """The config as plain data (YAML/JSON friendly)."""
        return to_dict(self)


def _range(value):
    """math.inf for the text 'inf' / 'infinity' (YAML and CLI spellings), else ``value``."""
    return math.inf if isinstance(value, str) and value.lower() in ("inf", "infinity") else value


class RadioChannel(Feature):
    """One episode's radio: decides who hears whom each slot and merges the received maps.

    As a task feature it runs after every step's motion and reports its counters as
    ``stats()["comm"]``. All robots are handled at once with numpy; the cost of a slot does not
    grow with a Python loop over robots or tiles.
    """

    name = "comm"
    config = CommConfig

    def __init__(self, config: CommConfig, n_robots: int, layout: ArenaLayout,
                 random: np.random.RandomState | None = None):
        self.config = config
        self.n_robots = n_robots
        self.shape = layout.shape
        self.random = random if random is not None else np.random.RandomState()
        self._not_self = ~np.eye(n_robots, dtype=bool)
        self.reset()

    @classmethod
    def build(cls, setting: CommConfig, setup: FeatureSetup) -> "RadioChannel":
        """The channel ``make_env(comm=...)`` installs."""
        return cls(setting, setup.n_robots, setup.layout)

    # --- task feature hooks --------------------------------------------------------------------
    def episode_start(self, task, physics) -> None:
        """A new episode: the channel starts idle with empty counters."""
        self.reset()

    def after_motion(self, task, physics) -> None:
        """This step's slots, over the robots' private maps."""
        self.exchange(task.step_index, task.tiles, task.maps.knowledge, task.maps.learned_at)

    def reseed(self, seed) -> None:
        """Restarts the channel's random stream (access draws and link errors)."""
        self.random = np.random.RandomState(np.random.MT19937(np.random.SeedSequence(seed)))

    # --- the channel ------------------------------------------------------------------------------
    def reset(self) -> None:
        """Forgets the previous episode: counters, neighbour table, channel state."""
        n = self.n_robots
        self._transmitted = np.zeros(n, dtype=bool)
        self._heard_at = np.full((n, n), -1, dtype=np.int64)
        self._heard_tile = np.full((n, n, 2), -1, dtype=np.int64)
        self._slot = 0
        self._counts = dict(slots=0, attempts=0, deliveries=0, collisions=0, link_errors=0)
        self._age_sum = 0.0
        self._age_samples = 0

    def exchange(self, step_index: int, tiles: np.ndarray, knowledge: np.ndarray, learned_at: np.ndarray) -> None:
        """Runs this step's slots; merges received maps into ``knowledge``/``learned_at`` in place.

        Args:
          step_index: the env step just taken (1 for the first); ``learned_at`` is in these steps.
          tiles: (n, 2) each robot's current tile.
          knowledge: (n, cols, rows) int8 TileState private maps.
          learned_at: (n, cols, rows) int32 step each entry was observed (-1 where UNKNOWN).
        """
        if knowledge.shape != (self.n_robots,) + self.shape:
            raise ValueError(f"knowledge must have shape {(self.n_robots,) + self.shape}, got {knowledge.shape}")
        tiles = np.asarray(tiles, dtype=np.int64)
        offset = tiles[:, None, :] - tiles[None, :, :]
        in_range = ((offset ** 2).sum(axis=2) <= self.config.range ** 2) & self._not_self
        for k in range(self.config.slots_per_step):
            self._slot = step_index * self.config.slots_per_step + k
            received = self._run_slot(in_range)
            if received.any():
                self._merge(received, knowledge, learned_at)
                self._heard_at[received] = self._slot
                self._heard_tile = np.where(received[:, :, None], tiles[None, :, :], self._heard_tile)
            ages = self._slot - np.maximum(self._heard_at[self._not_self], 0)
            self._age_sum += float(ages.sum())
            self._age_samples += ages.size

    def last_heard(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Robot ``i``'s neighbour table: (n, 2) tile each robot was on and (n,) slot, both -1 if never heard."""
        return self._heard_tile[i].copy(), self._heard_at[i].copy()

    def stats(self) -> dict:
        """Cumulative episode counters: slots, attempts (transmissions), deliveries (one per
        receiver), collisions and link_errors (receptions lost), and mean_age: the mean over slots
        and ordered robot pairs of the slots since a robot last heard the other (from the episode
        start if never)."""
        out = dict(self._counts)
        out["mean_age"] = self._age_sum / self._age_samples if self._age_samples else 0.0
        return out

    # --- internals ---------------------------------------------------------------------------
    def _run_slot(self, in_range: np.ndarray) -> np.ndarray:
        """One slot of the channel; returns the (receiver, sender) bool matrix of delivered packets."""
        config, n = self.config, self.n_robots
        has_neighbour = in_range.any(axis=1)
        if config.mode == "rt_aloha":
            transmit = has_neighbour & (self.random.random_sample(n) < config.p)
            if config.carrier_sense:
                busy = (in_range & self._transmitted[None, :]).any(axis=1)
                transmit &= ~busy
            heard = in_range & transmit[None, :]
            n_heard = heard.sum(axis=1)
            listening = ~transmit
            self._counts["collisions"] += int((listening & (n_heard >= 2)).sum())
            received = heard & (listening & (n_heard == 1))[:, None]
        else:
            transmit = has_neighbour
            received = in_range.copy()
        if config.error > 0:
            lost = received & (self.random.random_sample((n, n)) < config.error)
            received &= ~lost
            self._counts["link_errors"] += int(lost.sum())
        self._transmitted = transmit
        self._counts["slots"] += 1
        self._counts["attempts"] += int(transmit.sum())
        self._counts["deliveries"] += int(received.sum())
        return received

    def _merge(self, received: np.ndarray, knowledge: np.ndarray, learned_at: np.ndarray) -> None:
        """Every receiver merges the received maps (``tilemaps.merge_maps``), ignoring entries past ``max_age``."""
        oldest = None
        if self.config.max_age is not None:  # stale: slot - learned_at * slots_per_step > max_age
            oldest = (self._slot - self.config.max_age) / self.config.slots_per_step
        merge_maps(knowledge, learned_at, received, oldest)

