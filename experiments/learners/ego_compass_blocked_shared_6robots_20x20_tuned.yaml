# The tuned learner with the blocked sensor (ego_compass_blocked_shared_2robots_tuned.yaml's
# settings, not swept again) trained on run 7's floor: 6 robots on the 20 x 20 reference floor,
# 2048 episodes (32 rounds of 64 arenas).
name: ego_compass_blocked_shared_6robots_20x20_tuned
description: 6 robots, 20x20 reference floor (run 7's), the tuned 2-robot learner
  with the blocked sensor, 2048 episodes
robots: 6
arena:
  rows: 20
  cols: 20
  dirt: reference
  obstacles: reference
steps: 1000
episodes: 2048
update: every:128
sharing: shared
epsilon: null
compass: true
ego_map: true
blocked: true
backend: tiles
n_envs: 64
torch_threads: 1
checkpoint_every: 1024
seed: 600
ppo:
  batch_size: 4096
  n_epochs: 8
  learning_rate: 0.0008781679291162114
  ent_coef: 0.0017451842382799475
  gamma: 0.95
reward:
  step: -1.0
