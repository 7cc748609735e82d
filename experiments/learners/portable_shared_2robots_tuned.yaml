# ego_compass_blocked_shared_2robots_tuned.yaml with the portable observation: no position (metres
# from the floor's centre grow with the floor) and the compass in units of 10 tiles, clipped, so
# every input reads on a 30 x 30 floor as it does on the 10 x 10 one it trains on (the zero-shot
# teams of the floor-scaled learner saw inputs they never trained on). Same seeds: the runs pair up.
name: portable_shared_2robots_tuned
description: the tuned 2-robot learner with the blocked sensor and the portable observation
  (no position, the compass in tiles), 4096 episodes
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
observation: portable
compass: true
ego_map: true
blocked: true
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
