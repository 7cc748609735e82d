# ego_compass_shared_2robots.yaml with the best trial of experiments/learners/sweep.py (experiments/results/learners/ego_compass_shared_2robots/sweep.md)
name: ego_compass_shared_2robots_tuned
description: 2 robots, 10x10 reference floor, shared PPO over IR + patch + egocentric
  patch + compass, no epsilon, tiles; hyper-parameters from sweep.py's best trial
robots: 2
arena:
  rows: 10
  cols: 10
  dirt: reference
  obstacles: reference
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
  n_epochs: 8
  learning_rate: 0.0008781679291162114
  ent_coef: 0.0017451842382799475
  gamma: 0.95
reward:
  step: -1.0
