# Reference run 4: one PPO update after every action (the paper saw it degrade after ~300 episodes).
# Each update is one transition, bootstrapped from the critic's value of the next state. One
# epoch per update (SB3's 10 would be 10 gradient steps per action: ~0.17 s of updates per
# step on the shared 2-core machine, against ~0.025 s with one).
name: run4_1robot_per_step_updates
description: 1 robot, 10x10, 1000 steps x 600 episodes, an update after every step
robots: 1
arena: {rows: 10, cols: 10, dirt: reference, obstacles: reference}
steps: 1000
episodes: 600
update: step
ppo: {n_epochs: 1}
seed: 4
