# Reference run 5: each episode lasts until the floor is clean (or 50 000 steps); the figure is
# episode vs cumulative steps (plots/cumulative_steps.png). One update per episode, on all of it.
name: run5_1robot_until_clean
description: 1 robot, 10x10, until clean or 50000 steps, 100 episodes, episodic updates
robots: 1
arena: {rows: 10, cols: 10, dirt: reference, obstacles: reference}
steps: 50000
episodes: 100
update: episode
checkpoint_every: 5
seed: 5
