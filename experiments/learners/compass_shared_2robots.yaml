# A learner a researcher would try first (issue 28): one PPO shared by the team, over the robot's
# own sensors, its 5 x 5 private-map patch and the compass (the way to the nearest tile it believes
# unfinished); no epsilon mixture; many tile arenas per update, updates every 128 env steps.
name: compass_shared_2robots
description: 2 robots, 10x10 reference floor, shared PPO over IR + patch + compass, no epsilon, tiles
robots: 2
arena: {rows: 10, cols: 10, dirt: reference, obstacles: reference}
steps: 1000
episodes: 3072
update: every:128
sharing: shared
epsilon: null
compass: true
backend: tiles
n_envs: 64
torch_threads: 2
checkpoint_every: 640
seed: 100
ppo:
  batch_size: 4096
  n_epochs: 4
  learning_rate: 0.0003
  ent_coef: 0.01
