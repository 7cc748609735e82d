"""A custom policy in a few lines: head for a dirty neighbour, else drive on, turning at walls.

Run it:  swarm-clean evaluate --policy docs/policy_example.py:DirtyNeighbour --policy random --arena 6x6 --max-steps 150
"""
import numpy as np

import swarm_clean as sc


class DirtyNeighbour:
    """Forward onto a dirty or free tile ahead; turn left towards dirt on the left or at walls."""

    def reset(self, robot_id: int, env_spec: sc.EnvSpec) -> None:
        self.robot_id = robot_id  # nothing else to remember between episodes

    def act(self, observation: dict) -> int:
        sin, cos = observation["heading"]
        dx, dy = int(np.rint(cos)), int(np.rint(sin))  # the tile ahead, one step along the heading
        local = observation["local_map"]  # what this robot knows around it, [dx, dy], itself at [2, 2]
        ahead, left = local[2 + dx, 2 + dy], local[2 - dy, 2 + dx]
        if ahead == sc.TileState.OBSTACLE or (left == sc.TileState.DIRTY and ahead != sc.TileState.DIRTY):
            return sc.TURN_LEFT
        return sc.FORWARD
