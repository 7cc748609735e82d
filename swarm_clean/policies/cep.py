"""The communication paper's agent: Q-learning on the grid plus conditional exhaustive planning.

Chen & Hung (ICC 2019, Sections II-B and III-B). The robot explores by
tabular Q-learning over grid moves and switches to grassfire planning once exploring stops
paying:

- State: the robot's tile; actions: a move to one of the 4 adjacent tiles the private map does
  not show as an obstacle. One move is carried out as the e-puck's primitives (turns, then one
  FORWARD), so it takes 1-3 env steps. A FORWARD that leaves the robot on its tile is a failed
  move (reward R-, next state = the same tile).
- Reward (Eq. 3, read off the robot's reward map, its private map at the time it chose the move,
  with the paper's sensing error pe = 0): R+ for entering a tile the map did not show CLEAN,
  R- = -E1 otherwise. So a tile another robot cleaned unseen still looks like a find, the
  paper's "an agent does not know a clean grid because it is clean or another agent cleaned it".
- Choice (steps 3-4 and Eq. 7): Q~(s, a) = Q(s, a) + alpha [R~(s') + gamma max Q(s', .) - Q(s, a)]
  with R~ from the reward map; epsilon-greedy on Q~ (a non-greedy move uniformly among the
  others), ties broken at random. Update (Eq. 8) with the move's reward. Unseen pairs start at Q0.
- Conditional exhaustive planning (III-B1/2): after more than N_B consecutive moves without a
  find the robot plans: grassfire (``GrassfirePolicy.choose``, so the radio's merged map and the
  marks count as for ``grassfire``) to the nearest tile it believes uncleaned, s_G, from s_P.
- Learning N_B (III-B3, Eqs. 10-12): V(N_B) = 0 for N_B in [A, B]; the first N_B is drawn at
  random. After reaching s_G the robot sums the rewards G of its next N_B moves and updates
  V(N_B) <- V(N_B) + alpha [G - md(s_P, s_G) E1 - V(N_B)] (the paper prints "-alpha", a sign
  slip: with it V would move away from the returns), then takes the N_B of highest V (ties at
  random).

Q, V and N_B are learned online within each episode (the paper's robots are deployed once);
``reset`` starts them afresh. Random draws come from SeedSequence([episode seed, robot id]).
"""

from __future__ import annotations

import numpy as np

from swarm_clean.policies.base import EnvSpec
from swarm_clean.policies.baselines import GrassfirePolicy
from swarm_clean.policies.planning import DIRECTIONS, plan_goal
from swarm_clean.sim.motion import FORWARD, TURN_LEFT, TURN_RIGHT
from swarm_clean.task.tilemaps import TileState


class CEPPolicy(GrassfirePolicy):
    """Q-learning exploration with conditional exhaustive (grassfire) planning; N_B learned per robot.

    Args (the paper's Fig. 4 values by default):
      n_b_range: (A, B), the integer block sizes N_B may take.
      epsilon, alpha, gamma: exploration rate, learning rate (Q and V), discount.
      r_plus, r_minus: rewards for a find and for entering a known-clean tile; E1 = -r_minus.
      q0: initial action value.
    """

    def __init__(self, n_b_range: tuple[int, int] = (2, 20), epsilon: float = 0.1, alpha: float = 0.1,
                 gamma: float = 0.9, r_plus: float = 1.0, r_minus: float = -0.5, q0: float = 1.0,
                 blocked_steps: int = 3, use_marks: bool = True, detour: int = 2):
        super().__init__(blocked_steps, use_marks, detour)
        low, high = n_b_range
        for name, value in (("n_b_range[0]", low), ("n_b_range[1]", high)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"CEPPolicy {name} must be a positive integer of moves, got {value!r}")
        if low > high:
            raise ValueError(f"CEPPolicy n_b_range=(A, B) needs A <= B, got {n_b_range}")
        for name, value in (("epsilon", epsilon), ("alpha", alpha), ("gamma", gamma)):
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"CEPPolicy {name} must lie in [0, 1], got {value!r}")
        if not r_minus < 0 < r_plus:
            raise ValueError(f"CEPPolicy needs r_minus < 0 < r_plus, got r_plus={r_plus}, r_minus={r_minus}")
        self.n_b_values = np.arange(int(low), int(high) + 1)
        self.epsilon, self.alpha, self.gamma = epsilon, alpha, gamma
        self.r_plus, self.r_minus, self.q0 = r_plus, r_minus, q0

    def reset(self, robot_id: int, env_spec: EnvSpec) -> None:
        """Fresh Q table, V(N_B) = 0 and a random first N_B; exploring."""
        super().reset(robot_id, env_spec)
        seed = None if env_spec.seed is None else [int(env_spec.seed) % 2**32, robot_id]
        self._random = np.random.RandomState(np.random.MT19937(np.random.SeedSequence(seed)))
        self.q: dict[tuple[int, int, int], float] = {}
        self.values = np.zeros(len(self.n_b_values))  # V(N_B), one per value of n_b_values
        self.n_b = int(self._random.choice(self.n_b_values))
        self.mode = "explore"
        self.fruitless = 0  # consecutive moves without a find
        self.plans: list[dict] = []  # per finished plan: n_b, start, goal, cost, return
        self._move = None  # (from tile, direction, expected reward) of the move under way
        self._plan = None  # {"start", "goal"} while planning
        self._window = None  # {"left", "return", "cost", "n_b", ...} while collecting a plan's return

    # --- acting --------------------------------------------------------------------------------
    def act(self, observation: dict) -> int:
        """The next primitive: of the move under way, of a new move, or of the plan."""
        passable, tile, direction = self._passable(observation)
        self._read_marks(observation, tile)
        knowledge = observation["private_map"]
        last_action = None if self._last is None else self._last[2]
        if self._move is not None:
            start, move_direction, expected = self._move
            if tile != start:
                self._finish_move(start, move_direction, tile, expected)
            elif last_action == FORWARD and direction == move_direction:
                self._finish_move(start, move_direction, tile, self.r_minus)  # bumped: a failed move
        if self.mode == "plan":
            action = self._plan_action(passable, tile, direction, knowledge)
            if action is not None:
                return self._remember(tile, direction, action)
        if self._move is None:
            self._start_move(passable, tile, knowledge)
        if self._move is None:  # boxed in
            self._goal = None
            return self._remember(tile, direction, TURN_LEFT)
        return self._remember(tile, direction, _toward(direction, self._move[1]))

    def target(self) -> tuple[int, int] | None:
        """The planned goal while planning, else the tile of the move under way."""
        return self._goal

    # --- Q-learning ------------------------------------------------------------------------------
    def _q(self, tile: tuple[int, int], direction: int) -> float:
        return self.q.get((tile[0], tile[1], direction), self.q0)

    def _best(self, tile: tuple[int, int]) -> float:
        return max(self._q(tile, d) for d in range(4))

    def _start_move(self, passable: np.ndarray, tile: tuple[int, int], knowledge: np.ndarray) -> None:
        cols, rows = passable.shape
        moves = [d for d, (dx, dy) in enumerate(DIRECTIONS)
                 if 0 <= tile[0] + dx < cols and 0 <= tile[1] + dy < rows and passable[tile[0] + dx, tile[1] + dy]]
        if not moves:
            return
        estimates, rewards = [], []
        for d in moves:
            nxt = (tile[0] + DIRECTIONS[d][0], tile[1] + DIRECTIONS[d][1])
            reward = self.r_minus if knowledge[nxt] == int(TileState.CLEAN) else self.r_plus
            q = self._q(tile, d)
            estimates.append(q + self.alpha * (reward + self.gamma * self._best(nxt) - q))
            rewards.append(reward)
        estimates = np.array(estimates)
        greedy = int(self._random.choice(np.flatnonzero(estimates == estimates.max())))
        pick = greedy
        if len(moves) > 1 and self._random.random_sample() < self.epsilon:
            pick = int(self._random.choice([k for k in range(len(moves)) if k != greedy]))
        d = moves[pick]
        self._move = (tile, d, rewards[pick])
        self._goal = (tile[0] + DIRECTIONS[d][0], tile[1] + DIRECTIONS[d][1])

    def _finish_move(self, start: tuple[int, int], direction: int, end: tuple[int, int], reward: float) -> None:
        """Eq. 8 for the move just made; counts fruitless moves and the plan's return window."""
        self._move = None
        key = (start[0], start[1], direction)
        q = self._q(start, direction)
        self.q[key] = q + self.alpha * (reward + self.gamma * self._best(end) - q)
        if self.mode == "plan":  # a move made on the plan's way is not exploration
            return
        self.fruitless = 0 if reward > 0 else self.fruitless + 1
        if self._window is not None:
            self._window["return"] += reward
            self._window["left"] -= 1
            if self._window["left"] == 0:
                self._learn_n_b()
        if self.fruitless > self.n_b and self._window is None:
            self.mode = "plan"
            self._plan = {"start": end, "goal": None}

    # --- planning ------------------------------------------------------------------------------
    def _plan_action(self, passable, tile, direction, knowledge) -> int | None:
        """The next primitive towards the nearest believed-uncleaned tile; None once there (or none left)."""
        plan = self._plan
        goal = plan["goal"]
        if goal is not None and tile == goal:
            self._arrive(tile)
            return None
        if goal is None or knowledge[goal] in (int(TileState.CLEAN), int(TileState.OBSTACLE)):
            chosen = self.choose(passable, tile, direction, knowledge)
            if chosen is None:  # nothing left to seek: explore
                self.mode, self._plan, self.fruitless = "explore", None, 0
                return None
            plan["goal"] = goal = chosen[1]
        step = plan_goal(passable, tile, direction, _only(goal, passable.shape))
        if step is None:
            plan["goal"] = None
            return TURN_LEFT
        self._goal = goal
        return step[0]

    def _arrive(self, tile: tuple[int, int]) -> None:
        """At s_G: back to exploring, collecting the next N_B moves' rewards (Eq. 11)."""
        start, goal = self._plan["start"], self._plan["goal"]
        cost = (abs(start[0] - goal[0]) + abs(start[1] - goal[1])) * -self.r_minus  # Eq. 10, E1 = -R-
        self._window = {"left": self.n_b, "return": 0.0, "cost": cost, "n_b": self.n_b, "start": start,
                        "goal": goal}
        self.mode, self._plan, self.fruitless, self._move = "explore", None, 0, None

    def _learn_n_b(self) -> None:
        """Eq. 12 for the N_B just used, then the N_B of highest value (ties at random)."""
        window, self._window = self._window, None
        k = int(np.flatnonzero(self.n_b_values == window["n_b"])[0])
        self.values[k] += self.alpha * (window["return"] - window["cost"] - self.values[k])
        self.plans.append({key: window[key] for key in ("n_b", "start", "goal", "cost", "return")})
        best = np.flatnonzero(self.values == self.values.max())
        self.n_b = int(self.n_b_values[self._random.choice(best)])


def _toward(direction: int, wanted: int) -> int:
    """The primitive that brings heading ``direction`` to ``wanted``: FORWARD when it already points there."""
    turn = (wanted - direction) % 4
    return FORWARD if turn == 0 else TURN_RIGHT if turn == 3 else TURN_LEFT


def _only(tile: tuple[int, int], shape: tuple[int, int]) -> np.ndarray:
    mask = np.zeros(shape, dtype=bool)
    mask[tile] = True
    return mask
