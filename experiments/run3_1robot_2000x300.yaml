# Reference run 3: longer episodes (the paper found 2000 steps over-penalised).
name: run3_1robot_2000x300
description: 1 robot, 10x10, 2000 steps x 300 episodes, episodic updates
robots: 1
arena: {rows: 10, cols: 10, dirt: reference, obstacles: reference}
steps: 2000
episodes: 300
update: episode
seed: 3
