# Run 8 with the compass observation (see run5_compass.yaml): 2 robots, 50 000-step episodes in
# bootstrapped chunks of 1000 steps.
name: run8_compass
description: run 8 + compass observation
robots: 2
arena: {rows: 10, cols: 10, dirt: reference, obstacles: reference}
steps: 50000
episodes: 150
update: every:1000
checkpoint_every: 1
compass: true
seed: 8
