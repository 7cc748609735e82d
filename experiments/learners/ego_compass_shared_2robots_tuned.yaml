# The learner of ego_compass_shared_2robots.yaml with the hyper-parameters of its sweep's best trial
# (experiments/results/learners/ego_compass_shared_2robots/sweep.md: learning rate 8.8e-4, entropy
# 1.7e-3, gamma 0.95, 8 epochs, updates every 128 env steps, -1 a step) and 4096 episodes
# (64 rounds of 64 arenas). Trained and judged by experiments/learners/run.py.
name: ego_compass_shared_2robots_tuned
description: 2 robots, 10x10 reference floor, shared PPO over IR + both patches +
  compass, no epsilon, tiles; the sweep's best trial, 4096 episodes
robots: 2
arena:
  rows: 10
  cols: 10
  dirt: reference
  obstacles: reference
steps: 1000
episodes: 4096
update: every:128
sharing: shared
epsilon: null
compass: true
ego_map: true
backend: tiles
n_envs: 64
torch_threads: 1
checkpoint_every: 1024
seed: 200
ppo:
  batch_size: 4096
  n_epochs: 8
  learning_rate: 0.0008781679291162114
  ent_coef: 0.0017451842382799475
  gamma: 0.95
reward:
  step: -1.0
