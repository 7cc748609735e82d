# experiments/team10_20x20.yaml (run 7 with 10 robots, its no-marks twin) with the visited marks
# of marks_ppo_2robots_visited.yaml: fading over 100 steps, and each robot's observation gains
# the 5 x 5 marks patch (strengths on the tiles it perceives).
name: marks_ppo_10robots_visited
description: 10 robots, 20x20, 1000 steps x 150 episodes, episodic updates, visited marks decay 0.01
robots: 10
arena: {rows: 20, cols: 20, dirt: reference, obstacles: reference}
steps: 1000
episodes: 150
update: episode
marks: {kind: visited, decay: 0.01, strength: 1.0}
seed: 7
