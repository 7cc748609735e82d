# Reference run 6: 2 robots, each its own PPO and its own reward (the paper: about -400 -> -100).
name: run6_2robots_1000x600
description: 2 robots, 10x10, 1000 steps x 600 episodes, episodic updates
robots: 2
arena: {rows: 10, cols: 10, dirt: reference, obstacles: reference}
steps: 1000
episodes: 600
update: episode
seed: 6
