# portable_shared_6robots_20x20_tuned.yaml with update_min: 16384 (four minibatches): no update
# on fewer transitions. Its seed 601 ended in a broken final checkpoint after an update of
# approx_kl 1.89 on a round's last few steps; here such a tail waits for the next round's first
# update. Same seeds, so the runs pair up.
name: portable_shared_6robots_20x20_update_min
description: 6 robots, 20x20 reference floor (run 7's), the tuned learner with the blocked
  sensor and the portable observation (no position, the compass in tiles), 2048 episodes,
  no update on fewer than 16384 transitions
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
observation: portable
compass: true
ego_map: true
blocked: true
backend: tiles
n_envs: 64
torch_threads: 1
update_min: 16384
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
