name: portable_shared_2robots_update_min
description: the tuned 2-robot learner with the blocked sensor and the portable observation
  (no position, the compass in tiles), 4096 episodes, no update on fewer than 8192
  transitions
robots: 2
arena:
  rows: 10
  cols: 10
  tile_size: 0.2
  dirt: reference
  obstacles: reference
  seed: null
steps: 1000
episodes: 4096
update: every:128
observation: portable
reward:
  step: -1.0
  out_of_bounds: -5.0
  collision: -2.0
  cleaned: 5.0
  new_tile: 0.2
  stuck: -0.5
  stuck_steps: 5
  shared_tile: -1.0
  proximity: 0.0
  proximity_threshold: 1500.0
  finish: 0.0
  return_bonus: 0.0
  base_nudge: 0.0
  base_nudge_low_battery: 0.0
  linger: 0.0
  depletion: 0.0
perception: cross
epsilon: null
ppo:
  learning_rate: 0.0008781679291162114
  gamma: 0.95
  clip_range: 0.2
  ent_coef: 0.0017451842382799475
  net_arch:
  - 128
  - 128
  critic_arch: null
  n_epochs: 8
  batch_size: 4096
  gae_lambda: 0.95
  vf_coef: 0.5
  max_grad_norm: 0.5
  normalize_advantage: true
  normalize_reward: false
  target_kl: null
  policy: mlp
  conv_channels:
  - 16
  - 32
  relational:
    blocks: 2
    heads: 2
    width: 64
  critic: local
seed: 200
checkpoint_every: 1024
n_envs: 64
patch_radius: 2
curriculum: null
sharing: shared
imitation: null
backend: tiles
torch_threads: 1
update_min: 8192
compass: true
ego_map: true
blocked: true
battery: null
lidar: null
comm: null
marks: null
features: []
