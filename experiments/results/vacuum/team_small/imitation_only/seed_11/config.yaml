name: vacuum_team_imitation_only_small
description: 3 robot vacuums, one base each, levels 0-2, grassfire+return imitation
  only (the control of vacuum_team_small)
robots: 3
arena:
  rows: 10
  cols: 10
  tile_size: 0.2
  dirt: reference
  obstacles: reference
  seed: null
steps: 200
episodes: 69
update: every:256
observation: local
reward:
  step: -0.1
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
  return_bonus: 10.0
  base_nudge: 1.0
  base_nudge_low_battery: 2.0
  linger: -0.25
  depletion: -10.0
comm: null
perception: cross
compass: false
epsilon:
  start: 0.9
  end: 0.05
  decay: 0.995
ppo:
  learning_rate: 0.0001
  gamma: 0.99
  clip_range: 0.2
  ent_coef: 0.001
  net_arch:
  - 128
  - 128
  critic_arch: null
  n_epochs: 4
  batch_size: 256
  gae_lambda: 0.95
  vf_coef: 0.5
  max_grad_norm: 0.5
  normalize_advantage: true
  target_kl: null
  policy: multi_encoder
  conv_channels:
  - 16
  - 32
  relational:
    blocks: 2
    heads: 2
    width: 64
seed: 11
checkpoint_every: 50
n_envs: 1
battery:
  capacity: 1.0
  per_metre: 0.017
  per_radian: 0.0047
  idle_per_second: 0.00107
  charge_per_second: 0.016666666666666666
  return_threshold: 0.8
  low_battery: 0.2
  critical_battery: 0.1
  nudge_clean: 0.99
lidar:
  beams: 36
  range: 2.0
  noise: 0.01
  mapping: true
marks: null
patch_radius: 5
curriculum:
  levels:
  - 0
  - 1
  - 2
  maps_per_level: 8
  held_out: 4
  threshold: 0.75
  eval_every: 10
  min_clean: 0.8
  max_collisions: null
  augment: true
  deterministic: true
sharing: independent
imitation:
  expert: grassfire+return
  episodes: 250
  mix: 0.0
  epochs: 2
  memory: 8192
