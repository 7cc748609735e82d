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

The rules are written once, in ``Channels``: arrays with a leading arena axis. The feature
``RadioChannel`` runs one arena's channel (B = 1); the batch of tile arenas
(``swarm_clean.task.batch.BatchEnv``) runs B with the same code. Each arena draws from its own
stream (``channel_random``), a step's numbers at once and in the order one slot after another
would draw them (per slot: the rt_aloha access draws, one per robot, then with ``error`` one per
ordered (receiver, sender) pair), so arena b draws exactly what its single env draws.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numba
import numpy as np

from swarm_clean.core.plain import from_mapping, to_dict
from swarm_clean.maps.arena import ArenaLayout
from swarm_clean.task.feature import Feature, FeatureSetup
from swarm_clean.task.tilemaps import MERGE_ORDER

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
    ``stats()["comm"]``. The rules are ``Channels``' on one arena (B = 1), its random numbers drawn
    from ``random``; all robots are handled at once with numpy, no Python loop over robots or tiles.
    """

    name = "comm"
    config = CommConfig

    def __init__(self, config: CommConfig, n_robots: int, layout: ArenaLayout,
                 random: np.random.RandomState | None = None):
        self.config = config
        self.n_robots = n_robots
        self.shape = layout.shape
        self.random = random if random is not None else np.random.RandomState()
        self.channels = Channels(config, 1, n_robots)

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
        self.random = channel_random(seed)

    # --- the channel ------------------------------------------------------------------------------
    def reset(self) -> None:
        """Forgets the previous episode: counters, neighbour table, channel state."""
        self.channels.reset()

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
        count = self.channels.draws_per_step
        uniforms = self.random.random_sample((1, count)) if count else None
        self.channels.exchange(np.array([step_index], dtype=np.int64),
                               np.asarray(tiles, dtype=np.int64)[None], knowledge[None], learned_at[None], uniforms)

    def last_heard(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Robot ``i``'s neighbour table: (n, 2) tile each robot was on and (n,) slot, both -1 if never heard."""
        return self.channels.heard_tile[0, i].copy(), self.channels.heard_at[0, i].copy()

    def stats(self) -> dict:
        """Cumulative episode counters: slots, attempts (transmissions), deliveries (one per
        receiver), collisions and link_errors (receptions lost), and mean_age: the mean over slots
        and ordered robot pairs of the slots since a robot last heard the other (from the episode
        start if never)."""
        return self.channels.stats(0)


def channel_random(seed) -> np.random.RandomState:
    """The radio's random stream from ``seed`` (an int, a list of ints, or None for fresh entropy)."""
    return np.random.RandomState(np.random.MT19937(np.random.SeedSequence(seed)))


COUNTERS = ("slots", "attempts", "deliveries", "collisions", "link_errors")


class Channels:
    """The radio of B arenas at once, arrays with a leading arena axis: the rules of the module
    docstring, written once. ``RadioChannel`` holds one with B = 1; the batch (``task.batch.BatchEnv``)
    one with B.

    ``heard_at`` (B, n, n) the slot each receiver last heard each sender (-1 never), ``heard_tile``
    (B, n, n, 2) the sender's tile then; ``counts`` (C, B) the episode's counters (``COUNTERS``).
    The random numbers are the caller's: ``exchange`` takes each arena's ``draws_per_step`` uniforms.
    """

    def __init__(self, config: CommConfig, n_arenas: int, n_robots: int):
        self.config, self.n_arenas, self.n_robots = config, n_arenas, n_robots
        per_slot = (n_robots if config.mode == "rt_aloha" else 0) + (n_robots ** 2 if config.error > 0 else 0)
        self.draws_per_step = config.slots_per_step * per_slot  # uniforms an arena draws per env step
        self._not_self = ~np.eye(n_robots, dtype=bool)
        B, n = n_arenas, n_robots
        self.transmitted = np.zeros((B, n), dtype=bool)
        self.heard_at = np.full((B, n, n), -1, dtype=np.int64)
        self.heard_tile = np.full((B, n, n, 2), -1, dtype=np.int64)
        self.slot = np.zeros(B, dtype=np.int64)
        self.counts = np.zeros((len(COUNTERS), B), dtype=np.int64)
        self.age_sum = np.zeros(B)
        self.age_samples = np.zeros(B, dtype=np.int64)

    def reset(self, arenas=slice(None)) -> None:
        """Forgets the episode of ``arenas`` (an index, a mask or a slice; default all)."""
        self.transmitted[arenas] = False
        self.heard_at[arenas] = -1
        self.heard_tile[arenas] = -1
        self.slot[arenas] = 0
        self.counts[:, arenas] = 0
        self.age_sum[arenas] = 0.0
        self.age_samples[arenas] = 0

    def exchange(self, step_index: np.ndarray, tiles: np.ndarray, knowledge: np.ndarray, learned_at: np.ndarray,
                 uniforms: np.ndarray | None = None, live: np.ndarray | None = None) -> None:
        """This step's slots in the ``live`` arenas (default all); merges the received maps in place.

        Args:
          step_index: (B,) the env step each arena just took (1 for its first).
          tiles: (B, n, 2) each robot's tile.
          knowledge, learned_at: (B, n, cols, rows) the private maps (int8 TileState, int32 step observed).
          uniforms: (B, draws_per_step) numbers in [0, 1) from each arena's stream (None when it draws none).
        """
        config, n = self.config, self.n_robots
        live = np.ones(self.n_arenas, bool) if live is None else np.asarray(live, bool)
        offset = tiles[:, :, None, :] - tiles[:, None, :, :]
        in_range = ((offset ** 2).sum(axis=3) <= config.range ** 2) & self._not_self & live[:, None, None]
        draws = None if uniforms is None else uniforms.reshape(self.n_arenas, config.slots_per_step, -1)
        for k in range(config.slots_per_step):
            slot = step_index * config.slots_per_step + k
            self.slot = np.where(live, slot, self.slot)
            received = self._run_slot(in_range, None if draws is None else draws[:, k], live)
            if received.any():
                self._merge(received, knowledge, learned_at, slot)
                self.heard_at = np.where(received, slot[:, None, None], self.heard_at)
                self.heard_tile = np.where(received[..., None], tiles[:, None, :, :], self.heard_tile)
            ages = ((slot[:, None, None] - np.maximum(self.heard_at, 0)) * self._not_self).sum(axis=(1, 2))
            self.age_sum += np.where(live, ages, 0)
            self.age_samples += live * (n * (n - 1))

    def stats(self, arena: int = 0) -> dict:
        """Arena ``arena``'s ``RadioChannel.stats()``."""
        out = {name: int(self.counts[c, arena]) for c, name in enumerate(COUNTERS)}
        samples = int(self.age_samples[arena])
        out["mean_age"] = float(self.age_sum[arena]) / samples if samples else 0.0
        return out

    def _run_slot(self, in_range: np.ndarray, draws: np.ndarray | None, live: np.ndarray) -> np.ndarray:
        """One slot of every arena; returns the (B, receiver, sender) bool array of delivered packets."""
        config, n = self.config, self.n_robots
        slots, attempts, deliveries, collisions, link_errors = self.counts
        has_neighbour = in_range.any(axis=2)
        errors = draws
        if config.mode == "rt_aloha":
            transmit = has_neighbour & (draws[:, :n] < config.p)
            errors = draws[:, n:]
            if config.carrier_sense:
                busy = (in_range & self.transmitted[:, None, :]).any(axis=2)
                transmit &= ~busy
            heard = in_range & transmit[:, None, :]
            n_heard = heard.sum(axis=2)
            listening = ~transmit
            collisions += (listening & (n_heard >= 2)).sum(axis=1)
            received = heard & (listening & (n_heard == 1))[:, :, None]
        else:
            transmit = has_neighbour
            received = in_range.copy()
        if config.error > 0:
            lost = received & (errors.reshape(-1, n, n) < config.error)
            received &= ~lost
            link_errors += lost.sum(axis=(1, 2))
        self.transmitted = np.where(live[:, None], transmit, self.transmitted)
        slots += live
        attempts += transmit.sum(axis=1)
        deliveries += received.sum(axis=(1, 2))
        return received

    def _merge(self, received: np.ndarray, knowledge: np.ndarray, learned_at: np.ndarray, slot: np.ndarray) -> None:
        """Every receiver merges the received maps (``tilemaps.merge_maps``'s rule), ignoring entries past ``max_age``."""
        oldest = None
        if self.config.max_age is not None:  # stale: slot - learned_at * slots_per_step > max_age
            oldest = (slot - self.config.max_age) / self.config.slots_per_step
        merge_batched(knowledge, learned_at, received, oldest)


_RANK = np.argsort(np.array(MERGE_ORDER)).astype(np.int64)  # state value -> its place in MERGE_ORDER
_STATE = np.array(MERGE_ORDER, dtype=np.int8)  # place -> state value


def merge_batched(knowledge: np.ndarray, learned_at: np.ndarray, received: np.ndarray,
                  oldest: np.ndarray | None = None) -> None:
    """``tilemaps.merge_maps`` in every arena: ``received[b, r, s]`` says receiver r of arena b got sender s's
    map; ``knowledge``/``learned_at`` (B, n, cols, rows), merged in place; ``oldest`` (B,): entries observed
    before it are ignored."""
    every = np.full(received.shape[0], -np.inf) if oldest is None else np.asarray(oldest, np.float64)
    _merge_received(knowledge, learned_at, received, every, _RANK, _STATE, np.empty((2, received.shape[1]), np.int64))


@numba.njit(cache=True, nogil=True)
def _merge_received(knowledge, learned_at, received, oldest, rank, state, scratch):
    """``merge_batched``, tile by tile: every receiver keeps the largest (place in MERGE_ORDER, learned_at) of
    its own entry and its senders' (as they were before this slot), skipping those observed before ``oldest[b]``."""
    n_arenas, n = received.shape[0], received.shape[1]
    cols, rows = knowledge.shape[2], knowledge.shape[3]
    keys, times = scratch[0], scratch[1]
    for b in range(n_arenas):
        hears = False
        for r in range(n):
            for s in range(n):
                hears |= received[b, r, s]
        if not hears:
            continue
        for x in range(cols):
            for y in range(rows):
                for i in range(n):  # every robot's entry before any receiver takes in this slot's maps
                    times[i] = learned_at[b, i, x, y]
                    keys[i] = (rank[knowledge[b, i, x, y]] << 32) | (times[i] + 1)
                for r in range(n):
                    best = keys[r]
                    for s in range(n):
                        if received[b, r, s] and times[s] >= oldest[b] and keys[s] > best:
                            best = keys[s]
                    if best != keys[r]:
                        knowledge[b, r, x, y] = state[best >> 32]
                        learned_at[b, r, x, y] = (best & 0xFFFFFFFF) - 1
