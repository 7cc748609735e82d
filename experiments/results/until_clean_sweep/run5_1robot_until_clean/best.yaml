# run5_1robot_until_clean.yaml with the best setting of experiments/until_clean_sweep.py
# (experiments/results/until_clean_sweep/run5_1robot_until_clean/sweep.md: out_of_bounds -1.48, collision -0.481, finish 0, epsilon_start 0.9, epsilon_half_life 0.0875, epsilon_end 0, ent_coef 0.00368), trained on tiles
name: run5_working
description: 1 robot, 10x10, until clean or 50000 steps, 100 episodes, episodic updates;
  reward and exploration from until_clean_sweep.py
robots: 1
arena:
  rows: 10
  cols: 10
  dirt: reference
  obstacles: reference
steps: 50000
episodes: 100
update: episode
checkpoint_every: 5
seed: 5
reward:
  out_of_bounds: -1.47901693795233
  collision: -0.48079378710831344
  finish: 0.0
ppo:
  ent_coef: 0.0036832398715829534
epsilon:
  start: 0.9
  end: 0.0
  decay: 0.9238724311627485
backend: tiles
