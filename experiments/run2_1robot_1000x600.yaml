# Reference run 2: run 1 again, independently, for 600 episodes.
name: run2_1robot_1000x600
description: 1 robot, 10x10, 1000 steps x 600 episodes, episodic updates
robots: 1
arena: {rows: 10, cols: 10, dirt: reference, obstacles: reference}
steps: 1000
episodes: 600
update: episode
seed: 2
