# The 2-robot learners' comparison at a budget where run 6's curve has flattened (its team tiles
# level off near 31 of 32 from about episode 175 of 600): 250 episodes of 1000 steps. Epsilon
# decays per episode, so each run is the first 250 episodes of its 600-episode twin.
name: comm_full_2robots_marks_visited
description: 2 robots, 10x10, 1000 steps x 250 episodes, episodic updates, visited marks decay 0.01 (marks_ppo_2robots_visited.yaml)
robots: 2
arena: {rows: 10, cols: 10, dirt: reference, obstacles: reference}
steps: 1000
episodes: 250
update: episode
marks: {kind: visited, decay: 0.01, strength: 1.0}
seed: 6
