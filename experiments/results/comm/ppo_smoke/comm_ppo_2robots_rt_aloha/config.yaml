name: comm_ppo_2robots_rt_aloha
description: 2 robots, 10x10, 1000 steps x 600 episodes, episodic updates, rt-ALOHA
  p=0.3 r=2
robots: 2
arena:
  rows: 10
  cols: 10
  tile_size: 0.2
  dirt: reference
  obstacles: reference
  seed: null
steps: 100
episodes: 60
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
comm:
  mode: rt_aloha
  range: 2.0
  p: 0.3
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
  n_epochs: 10
  batch_size: 64
  gae_lambda: 0.95
  vf_coef: 0.5
  max_grad_norm: 0.5
  normalize_advantage: true
  target_kl: null
seed: 6
checkpoint_every: 10
