name: comm_ppo_10robots_rt_aloha
description: 10 robots, 20x20, 1000 steps x 150 episodes, episodic updates, rt-ALOHA
  p=0.3 r=2
robots: 10
arena:
  rows: 20
  cols: 20
  tile_size: 0.2
  dirt: reference
  obstacles: reference
  seed: null
steps: 1000
episodes: 150
update: episode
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
  return_bonus: 0.0
  base_nudge: 0.0
  base_nudge_low_battery: 0.0
  linger: 0.0
  depletion: 0.0
perception: cross
epsilon:
  start: 0.9
  end: 0.05
  decay: 0.995
ppo:
  learning_rate: 0.0003
  gamma: 0.99
  clip_range: 0.2
  ent_coef: 0.01
  net_arch:
  - 128
  - 128
  critic_arch: null
  n_epochs: 10
  batch_size: 1024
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
  update_gemm: torch
seed: 7
checkpoint_every: 16
n_envs: 16
patch_radius: 2
curriculum: null
sharing: independent
imitation: null
backend: tiles
torch_threads: 1
update_min: 0
update_threads: 1
compass: false
ego_map: false
blocked: false
battery: null
lidar: null
comm:
  mode: rt_aloha
  range: 2.0
  p: 0.3
  error: 0.0
  carrier_sense: true
  max_age: null
  slots_per_step: 1
marks: null
features: []
