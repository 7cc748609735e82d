# Reference run 1 of "Single-Agent to Swarm: PPO-Based Reinforcement Learning for Autonomous Tile Cleaning":
# 1 robot, 10 x 10 tiles (2 x 2 m), 1000 steps x 300 episodes,
# one update per robot at each episode's end. Unlisted keys: TrainConfig defaults (the paper's
# PPO hyper-parameters and epsilon 0.9 -> 0.05 x0.995); `swarm-clean train --config FILE --dry-run` shows all.
name: run1_1robot_1000x300
description: 1 robot, 10x10, 1000 steps x 300 episodes, episodic updates
robots: 1
arena: {rows: 10, cols: 10, dirt: reference, obstacles: reference}
steps: 1000
episodes: 300
update: episode
seed: 1
