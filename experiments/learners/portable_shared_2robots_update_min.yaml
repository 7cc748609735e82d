# portable_shared_2robots_tuned.yaml with update_min: 8192 (two minibatches, half a full chunk of
# 64 arenas x 128 steps x 2 robots): a round's short tail waits for the next round's first update.
# The control for the 6-robot fix (portable_shared_6robots_20x20_update_min.yaml): does holding the
# tails change a learner that never broke? Same seeds, so the runs pair up.
name: portable_shared_2robots_update_min
description: the tuned 2-robot learner with the blocked sensor and the portable observation
  (no position, the compass in tiles), 4096 episodes, no update on fewer than 8192
  transitions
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
update_min: 8192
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
