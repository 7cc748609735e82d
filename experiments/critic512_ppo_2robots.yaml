# Reference run 6 (experiments/run6_2robots_1000x600.yaml) with a larger critic: the actor keeps
# the 2 x 128 default, the critic gets 2 x 512. The no-marks twin of the critic-size ablation
# (marks_ppo_2robots_visited_critic512.yaml) in experiments/comm_tiles.py.
name: critic512_ppo_2robots
description: 2 robots, 10x10, 1000 steps x 600 episodes, episodic updates, critic 2x512
robots: 2
arena: {rows: 10, cols: 10, dirt: reference, obstacles: reference}
steps: 1000
episodes: 600
update: episode
ppo: {net_arch: [128, 128], critic_arch: [512, 512]}
seed: 6
