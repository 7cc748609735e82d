name: run8_no_epsilon
description: 2 robots, 10x10, 50000-step episodes, updates every 1000 steps, 150 episodes;
  reward and exploration from until_clean_sweep.py
robots: 2
arena:
  rows: 10
  cols: 10
  tile_size: 0.2
  dirt: reference
  obstacles: reference
  seed: null
steps: 50000
episodes: 150
update: every:1000
observation: local
reward:
  step: -0.1
  out_of_bounds: -0.20986853114882087
  collision: -0.7515036283885763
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
  learning_rate: 0.0003
  gamma: 0.99
  clip_range: 0.2
  ent_coef: 0.011296630408112924
  net_arch:
  - 128
  - 128
  critic_arch: null
  n_epochs: 10
  batch_size: 64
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
seed: 10
checkpoint_every: 1
n_envs: 1
patch_radius: 2
curriculum: null
sharing: independent
imitation: null
backend: tiles
torch_threads: 1
compass: false
ego_map: false
blocked: false
battery: null
lidar: null
comm: null
marks: null
features: []
