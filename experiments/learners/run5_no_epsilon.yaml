# run5_1robot_until_clean.yaml with trial 11's setting of experiments/until_clean_sweep.py
# (experiments/results/until_clean_sweep/run5_1robot_until_clean/sweep.md: out_of_bounds -0.21, collision -0.752, finish 0, epsilon_start 0, epsilon_half_life 0.385, epsilon_end 0, ent_coef 0.0113), trained on tiles
name: run5_no_epsilon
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
  out_of_bounds: -0.20986853114882087
  collision: -0.7515036283885763
  finish: 0.0
ppo:
  ent_coef: 0.011296630408112924
epsilon: null
backend: tiles
