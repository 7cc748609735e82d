# Reference run 9: run 6 with the later swarm variant's proximity penalty: -0.5 in a step where
# any IR reading exceeds 1500 raw (about 1 cm), as the reference code meant (its penalty never fired).
name: run9_2robots_proximity_penalty
description: 2 robots, 10x10, 1000 steps x 600 episodes, proximity penalty -0.5 above 1500 raw IR
robots: 2
arena: {rows: 10, cols: 10, dirt: reference, obstacles: reference}
steps: 1000
episodes: 600
update: episode
reward: {proximity: -0.5, proximity_threshold: 1500}
seed: 9
