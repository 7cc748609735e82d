# Run 8 without the outer wall's penalty (out_of_bounds 0; the reference pays -5): the wall-penalty
# ablation of run5_no_wall_penalty.yaml for 2 robots, 50 000-step episodes in bootstrapped chunks
# of 1000 steps.
name: run8_no_wall_penalty
description: run 8 with out_of_bounds 0 (wall-penalty ablation)
robots: 2
arena: {rows: 10, cols: 10, dirt: reference, obstacles: reference}
steps: 50000
episodes: 150
update: every:1000
checkpoint_every: 1
reward: {out_of_bounds: 0.0}
seed: 8
