# compass_shared_2robots.yaml's learner with the egocentric map patch beside the floor-frame one
# (ego_map: the 5 x 5 private-map window turned to the robot's heading, so the tile a FORWARD
# enters is always the same input). One PPO shared by the team, over the robot's IR, both patches
# and the compass; no epsilon mixture; 64 tile arenas per round, updates every 128 env steps.
name: ego_compass_shared_2robots
description: 2 robots, 10x10 reference floor, shared PPO over IR + patch + egocentric patch + compass, no epsilon, tiles
robots: 2
arena: {rows: 10, cols: 10, dirt: reference, obstacles: reference}
steps: 1000
episodes: 3072
update: every:128
sharing: shared
epsilon: null
compass: true
ego_map: true
backend: tiles
n_envs: 64
torch_threads: 2
checkpoint_every: 640
seed: 200
ppo:
  batch_size: 4096
  n_epochs: 4
  learning_rate: 0.0003
  ent_coef: 0.01
