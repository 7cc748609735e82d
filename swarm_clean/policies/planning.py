"""Planning on a robot's private map: breadth-first search over (tile, heading) states for the map planners."""

from __future__ import annotations

import collections

import numpy as np

from swarm_clean.sim.motion import FORWARD, TURN_LEFT, TURN_RIGHT

# Cardinal directions by index: 0 = +x (heading 0), 1 = +y, 2 = -x, 3 = -y; TURN_LEFT adds one.
DIRECTIONS = ((1, 0), (0, 1), (-1, 0), (0, -1))


def heading_index(heading: np.ndarray) -> int:
    """The cardinal direction index (0 +x, 1 +y, 2 -x, 3 -y) nearest an observed (sin, cos) heading."""
    yaw = np.arctan2(heading[0], heading[1])
    return int(np.round(yaw / (np.pi / 2))) % 4


def plan_first_action(passable: np.ndarray, tile: tuple[int, int], direction: int,
                      targets: np.ndarray) -> int | None:
    """First discrete action of a shortest path (turns count as steps) to any target tile.

    Breadth-first search over (tile, heading) states. Returns None when no target is reachable.

    Args:
      passable: bool [ix, iy], tiles the robot may drive onto.
      tile: the robot's tile (ix, iy).
      direction: the robot's heading index (see ``heading_index``).
      targets: bool [ix, iy], the tiles to reach; the robot's own tile is never a target.
    """
    plan = plan_path(passable, tile, direction, targets)
    return None if plan is None else plan[0]


def plan_path(passable: np.ndarray, tile: tuple[int, int], direction: int,
              targets: np.ndarray) -> tuple[int, int] | None:
    """(first action, number of actions) of a shortest path to any target tile (``plan_first_action``), or None."""
    plan = _search(passable, tile, direction, targets)
    return None if plan is None else (plan[0], plan[1])


def plan_goal(passable: np.ndarray, tile: tuple[int, int], direction: int,
              targets: np.ndarray) -> tuple[int, tuple[int, int]] | None:
    """(first action, target tile reached) of a shortest path to any target tile (``plan_first_action``), or None."""
    plan = _search(passable, tile, direction, targets)
    return None if plan is None else (plan[0], plan[2])


def _search(passable: np.ndarray, tile: tuple[int, int], direction: int,
            targets: np.ndarray) -> tuple[int, int, tuple[int, int]] | None:
    """Breadth-first search over (tile, heading): (first action, number of actions, target tile) or None."""
    cols, rows = passable.shape
    start = (tile[0], tile[1], direction)
    first_action = {start: (None, 0)}
    frontier = collections.deque([start])
    while frontier:
        state = frontier.popleft()
        x, y, d = state
        action_here, length = first_action[state]
        if (x, y) != tile and targets[x, y]:
            return action_here, length, (x, y)
        dx, dy = DIRECTIONS[d]
        successors = ((FORWARD, (x + dx, y + dy, d)), (TURN_LEFT, (x, y, (d + 1) % 4)),
                      (TURN_RIGHT, (x, y, (d - 1) % 4)))
        for action, (nx, ny, nd) in successors:
            nxt = (nx, ny, nd)
            if nxt in first_action or not (0 <= nx < cols and 0 <= ny < rows) or not passable[nx, ny]:
                continue
            first_action[nxt] = (action if action_here is None else action_here, length + 1)
            frontier.append(nxt)
    return None


def manhattan(a: tuple[int, int], b: tuple[int, int]) -> int:
    return abs(a[0] - b[0]) + abs(a[1] - b[1])
