# Reference run 7 (experiments/run7_6robots_20x20.yaml) with 10 robots instead of 6: the same
# 20 x 20 floor (131 dirty tiles, the 8 reference obstacles), 1000 steps x 150 episodes, episodic
# updates, one PPO learner with ε per robot. The no-communication condition of the 10-robot
# radio and marks runs (experiments/comm_tiles.py); not a reference run.
name: team10_20x20
description: 10 robots, 20x20, 1000 steps x 150 episodes, episodic updates
robots: 10
arena: {rows: 20, cols: 20, dirt: reference, obstacles: reference}
steps: 1000
episodes: 150
update: episode
seed: 7
