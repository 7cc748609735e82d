# run8_2robots_50k_every1000.yaml with the best setting of experiments/until_clean_sweep.py
# (experiments/results/until_clean_sweep/run5_1robot_until_clean/sweep.md: out_of_bounds -1.48, collision -0.481, finish 0, epsilon_start 0.9, epsilon_half_life 0.0875, epsilon_end 0, ent_coef 0.00368), trained on tiles
name: run8_working
description: 2 robots, 10x10, 50000-step episodes, updates every 1000 steps, 150 episodes;
  reward and exploration from until_clean_sweep.py
robots: 2
arena:
  rows: 10
  cols: 10
  dirt: reference
  obstacles: reference
steps: 50000
episodes: 150
update: every:1000
checkpoint_every: 1
seed: 8
reward:
  out_of_bounds: -1.47901693795233
  collision: -0.48079378710831344
  finish: 0.0
ppo:
  ent_coef: 0.0036832398715829534
epsilon:
  start: 0.9
  end: 0.0
  decay: 0.9485815466994189
backend: tiles
