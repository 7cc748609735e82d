# Reference run 8: 2 robots, 50 000-step episodes, an update every 1000 steps. Unlike the
# reference code, each 1000-step chunk bootstraps from the critic's value of the state it ends in.
name: run8_2robots_50k_every1000
description: 2 robots, 10x10, 50000-step episodes, updates every 1000 steps, 150 episodes
robots: 2
arena: {rows: 10, cols: 10, dirt: reference, obstacles: reference}
steps: 50000
episodes: 150
update: every:1000
checkpoint_every: 1
seed: 8
