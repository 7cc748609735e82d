# Reference run 4: one PPO update after every action (the paper saw it degrade after ~300 episodes).
# Each update is one transition, bootstrapped from the critic's value of the next state.
name: run4_1robot_per_step_updates
description: 1 robot, 10x10, 1000 steps x 600 episodes, an update after every step
robots: 1
arena: {rows: 10, cols: 10, dirt: reference, obstacles: reference}
steps: 1000
episodes: 600
update: step
seed: 4
