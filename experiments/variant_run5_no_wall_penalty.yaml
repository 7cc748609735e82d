# Run 5 without the outer wall's penalty (out_of_bounds 0; the reference pays -5): the ablation of
# the edge-avoidance reading (experiments/README.md, "Runs 5 and 8 at full scale"). Trained robots
# of the long-episode runs keep off the edge ring and leave its dirt; if the -5 paid for bumping
# the outer wall is why, this run's robot should keep entering the ring and keep cleaning the floor.
name: run5_no_wall_penalty
description: run 5 with out_of_bounds 0 (wall-penalty ablation)
robots: 1
arena: {rows: 10, cols: 10, dirt: reference, obstacles: reference}
steps: 50000
episodes: 100
update: episode
checkpoint_every: 5
reward: {out_of_bounds: 0.0}
seed: 5
